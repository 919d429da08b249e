// Scenario configuration: plain structs with defaults (units in the names),
// loaded from YAML by load_scenario(). Every field is listed once, in the
// struct's visit() function, which both the YAML reader and the YAML writer use,
// so a scenario round-trips YAML -> struct -> YAML.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace cas {

using Point2 = std::array<double, 2>;

struct WorkspaceConfig {
  double width_m = 30.0;
  double height_m = 30.0;
  double cell_m = 0.5;
  template <class A> void visit(A& a) {
    a("width_m", width_m);
    a("height_m", height_m);
    a("cell_m", cell_m);
  }
};

struct BaseStationConfig {
  Point2 position_m{15.0, 15.0};
  template <class A> void visit(A& a) { a("position_m", position_m); }
};

// Exactly one of `density` (i.i.d. Bernoulli per cell) or `positions_m` is used;
// an explicit list takes precedence when given.
struct TargetsConfig {
  double density = 0.05;
  std::vector<Point2> positions_m;
  template <class A> void visit(A& a) {
    a("density", density);
    a("positions_m", positions_m);
  }
};

struct RobotConfig {
  Point2 start_m{0.0, 0.0};
  template <class A> void visit(A& a) { a("start_m", start_m); }
};

struct MotionConfig {
  double d_max_m = 2.0;  // ||x_k|| <= d_max (Sec. V)
  template <class A> void visit(A& a) { a("d_max_m", d_max_m); }
};

// Eq. 1 and 16: y = A*target + v, var(v) = nu d^2 + epsilon inside range_m.
struct SensingConfig {
  double A = 5.0;
  double nu = 0.5;
  double epsilon = 1.0;
  double range_m = 3.0;
  template <class A_> void visit(A_& a) {
    a("A", A);
    a("nu", nu);
    a("epsilon", epsilon);
    a("range_m", range_m);
  }
};

// Sec. II-B: P_dB = K_dB - 10 n_PL log10 d + shadowing + multipath.
struct ChannelConfig {
  double K_db = -40.0;
  double n_pl = 2.0;
  double xi_db = 4.0;        // shadowing standard deviation
  double beta_m = 4.0;       // shadowing decorrelation (1/e) distance
  double omega_db = 1.9975;  // multipath standard deviation
  double noise_db = -80.0;   // receiver thermal noise power sigma_th^2
  double snr_threshold_db = 22.0;
  double min_distance_m = 0.1;  // path-loss distance floor (log10 d at d -> 0)
  template <class A> void visit(A& a) {
    a("K_db", K_db);
    a("n_pl", n_pl);
    a("xi_db", xi_db);
    a("beta_m", beta_m);
    a("omega_db", omega_db);
    a("noise_db", noise_db);
    a("snr_threshold_db", snr_threshold_db);
    a("min_distance_m", min_distance_m);
  }
};

// Sec. IV-A: channel assessment by each robot.
struct AssessmentConfig {
  double prior_fraction = 0.01;     // fraction of cells in the a-priori survey
  bool share_measurements = false;  // robots also learn from each other's reports
  bool estimate_parameters = true;  // estimate xi, beta, omega, theta (else true values)
  int neighbourhood = 24;           // kriging uses the nearest samples beyond this many
  int max_trend_samples = 512;      // samples in the incremental GLS trend fit
  std::string estimator = "ml";     // xi, beta, omega: "ml" (Vecchia REML + weak priors) or "variogram"
  // The ml predictive distribution: "plugin" (the MAP's xi, beta, omega
  // plugged in, s2 integrated: Student-t) or "posterior" (also integrated over
  // the posterior of beta and the nugget fraction by a 5-node quadrature, with
  // weak priors on n_PL and on the sill xi^2 + omega^2; predictor.hpp).
  std::string predictive = "plugin";
  template <class A> void visit(A& a) {
    a("prior_fraction", prior_fraction);
    a("share_measurements", share_measurements);
    a("estimate_parameters", estimate_parameters);
    a("neighbourhood", neighbourhood);
    a("max_trend_samples", max_trend_samples);
    a("estimator", estimator);
    a("predictive", predictive);
  }
};

// The look-ahead planner (strategy "horizon", horizon_planner.hpp).
struct HorizonConfig {
  int steps = 6;                  // look-ahead depth H, in steps (1..16)
  int beam_width = 8;             // paths kept at each depth (>= 1)
  int branching = 12;             // moves tried per path after its first step (>= 1), plus staying
  double connect_weight = 0.0;    // value of an expected connected step, in cells of error factor (>= 0)
  double territory_weight = 0.5;  // weight of cells nearer another robot's start, in [0, 1]
  double final_weight = 0.0;      // weight of the final bound beside the time-averaged one (>= 0)
  // The base station's error the planner reduces: "bound" (eq. 11, the
  // factor B(S) = e^-I(S)) or "error_probability" (the exact error of the
  // fused decision, per map eq. 8's P_e(S) / P_e(0)).
  std::string objective = "bound";
  template <class A> void visit(A& a) {
    a("steps", steps);
    a("beam_width", beam_width);
    a("branching", branching);
    a("connect_weight", connect_weight);
    a("territory_weight", territory_weight);
    a("final_weight", final_weight);
    a("objective", objective);
  }
};

struct PlannerConfig {
  std::string strategy = "comm_aware";
  double lane_spacing_m = 0.0;  // lawnmower lane spacing; 0 = 1.5 x sensing range
  HorizonConfig horizon;
  template <class A> void visit(A& a) {
    a("strategy", strategy);
    a("lane_spacing_m", lane_spacing_m);
    a("horizon", horizon);
  }
};

struct Scenario {
  // The YAML key `name` when given (results/scenario.yaml carries it), else
  // the file stem; not in visit(), so to_yaml() and run_id() leave it out.
  std::string name = "scenario";
  std::uint64_t seed = 1;
  int steps = 150;
  WorkspaceConfig workspace;
  BaseStationConfig base_station;
  TargetsConfig targets;
  double prior = 0.5;
  std::vector<RobotConfig> robots{{{5.0, 5.0}}, {{25.0, 5.0}}, {{15.0, 27.0}}};
  MotionConfig motion;
  SensingConfig sensing;
  ChannelConfig channel;
  AssessmentConfig assessment;
  PlannerConfig planner;
  template <class A> void visit(A& a) {
    a("seed", seed);
    a("steps", steps);
    a("workspace", workspace);
    a("base_station", base_station);
    a("targets", targets);
    a("prior", prior);
    a("robots", robots);
    a("motion", motion);
    a("sensing", sensing);
    a("channel", channel);
    a("assessment", assessment);
    a("planner", planner);
  }
};

// A bad scenario: `what()` names the file, line and dotted key.
class ConfigError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Hard limits of a scenario (README, "Bad input and limits").
// The largest team the distributed system is tested at: 64 robots (66
// processes per run; tests/e2e/team_e2e.sh, case team64).
constexpr std::size_t kMaxRobots = 64;                // `robots`
constexpr std::size_t kMaxScenarioBytes = 4u << 20;   // a scenario file: 4 MiB
constexpr double kMaxFieldPowerDb = 500.0;            // |K_db| + path loss + 10 (xi + omega)

// The resource ceiling: the loader estimates what a scenario needs (memory of
// the grid, the robots' maps, the sensing and motion disks and the predictors;
// inner-loop operations over all steps; bytes of output) and refuses one
// beyond these, naming the key that dominates and the limit.
struct ResourceLimits {
  double memory_bytes = 4.0 * (1ull << 30);  // 4 GiB
  double work = 2e12;                        // inner-loop operations (~1.5 ns each here: ~50 min)
  double output_bytes = 4.0 * (1ull << 30);  // 4 GiB of CSV
  // --allow-large: every ceiling 64 times higher.
  static ResourceLimits large();
};
struct ResourceEstimate {
  double memory_bytes = 0, work = 0, output_bytes = 0;
};
// What one run needs (`runs` runs, `parallel` of them at once, for Monte Carlo).
ResourceEstimate estimate_resources(const Scenario& s, double runs = 1, double parallel = 1);
// Throws ConfigError naming the dominant key and the limit when over.
void check_resources(const Scenario& s, const ResourceLimits& limits, double runs = 1, double parallel = 1);

// Loads and validates a scenario. `overrides` are "dotted.key=yaml_value"
// strings (the --set flag), applied before validation. Throws ConfigError for
// a file that is missing, not a regular file, empty, larger than
// kMaxScenarioBytes, not one YAML document of plain keys, invalid, or beyond
// `limits`.
Scenario load_scenario(const std::string& path, const std::vector<std::string>& overrides = {},
                       const ResourceLimits& limits = {});
// Parses a scenario from YAML text (`origin` names it in messages); empty
// text gives the defaults.
Scenario parse_scenario(const std::string& yaml_text, const std::string& origin,
                        const std::vector<std::string>& overrides = {}, const ResourceLimits& limits = {});

// An override with the flag a user typed for it, which messages name:
// {"planner.strategy=horizon", "--strategy horizon"} fails as "--strategy
// horizon: key 'planner.strategy': ...". The overloads above name each of
// theirs "--set KEY".
struct Override {
  std::string spec;  // "dotted.key=yaml_value", as for --set
  std::string flag;  // empty: "--set KEY"
};
Scenario load_scenario(const std::string& path, const std::vector<Override>& overrides, const ResourceLimits& limits);
Scenario parse_scenario(const std::string& yaml_text, const std::string& origin, const std::vector<Override>& overrides,
                        const ResourceLimits& limits);

// A whole decimal number without sign, spaces or suffix that fits 64 bits
// ("18446744073709551615" yes; "-1", "1x", "2^64", "" no).
std::optional<std::uint64_t> parse_unsigned(const std::string& text);
// The scenario as YAML, every key written (defaults included).
std::string to_yaml(const Scenario& s);

// The values of `--sweep KEY=TEXT`, each as YAML text for a KEY=VALUE override:
// TEXT a YAML flow list ("[16, 18, 20]", "[[1, 1], [2, 2]]") gives its items;
// any other TEXT is split at the commas outside brackets, braces and quotes
// ("16,18,20", "[1,1],[2,2]"). Throws ConfigError naming the flag for no value,
// an empty or non-YAML value, or a value given twice.
std::vector<std::string> parse_sweep_values(const std::string& key, const std::string& text);

// Names of the planner strategies known to the registry (for validation).
std::vector<std::string> known_strategies();

}  // namespace cas
