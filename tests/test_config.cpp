// Scenario loading: the schema of the issue, defaults, YAML round trip,
// --set overrides, and one test per class of bad input (the message must name
// the key and the file line).
#include <gtest/gtest.h>

#include <cmath>

#include "cas/config.hpp"
#include "cas/run_id.hpp"
#include "test_util.hpp"

namespace cas {
namespace {

// The example of the issue, verbatim.
const char* kIssueExample = R"(seed: 1
steps: 150
workspace: {width_m: 30, height_m: 30, cell_m: 0.5}
base_station: {position_m: [15, 15]}
targets: {density: 0.05}        # or  positions_m: [[x, y], ...]
prior: 0.5
robots: [{start_m: [5, 5]}, {start_m: [25, 5]}, {start_m: [15, 27]}]
motion: {d_max_m: 2.0}
sensing: {A: 5.0, nu: 0.5, epsilon: 1.0, range_m: 3.0}
channel: {K_db: -40, n_pl: 2.0, xi_db: 4.0, beta_m: 4.0, omega_db: 1.9975,
          noise_db: -80, snr_threshold_db: 22}
assessment: {prior_fraction: 0.01, share_measurements: false, estimate_parameters: true}
planner: {strategy: comm_aware}  # comm_aware | sensing_only | comm_only | lawnmower | random
)";

std::string error_of(const std::string& yaml, const std::vector<std::string>& overrides = {}) {
  try {
    parse_scenario(yaml, "s.yaml", overrides);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Config, AcceptsTheIssueSchema) {
  const Scenario s = parse_scenario(kIssueExample, "example.yaml");
  EXPECT_EQ(s.seed, 1u);
  EXPECT_EQ(s.steps, 150);
  EXPECT_DOUBLE_EQ(s.workspace.cell_m, 0.5);
  ASSERT_EQ(s.robots.size(), 3u);
  EXPECT_DOUBLE_EQ(s.robots[2].start_m[1], 27.0);
  EXPECT_DOUBLE_EQ(s.channel.omega_db, 1.9975);
  EXPECT_EQ(s.planner.strategy, "comm_aware");
  EXPECT_TRUE(s.assessment.estimate_parameters);
}

TEST(Config, PaperScenarioHasThePaperValues) {
  const Scenario s = test::paper_scenario();
  EXPECT_EQ(s.name, "paper");
  EXPECT_EQ(s.robots.size(), 3u);
  EXPECT_DOUBLE_EQ(s.motion.d_max_m, 2.0);
  EXPECT_DOUBLE_EQ(s.sensing.A, 5.0);
  EXPECT_DOUBLE_EQ(s.sensing.nu, 0.5);
  EXPECT_DOUBLE_EQ(s.sensing.epsilon, 1.0);
  EXPECT_DOUBLE_EQ(s.sensing.range_m, 3.0);
  EXPECT_DOUBLE_EQ(s.channel.K_db, -40);
  EXPECT_DOUBLE_EQ(s.channel.n_pl, 2);
  EXPECT_DOUBLE_EQ(s.channel.xi_db, 4);
  EXPECT_DOUBLE_EQ(s.channel.beta_m, 4);
  EXPECT_DOUBLE_EQ(s.channel.omega_db, 1.9975);
  EXPECT_DOUBLE_EQ(s.channel.noise_db, -80);
  EXPECT_DOUBLE_EQ(s.channel.snr_threshold_db, 22);
  EXPECT_DOUBLE_EQ(s.prior, 0.5);
  EXPECT_DOUBLE_EQ(s.assessment.prior_fraction, 0.01);
}

TEST(Config, EveryShippedScenarioLoads) {
  for (const char* f : {"scenarios/paper.yaml", "scenarios/corner_base.yaml", "scenarios/large.yaml"})
    EXPECT_NO_THROW(load_scenario(test::source_path(f))) << f;
}

TEST(Config, LargeScenarioIsLarge) {
  const Scenario s = load_scenario(test::source_path("scenarios/large.yaml"));
  EXPECT_GE(std::lround(s.workspace.width_m / s.workspace.cell_m) * std::lround(s.workspace.height_m / s.workspace.cell_m),
            1000 * 1000);
  EXPECT_GE(s.robots.size(), 16u);
}

TEST(Config, EmptyFileGivesDefaults) {
  const Scenario s = parse_scenario("", "empty.yaml");
  const Scenario d;
  EXPECT_EQ(to_yaml(s), to_yaml(d));
}

TEST(Config, YamlRoundTrip) {
  Scenario s = parse_scenario(kIssueExample, "example.yaml");
  s.targets.positions_m = {{1.25, 2.5}, {10, 20}};
  s.assessment.share_measurements = true;
  s.planner.strategy = "lawnmower";
  s.channel.omega_db = 0.1 + 0.2;  // not exactly representable in short decimal
  const std::string y1 = to_yaml(s);
  const Scenario back = parse_scenario(y1, "roundtrip.yaml");
  EXPECT_EQ(to_yaml(back), y1);
  EXPECT_EQ(back.channel.omega_db, s.channel.omega_db);
  EXPECT_EQ(back.targets.positions_m.size(), 2u);
  EXPECT_TRUE(back.assessment.share_measurements);
}

TEST(Config, SetOverridesAnyKey) {
  const Scenario s = parse_scenario(kIssueExample, "x.yaml",
                                    {"workspace.cell_m=0.25", "robots.1.start_m=[7, 8]", "planner.strategy=random",
                                     "assessment.share_measurements=true", "targets.positions_m=[[1, 1]]"});
  EXPECT_DOUBLE_EQ(s.workspace.cell_m, 0.25);
  EXPECT_DOUBLE_EQ(s.robots[1].start_m[0], 7);
  EXPECT_DOUBLE_EQ(s.robots[1].start_m[1], 8);
  EXPECT_EQ(s.planner.strategy, "random");
  EXPECT_TRUE(s.assessment.share_measurements);
  ASSERT_EQ(s.targets.positions_m.size(), 1u);
  // A key absent from the file is created.
  EXPECT_DOUBLE_EQ(parse_scenario("seed: 3\n", "x.yaml", {"channel.xi_db=6"}).channel.xi_db, 6);
}

// --- one test per class of error -------------------------------------------

TEST(ConfigErrors, UnknownKeyNamesKeyAndLine) {
  const auto e = error_of("seed: 1\nchannel:\n  K_db: -40\n  betta_m: 4\n");
  EXPECT_NE(e.find("s.yaml:4"), std::string::npos) << e;
  EXPECT_NE(e.find("channel.betta_m"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key"), std::string::npos) << e;
  EXPECT_NE(e.find("beta_m"), std::string::npos) << e;  // lists the known keys
}

TEST(ConfigErrors, UnknownTopLevelKey) {
  const auto e = error_of("seed: 1\nstepz: 10\n");
  EXPECT_NE(e.find("s.yaml:2"), std::string::npos) << e;
  EXPECT_NE(e.find("'stepz'"), std::string::npos) << e;
}

TEST(ConfigErrors, WrongType) {
  const auto e = error_of("steps: many\n");
  EXPECT_NE(e.find("s.yaml:1"), std::string::npos) << e;
  EXPECT_NE(e.find("'steps'"), std::string::npos) << e;
  EXPECT_NE(e.find("integer"), std::string::npos) << e;
  EXPECT_NE(error_of("workspace: 5\n").find("mapping"), std::string::npos);
  EXPECT_NE(error_of("base_station: {position_m: [1, 2, 3]}\n").find("[x, y]"), std::string::npos);
  EXPECT_NE(error_of("seed: -4\n").find("non-negative"), std::string::npos);
}

TEST(ConfigErrors, NegativeCellSize) {
  const auto e = error_of("workspace: {width_m: 30, height_m: 30, cell_m: -0.5}\n");
  EXPECT_NE(e.find("s.yaml:1"), std::string::npos) << e;
  EXPECT_NE(e.find("workspace.cell_m"), std::string::npos) << e;
  EXPECT_NE(e.find("> 0"), std::string::npos) << e;
}

TEST(ConfigErrors, WorkspaceNotWholeCells) {
  const auto e = error_of("workspace:\n  width_m: 30.2\n  height_m: 30\n  cell_m: 0.5\n");
  EXPECT_NE(e.find("s.yaml:2"), std::string::npos) << e;
  EXPECT_NE(e.find("workspace.width_m"), std::string::npos) << e;
}

TEST(ConfigErrors, RobotOutsideWorkspace) {
  const auto e = error_of("robots:\n  - start_m: [5, 5]\n  - start_m: [31, 5]\n");
  EXPECT_NE(e.find("s.yaml:3"), std::string::npos) << e;
  EXPECT_NE(e.find("robots.1.start_m"), std::string::npos) << e;
  EXPECT_NE(e.find("outside"), std::string::npos) << e;
}

TEST(ConfigErrors, StepsBelowOne) {
  const auto e = error_of("seed: 2\nsteps: 0\n");
  EXPECT_NE(e.find("s.yaml:2"), std::string::npos) << e;
  EXPECT_NE(e.find("'steps'"), std::string::npos) << e;
}

TEST(ConfigErrors, ProbabilityOutOfRange) {
  EXPECT_NE(error_of("prior: 1.5\n").find("'prior'"), std::string::npos);
  EXPECT_NE(error_of("prior: 0\n").find("(0, 1)"), std::string::npos);
  EXPECT_NE(error_of("targets: {density: -0.1}\n").find("targets.density"), std::string::npos);
  EXPECT_NE(error_of("assessment: {prior_fraction: 2}\n").find("assessment.prior_fraction"), std::string::npos);
}

TEST(ConfigErrors, NonPositiveModelParameters) {
  EXPECT_NE(error_of("channel: {beta_m: 0}\n").find("channel.beta_m"), std::string::npos);
  EXPECT_NE(error_of("channel: {omega_db: -1}\n").find("channel.omega_db"), std::string::npos);
  EXPECT_NE(error_of("sensing: {range_m: 0}\n").find("sensing.range_m"), std::string::npos);
  EXPECT_NE(error_of("sensing: {epsilon: 0}\n").find("sensing.epsilon"), std::string::npos);
  EXPECT_NE(error_of("motion: {d_max_m: 0.1}\n").find("motion.d_max_m"), std::string::npos);
}

TEST(ConfigErrors, UnknownStrategyListsKnownOnes) {
  const auto e = error_of("planner: {strategy: greedy}\n");
  EXPECT_NE(e.find("s.yaml:1"), std::string::npos) << e;
  EXPECT_NE(e.find("greedy"), std::string::npos) << e;
  for (const char* k : {"comm_aware", "sensing_only", "comm_only", "lawnmower", "random"})
    EXPECT_NE(e.find(k), std::string::npos) << e;
}

TEST(ConfigErrors, UnknownPredictiveListsKnownOnes) {
  // assessment.predictive (issue 25): plugin (the default) or posterior.
  const auto e = error_of("seed: 1\nassessment: {predictive: bayes}\n");
  EXPECT_NE(e.find("s.yaml:2"), std::string::npos) << e;
  EXPECT_NE(e.find("assessment.predictive"), std::string::npos) << e;
  EXPECT_NE(e.find("known: plugin, posterior"), std::string::npos) << e;
  EXPECT_EQ(Scenario{}.assessment.predictive, "plugin");
}

TEST(ConfigErrors, TargetOutsideWorkspace) {
  const auto e = error_of("targets:\n  positions_m: [[1, 1], [40, 1]]\n");
  EXPECT_NE(e.find("targets.positions_m.1"), std::string::npos) << e;
}

TEST(ConfigErrors, NotYaml) {
  const auto e = error_of("seed: 1\nchannel: {K_db: -40\n");
  EXPECT_NE(e.find("s.yaml:"), std::string::npos) << e;
  EXPECT_NE(e.find("not valid YAML"), std::string::npos) << e;
}

TEST(ConfigErrors, BadOverride) {
  EXPECT_NE(error_of("seed: 1\n", {"workspace.cel_m=0.3"}).find("--set workspace.cel_m"), std::string::npos);
  EXPECT_NE(error_of("seed: 1\n", {"steps=-3"}).find("--set steps"), std::string::npos);
  EXPECT_NE(error_of("seed: 1\n", {"noequals"}).find("KEY=VALUE"), std::string::npos);
  EXPECT_NE(error_of(kIssueExample, {"robots.7.start_m=[1, 1]"}).find("past the end"), std::string::npos);
}

// An override given with its flag is named by it, in every kind of message:
// a bad value, a bad key, a bad spec; without a flag it reads "--set KEY".
TEST(ConfigErrors, AnOverrideIsNamedByItsFlag) {
  const auto error_with = [](const std::vector<Override>& ov) {
    try {
      parse_scenario("seed: 1\n", "s.yaml", ov, ResourceLimits{});
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  const std::string typo = error_with({{"planner.strategy=lawnmover", "--strategy lawnmover"}});
  EXPECT_EQ(typo.rfind("--strategy lawnmover: key 'planner.strategy': unknown strategy 'lawnmover'", 0), 0u) << typo;
  EXPECT_EQ(typo.find("--set"), std::string::npos) << typo;
  const std::string key = error_with({{"planner.horizon.depth=3", "--strategy horizon:depth=3"}});
  EXPECT_EQ(key.rfind("--strategy horizon:depth=3: key 'planner.horizon.depth'", 0), 0u) << key;
  const std::string value = error_with({{"steps=[1", "--steps x"}});
  EXPECT_EQ(value.rfind("--steps x", 0), 0u) << value;
  const std::string spec = error_with({{"noequals", "--strategy x"}});
  EXPECT_EQ(spec.rfind("--strategy x: expected KEY=VALUE", 0), 0u) << spec;
  const std::string plain = error_with({{"steps=0", ""}});
  EXPECT_EQ(plain.rfind("--set steps: key 'steps'", 0), 0u) << plain;
  // The later of two overrides of one key names it.
  const std::string later = error_with({{"steps=3", ""}, {"steps=0", "--steps 0"}});
  EXPECT_EQ(later.rfind("--steps 0: key 'steps'", 0), 0u) << later;
}

TEST(ConfigErrors, MissingFile) {
  try {
    load_scenario("/nonexistent/x.yaml");
    FAIL();
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/x.yaml"), std::string::npos);
  }
}

// `name` (a results folder's scenario.yaml carries it) names the scenario
// instead of the file stem, and stays out of to_yaml() and the run id.
TEST(Config, TheNameKeyNamesTheScenario) {
  const Scenario p = test::paper_scenario();
  const Scenario named = parse_scenario("name: my-study\nseed: 4\n", "text");
  EXPECT_EQ(named.name, "my-study");
  EXPECT_EQ(named.seed, 4u);
  EXPECT_EQ(parse_scenario("seed: 4\n", "text").name, "scenario");
  EXPECT_EQ(to_yaml(named).find("name"), std::string::npos);
  EXPECT_EQ(parse_scenario(resolved_yaml(p), "text").name, "paper");
  EXPECT_EQ(to_yaml(parse_scenario(resolved_yaml(p), "text")), to_yaml(p));
  Scenario odd = p;
  odd.name = "null";  // a stem YAML would read as null is quoted
  EXPECT_EQ(parse_scenario(resolved_yaml(odd), "text").name, "null");
  for (const char* bad : {"name: [a]\n", "name: a/b\n", "name: ..\n", "name: ~\n"})
    EXPECT_THROW(parse_scenario(bad, "text"), ConfigError) << bad;
}

}  // namespace
}  // namespace cas
