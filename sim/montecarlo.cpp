#include "montecarlo.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "study.hpp"

namespace cas {

double student_t975(int dof) {
  // Two-sided 95 % quantiles, dof 1..30; the normal 1.96 beyond 120.
  static const double table[] = {12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228,
                                 2.201,  2.179, 2.160, 2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086,
                                 2.080,  2.074, 2.069, 2.064, 2.060, 2.056, 2.052, 2.048, 2.045, 2.042};
  if (dof < 1) return std::nan("");
  if (dof <= 30) return table[dof - 1];
  if (dof <= 40) return 2.042 + (2.021 - 2.042) * (dof - 30) / 10.0;
  if (dof <= 60) return 2.021 + (2.000 - 2.021) * (dof - 40) / 20.0;
  if (dof <= 120) return 2.000 + (1.980 - 2.000) * (dof - 60) / 60.0;
  return 1.960;
}

MeanCi mean_ci95(const std::vector<double>& x) {
  MeanCi r;
  if (x.empty()) return r;
  double sum = 0;
  for (double v : x) sum += v;
  r.mean = sum / static_cast<double>(x.size());
  if (x.size() < 2) return r;
  double ss = 0;
  for (double v : x) ss += (v - r.mean) * (v - r.mean);
  const double sd = std::sqrt(ss / static_cast<double>(x.size() - 1));
  r.ci95 = student_t975(static_cast<int>(x.size()) - 1) * sd / std::sqrt(static_cast<double>(x.size()));
  return r;
}

std::vector<StrategyAggregate> aggregate(const std::vector<RunSummary>& runs) {
  std::vector<std::string> order;
  for (const auto& r : runs)
    if (std::find(order.begin(), order.end(), r.strategy) == order.end()) order.push_back(r.strategy);
  std::vector<StrategyAggregate> out;
  for (const auto& name : order) {
    std::vector<double> a, b, c, d, e;
    for (const auto& r : runs)
      if (r.strategy == name) {
        a.push_back(r.final_error_bound), b.push_back(r.final_empirical_error);
        c.push_back(r.time_averaged_error_bound), d.push_back(r.time_averaged_empirical_error);
        e.push_back(r.connected_fraction);
      }
    out.push_back({name, static_cast<int>(a.size()), mean_ci95(a), mean_ci95(b), mean_ci95(c), mean_ci95(d), mean_ci95(e)});
  }
  return out;
}

std::string csv_field(const std::string& text) {
  if (text.find_first_of(",\"\n\r") == std::string::npos) return text;
  std::string q = "\"";
  for (const char c : text) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string aggregate_csv(const std::vector<StrategyAggregate>& rows, const std::vector<std::string>& keys,
                          const std::vector<std::vector<std::string>>& values) {
  std::string s =
      "strategy,runs,final_error_bound_mean,final_error_bound_ci95,final_empirical_error_mean,"
      "final_empirical_error_ci95,time_averaged_error_bound_mean,time_averaged_error_bound_ci95,"
      "time_averaged_empirical_error_mean,time_averaged_empirical_error_ci95,connected_fraction_mean,"
      "connected_fraction_ci95";
  for (const auto& k : keys) s += "," + csv_field(k);
  s += "\n";
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& r = rows[i];
    s += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{}", csv_field(r.strategy), r.runs, r.final_error_bound.mean,
                     r.final_error_bound.ci95, r.final_empirical_error.mean, r.final_empirical_error.ci95,
                     r.time_averaged_error_bound.mean, r.time_averaged_error_bound.ci95,
                     r.time_averaged_empirical_error.mean, r.time_averaged_empirical_error.ci95,
                     r.connected_fraction.mean, r.connected_fraction.ci95);
    for (std::size_t k = 0; k < keys.size(); ++k) s += "," + csv_field(values.at(i).at(k));
    s += "\n";
  }
  return s;
}

std::string aggregate_markdown(const std::vector<StrategyAggregate>& rows, const std::vector<std::string>& keys,
                               const std::vector<std::vector<std::string>>& values) {
  auto cell = [](std::string t) {
    for (std::size_t p = 0; (p = t.find('|', p)) != std::string::npos; p += 2) t.insert(p, "\\");
    return t;
  };
  std::string s = "| strategy | runs | final error bound | final empirical error | time-averaged bound | connected fraction |";
  std::string rule = "|---|---|---|---|---|---|";
  for (const auto& k : keys) s += " " + cell(k) + " |", rule += "---|";
  s += "\n" + rule + "\n";
  auto f = [](const MeanCi& m) { return fmt::format("{:.4f} ± {:.4f}", m.mean, m.ci95); };
  for (std::size_t i = 0; i < rows.size(); ++i) {
    const auto& r = rows[i];
    s += fmt::format("| {} | {} | {} | {} | {} | {} |", r.strategy, r.runs, f(r.final_error_bound),
                     f(r.final_empirical_error), f(r.time_averaged_error_bound), f(r.connected_fraction));
    for (std::size_t k = 0; k < keys.size(); ++k) s += " " + cell(values.at(i).at(k)) + " |";
    s += "\n";
  }
  return s;
}

StrategyVariant parse_variant(const std::string& text) {
  StrategyVariant v;
  v.label = text;
  std::size_t pos = text.find(':');
  v.strategy = text.substr(0, pos);
  if (v.strategy.empty()) throw ConfigError("--strategy '" + text + "': the strategy name is missing");
  while (pos != std::string::npos) {
    const std::size_t end = text.find(':', pos + 1);
    const std::string kv = text.substr(pos + 1, end == std::string::npos ? std::string::npos : end - pos - 1);
    const std::size_t eq = kv.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == kv.size())
      throw ConfigError("--strategy '" + text + "': '" + kv + "' is not KEY=VALUE");
    v.overrides.push_back("planner." + v.strategy + "." + kv);
    pos = end;
  }
  v.overrides.push_back("planner.strategy=" + v.strategy);
  return v;
}

Scenario apply_variant(const Scenario& s, const StrategyVariant& v) {
  Scenario out = parse_scenario(to_yaml(s), "--strategy " + v.label, v.overrides);
  out.name = s.name;
  return out;
}

std::vector<RunSummary> run_batch(const Scenario& base, const std::vector<std::string>& strategies, int runs,
                                  int jobs, const std::filesystem::path& out,
                                  const std::function<void(int, int)>& progress) {
  StudySpec spec;
  spec.base = base;
  spec.strategies = strategies;
  spec.runs = runs;
  const Study study(spec);
  prepare_study_folder(study, out);
  StudyOptions o;
  o.jobs = jobs;
  if (progress)
    o.progress = [&](const StudyProgress& p) { progress(static_cast<int>(p.done), static_cast<int>(p.total)); };
  run_study(study, out, o);
  std::vector<RunSummary> results;
  for (const auto& r : collect_runs(study, {out})) results.push_back(r.summary);
  return results;
}

}  // namespace cas
