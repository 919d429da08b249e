// cas_channel: the channel tools.
//   cas_channel field   --scenario FILE [--seed N] --out F.csv
//   cas_channel fit     --scenario FILE --samples S.csv
//   cas_channel predict --scenario FILE --samples S.csv --query Q.csv [--true-params]
// Samples: CSV with header x_m,y_m,power_db; queries: x_m,y_m. The base station
// position and (for the field) everything else come from the scenario.
// Exit status: 0 done, 2 bad scenario, arguments or input files, 1 failure.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cas/channel.hpp"
#include "cas/config.hpp"
#include "cas/csv.hpp"
#include "cas/detection.hpp"
#include "cas/estimator.hpp"
#include "cas/predictor.hpp"
#include "cas/rng.hpp"

namespace {

struct InputError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Samples {
  std::vector<cas::Point2> pos;
  std::vector<double> value;
};

Samples read_samples(const std::string& path, const cas::Scenario& s) {
  cas::CsvTable t;
  try {
    t = cas::read_numeric_csv(path, {"x_m", "y_m", "power_db"});
  } catch (const std::runtime_error& e) {
    throw InputError(e.what());
  }
  Samples out;
  for (std::size_t i = 0; i < t.rows.size(); ++i) {
    const auto& r = t.rows[i];
    if (r[0] < 0 || r[1] < 0 || r[0] > s.workspace.width_m || r[1] > s.workspace.height_m)
      throw InputError(fmt::format("{}: sample {} at ({}, {}) is outside the workspace {} x {} m", path, i + 1, r[0],
                                   r[1], s.workspace.width_m, s.workspace.height_m));
    out.pos.push_back({r[0], r[1]});
    out.value.push_back(r[2]);
  }
  if (out.pos.size() < 3) throw InputError(path + ": at least 3 samples are needed, got " + std::to_string(out.pos.size()));
  return out;
}

cas::PathLoss path_loss(const cas::Scenario& s) { return {s.base_station.position_m, s.channel.min_distance_m}; }

int cmd_field(const cas::Scenario& s, const std::string& out) {
  const cas::Grid g(s.workspace);
  const cas::ChannelField f(s, g);
  {
    std::ofstream o(out + ".tmp", std::ios::binary);
    if (!o) throw InputError("cannot write " + out);
    o << cas::channel_field_csv(g, f);
    if (!o.flush()) throw InputError("error writing " + out);
  }
  std::filesystem::rename(out + ".tmp", out);
  if (f.shadowing_stats().clipped_fraction > 0)
    std::cerr << fmt::format("cas_channel: warning: circulant embedding clipped {:.3g} of the eigenvalue mass\n",
                             f.shadowing_stats().clipped_fraction);
  return 0;
}

cas::ChannelPredictor make_predictor(const cas::Scenario& s, const Samples& smp, bool true_params) {
  cas::AssessmentConfig a = s.assessment;
  a.max_trend_samples = std::max<int>(a.max_trend_samples, static_cast<int>(smp.pos.size()));
  std::optional<cas::ChannelParams> tp;
  if (true_params) tp = cas::ChannelParams::from(s.channel);
  cas::ChannelPredictor p(cas::Grid(s.workspace), path_loss(s), a, tp);
  for (std::size_t i = 0; i < smp.pos.size(); ++i) p.add_sample_at(smp.pos[i], smp.value[i]);
  return p;
}

// The ml fit uses at most this many samples, in a seeded random order (a good
// Vecchia ordering): memory and time stay bounded (O(n m^2)) whatever the
// file holds, and beyond ~10^4 samples the covariance parameters are
// determined far more tightly than they vary between fields.
constexpr std::size_t kMaxFitSamples = 20000;

int cmd_fit(const cas::Scenario& s, const std::string& samples_path) {
  const Samples smp = read_samples(samples_path, s);
  nlohmann::json j;
  if (s.assessment.estimator == "ml") {
    const std::size_t N = smp.pos.size(), n = std::min(N, kMaxFitSamples);
    std::vector<std::size_t> order(N);
    for (std::size_t i = 0; i < N; ++i) order[i] = i;
    cas::Rng rng(s.seed, cas::Purpose::survey, 1);
    for (std::size_t i = 0; i < n; ++i) std::swap(order[i], order[i + rng.below(N - i)]);  // partial Fisher-Yates
    const auto pl = path_loss(s);
    cas::VecchiaReml v(10, s.workspace.cell_m, s.workspace.width_m, s.workspace.height_m);
    for (std::size_t i = 0; i < n; ++i) v.add(smp.pos[order[i]], smp.value[order[i]], pl.log_term(smp.pos[order[i]]));
    const cas::CovarianceEstimate e = v.fit();
    j["K_db"] = e.K_db, j["n_pl"] = e.n_pl, j["xi_db"] = e.xi_db, j["beta_m"] = e.beta_m, j["omega_db"] = e.omega_db;
    j["fit_samples"] = n;
  } else {
    cas::AssessmentConfig a = s.assessment;  // the trend from the first max_trend_samples (bounded)
    cas::ChannelPredictor pred(cas::Grid(s.workspace), path_loss(s), a, std::nullopt);
    for (std::size_t i = 0; i < smp.pos.size(); ++i) pred.add_sample_at(smp.pos[i], smp.value[i]);
    const cas::ChannelParams p = pred.params();
    j["K_db"] = p.K_db, j["n_pl"] = p.n_pl, j["xi_db"] = p.xi_db, j["beta_m"] = p.beta_m, j["omega_db"] = p.omega_db;
  }
  j["samples"] = smp.pos.size();
  j["estimator"] = s.assessment.estimator;
  std::cout << j.dump(2) << "\n";
  return 0;
}

int cmd_predict(const cas::Scenario& s, const std::string& samples_path, const std::string& query_path, bool true_params) {
  const Samples smp = read_samples(samples_path, s);
  cas::CsvTable q;
  try {
    q = cas::read_numeric_csv(query_path, {"x_m", "y_m"});
  } catch (const std::runtime_error& e) {
    throw InputError(e.what());
  }
  auto pred = make_predictor(s, smp, true_params);
  const cas::LinkModel link(s.channel);
  std::ostringstream os;
  os << "x_m,y_m,mean_db,std_db,p_connected\n";
  std::vector<cas::Prediction> out;
  for (const auto& r : q.rows) {
    const cas::Point2 pt{r[0], r[1]};
    pred.predict(pt, {pt}, out);
    const double pc = cas::q_function((link.power_threshold_db() - out[0].mean_db) / out[0].std_db);  // eq. 13
    os << fmt::format("{},{},{},{},{}\n", r[0], r[1], out[0].mean_db, out[0].std_db, pc);
  }
  std::cout << os.str();
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cas_channel: channel field, parameter fit and prediction"};
  app.require_subcommand(1);
  std::string scenario_path, out, samples, query;
  std::optional<std::uint64_t> seed;
  bool true_params = false;
  auto* field = app.add_subcommand("field", "write the true channel field of a scenario");
  field->add_option("--scenario", scenario_path, "scenario YAML")->required();
  field->add_option("--seed", seed, "override the scenario seed");
  field->add_option("--out", out, "output CSV")->required();
  auto* fit = app.add_subcommand("fit", "estimate K_db, n_pl, xi_db, beta_m, omega_db from samples");
  fit->add_option("--scenario", scenario_path, "scenario YAML (base station position)")->required();
  fit->add_option("--samples", samples, "CSV x_m,y_m,power_db")->required();
  auto* predict = app.add_subcommand("predict", "predict the channel at query points");
  predict->add_option("--scenario", scenario_path, "scenario YAML")->required();
  predict->add_option("--samples", samples, "CSV x_m,y_m,power_db")->required();
  predict->add_option("--query", query, "CSV x_m,y_m")->required();
  predict->add_flag("--true-params", true_params, "use the scenario's xi, beta, omega instead of estimating them");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  try {
    std::vector<std::string> overrides;
    if (seed) overrides.push_back("seed=" + std::to_string(*seed));
    const cas::Scenario s = cas::load_scenario(scenario_path, overrides);
    if (*field) return cmd_field(s, out);
    if (*fit) return cmd_fit(s, samples);
    return cmd_predict(s, samples, query, true_params);
  } catch (const cas::ConfigError& e) {
    std::cerr << "cas_channel: " << e.what() << "\n";
    return 2;
  } catch (const InputError& e) {
    std::cerr << "cas_channel: " << e.what() << "\n";
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "cas_channel: error: " << e.what() << "\n";
    return 1;
  }
}
