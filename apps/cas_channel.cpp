// cas_channel: the channel tools.
//   cas_channel field   --scenario FILE [--seed N] --out F.csv
//   cas_channel fit     (--scenario FILE | --base-station X,Y [--cell-m H]) --samples S.csv
//                       [--predictive plugin|posterior]
//   cas_channel predict (--scenario FILE | --base-station X,Y [--cell-m H]) --samples S.csv --query Q.csv
//                       [--true-params] [--noise-db N] [--snr-threshold-db T | --threshold-db P] [--predictive ...]
// Samples: CSV with header x_m,y_m,power_db; queries: x_m,y_m. The base station
// position and (for the field) everything else come from the scenario; the
// flags override its channel.noise_db, channel.snr_threshold_db and
// assessment.predictive; --base-station replaces the scenario file (the
// defaults around the points). `predict` writes to standard error what it used:
// the parameters (estimated or given) and the threshold behind p_connected.
// Exit status: 0 done, 2 bad scenario, arguments or input files, 1 failure.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cas/atomic_file.hpp"
#include "cas/channel.hpp"
#include "cas/channel_fit.hpp"
#include "cas/config.hpp"
#include "cas/csv.hpp"
#include "cas/detection.hpp"
#include "channel_inputs.hpp"

namespace {

using cas::InputError;

// A result that is not a finite number is a failure, never a row of output.
double finite(double v, const char* what) {
  if (!std::isfinite(v)) throw std::runtime_error(std::string("the ") + what + " is not a finite number");
  return v;
}

int cmd_field(const cas::Scenario& s, const std::string& out) {
  const cas::Grid g(s.workspace);
  const cas::ChannelField f(s, g);
  for (cas::Cell c = 0; c < g.size(); ++c) finite(f.power_db(c), "channel field");
  try {
    cas::write_file_atomically(out, cas::channel_field_csv(g, f));
  } catch (const std::runtime_error& e) {
    throw InputError(std::string("--out: ") + e.what());
  }
  if (f.shadowing_stats().clipped_fraction > 0)
    std::cerr << fmt::format("cas_channel: warning: circulant embedding clipped {:.3g} of the eigenvalue mass\n",
                             f.shadowing_stats().clipped_fraction);
  return 0;
}

int cmd_fit(const cas::Scenario& s, const std::string& samples_path) {
  const cas::ChannelSamples smp = cas::read_channel_samples(samples_path, s);
  const cas::ChannelFit f = cas::fit_channel(s, smp.pos, smp.value);
  const cas::ChannelParams& p = f.params;
  nlohmann::json j;
  if (f.estimator == "ml") j["fit_samples"] = f.fit_samples;
  j["K_db"] = finite(p.K_db, "fitted K_db");
  j["n_pl"] = finite(p.n_pl, "fitted n_pl");
  j["xi_db"] = finite(p.xi_db, "fitted xi_db");
  j["beta_m"] = finite(p.beta_m, "fitted beta_m");
  j["omega_db"] = finite(p.omega_db, "fitted omega_db");
  j["samples"] = f.samples;
  j["estimator"] = f.estimator;
  j["sites"] = f.sites;
  if (f.repeat_noise_db >= 0) j["repeat_noise_db"] = f.repeat_noise_db;
  if (f.estimator == "ml") {
    // The posterior's spread (channel_fit.hpp): SDs of the trend, 95 %
    // intervals of the covariance parameters.
    j["predictive"] = s.assessment.predictive;
    j["K_db_sd"] = f.K_sd;
    if (std::isfinite(f.n_pl_sd)) j["n_pl_sd"] = f.n_pl_sd;
    j["xi_db_ci95"] = {f.xi_ci.lo, f.xi_ci.hi};
    j["beta_m_ci95"] = {f.beta_ci.lo, f.beta_ci.hi};
    j["omega_db_ci95"] = {f.omega_ci.lo, f.omega_ci.hi};
  }
  std::cout << j.dump(2) << "\n";
  return 0;
}

int cmd_predict(const cas::Scenario& s, const std::string& samples_path, const std::string& query_path, bool true_params) {
  const cas::ChannelSamples smp = cas::read_channel_samples(samples_path, s);
  const cas::CsvTable q = cas::read_channel_queries(query_path, s);
  std::vector<cas::Point2> queries;
  for (const auto& r : q.rows) queries.push_back({r[0], r[1]});
  const cas::ChannelPredictionReport rep = cas::predict_channel_report(s, smp.pos, smp.value, queries, true_params);
  const auto& pred = rep.points;
  const cas::ChannelParams& p = rep.params;
  std::ostringstream os;
  os << "x_m,y_m,mean_db,std_db,p_connected\n";
  for (std::size_t i = 0; i < pred.size(); ++i)
    os << fmt::format("{},{},{},{},{}\n", queries[i][0], queries[i][1], finite(pred[i].mean_db, "predicted mean"),
                      finite(pred[i].std_db, "predicted standard deviation"),
                      finite(pred[i].p_connected, "connection probability"));
  std::cout << os.str() << std::flush;
  // What it used, after the table (standard error: the table stays the CSV).
  std::cerr << fmt::format(
      "cas_channel: predict used K_db {:.6g}, n_pl {:.6g} (GLS{}), xi_db {:.6g}, beta_m {:.6g}, omega_db {:.6g} ({}) "
      "from {} samples at {} sites; p_connected = Q((P_TH - mean_db) / std_db), P_TH {:.6g} dB = noise_db {:.6g} + "
      "snr_threshold_db {:.6g}\n",
      p.K_db, p.n_pl, rep.predictive == "posterior" ? ", prior n_pl ~ N(3, 1.5^2)" : "", p.xi_db, p.beta_m, p.omega_db,
      true_params ? "given: --true-params"
                  : s.assessment.estimator + " estimate" +
                        (rep.predictive == "posterior" && s.assessment.estimator == "ml"
                             ? ", MAP; integrated over its posterior"
                             : ""),
      rep.samples, rep.sites, rep.power_threshold_db, s.channel.noise_db, s.channel.snr_threshold_db);
  return 0;
}

// A number of a flag's text, or a ConfigError naming the flag.
double flag_number(const std::string& text, const std::string& flag) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(v)) throw cas::ConfigError(flag + " " + text + ": expected a number");
  return v;
}

// The scenario of --base-station X,Y (no scenario file): the defaults, that
// base station, one robot at the origin (unused), and the workspace [0, W] x
// [0, H] of whole cells that holds the base station and every sample and
// query point; validated by the loader as any scenario.
cas::Scenario scenario_around_points(const std::string& base_station, const std::string& cell_text,
                                     const std::string& samples_path, const std::string& query_path,
                                     const std::vector<std::string>& overrides, const cas::ResourceLimits& limits) {
  const auto comma = base_station.find(',');
  if (comma == std::string::npos) throw cas::ConfigError("--base-station " + base_station + ": expected X,Y in metres");
  const double bx = flag_number(base_station.substr(0, comma), "--base-station"),
               by = flag_number(base_station.substr(comma + 1), "--base-station");
  const double cell = cell_text.empty() ? 0.5 : flag_number(cell_text, "--cell-m");
  double w = std::max(bx, cell), h = std::max(by, cell);
  auto extend = [&](const std::string& path, const std::vector<std::string>& columns) {
    if (path.empty()) return;
    cas::CsvTable t;
    try {
      t = cas::read_numeric_csv(path, columns);
    } catch (const std::runtime_error& e) {
      throw InputError(e.what());
    }
    for (const auto& r : t.rows) w = std::max(w, r[0]), h = std::max(h, r[1]);
  };
  extend(samples_path, {"x_m", "y_m", "power_db"});
  extend(query_path, {"x_m", "y_m"});
  if (!(cell > 0)) throw cas::ConfigError("--cell-m " + cell_text + ": must be positive");
  w = std::ceil(w / cell) * cell, h = std::ceil(h / cell) * cell;
  const std::string yaml = fmt::format(
      "seed: 1\nworkspace: {{width_m: {:.17g}, height_m: {:.17g}, cell_m: {:.17g}}}\n"
      "base_station: {{position_m: [{:.17g}, {:.17g}]}}\nrobots: [{{start_m: [0, 0]}}]\n",
      w, h, cell, bx, by);
  return cas::parse_scenario(yaml, "--base-station", overrides, limits);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cas_channel: channel field, parameter fit and prediction"};
  app.require_subcommand(1);
  std::string scenario_path, out, samples, query, seed, noise_db, snr_db, threshold_db, predictive, base_station,
      cell_m;
  bool true_params = false, allow_large = false;
  auto* field = app.add_subcommand("field", "write the true channel field of a scenario");
  field->add_option("--scenario", scenario_path, "scenario YAML")->required();
  field->add_option("--seed", seed, "override the scenario seed");
  field->add_option("--out", out, "output CSV")->required();
  auto* fit = app.add_subcommand("fit", "estimate K_db, n_pl, xi_db, beta_m, omega_db from samples");
  fit->add_option("--scenario", scenario_path, "scenario YAML (base station position; or --base-station)");
  fit->add_option("--samples", samples, "CSV x_m,y_m,power_db")->required();
  auto* predict = app.add_subcommand("predict", "predict the channel at query points");
  predict->add_option("--scenario", scenario_path, "scenario YAML (or --base-station)");
  predict->add_option("--samples", samples, "CSV x_m,y_m,power_db")->required();
  predict->add_option("--query", query, "CSV x_m,y_m")->required();
  for (auto* sub : {field, fit, predict})
    sub->add_flag("--allow-large", allow_large, "raise the scenario's resource ceiling 64-fold (README: limits)");
  predict->add_flag("--true-params", true_params, "use the scenario's xi, beta, omega instead of estimating them");
  predict->add_option("--noise-db", noise_db, "receiver noise power sigma_th^2 in dB (channel.noise_db)");
  auto* snr = predict->add_option("--snr-threshold-db", snr_db, "SNR threshold in dB (channel.snr_threshold_db)");
  predict->add_option("--threshold-db", threshold_db, "power threshold P_TH in dB (sets snr_threshold_db = P_TH - noise)")
      ->excludes(snr);
  for (auto* sub : {fit, predict}) {
    sub->add_option("--predictive", predictive, "plugin or posterior (assessment.predictive)");
    sub->add_option("--base-station", base_station,
                    "X,Y in metres, instead of --scenario: the defaults, this base station, and the workspace [0, W] x "
                    "[0, H] of whole cells around it and the points");
    sub->add_option("--cell-m", cell_m, "with --base-station: the cell size in metres (default 0.5)");
  }
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  try {
    std::vector<std::string> overrides;
    if (!seed.empty()) {
      if (!cas::parse_unsigned(seed))
        throw cas::ConfigError("--seed " + seed + ": expected an integer in 0.." + std::to_string(UINT64_MAX));
      overrides.push_back("seed=" + seed);
    }
    // Numbers are checked by the loader as any scenario value (key and value
    // in its message).
    if (!noise_db.empty()) overrides.push_back("channel.noise_db=" + noise_db);
    if (!snr_db.empty()) overrides.push_back("channel.snr_threshold_db=" + snr_db);
    if (!predictive.empty()) overrides.push_back("assessment.predictive=" + predictive);
    const cas::ResourceLimits limits = allow_large ? cas::ResourceLimits::large() : cas::ResourceLimits{};
    if (scenario_path.empty() == base_station.empty())
      throw cas::ConfigError("give either --scenario or --base-station");
    if (!cell_m.empty() && base_station.empty()) throw cas::ConfigError("--cell-m goes with --base-station");
    auto scenario = [&](const std::vector<std::string>& ov) {
      if (!scenario_path.empty()) return cas::load_scenario(scenario_path, ov, limits);
      return scenario_around_points(base_station, cell_m, samples, *predict ? query : "", ov, limits);
    };
    if (!threshold_db.empty()) {
      // P_TH = noise_db + snr_threshold_db: the noise of --noise-db, else the
      // scenario's.
      const cas::Scenario base = scenario(overrides);
      const double p_th = flag_number(threshold_db, "--threshold-db");
      overrides.push_back(fmt::format("channel.snr_threshold_db={:.17g}", p_th - base.channel.noise_db));
    }
    const cas::Scenario s = scenario(overrides);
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
