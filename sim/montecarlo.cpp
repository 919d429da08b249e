#include "montecarlo.hpp"

#include <fmt/format.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <mutex>
#include <thread>

#include "results_writer.hpp"
#include "simulation.hpp"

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

std::string aggregate_csv(const std::vector<StrategyAggregate>& rows) {
  std::string s =
      "strategy,runs,final_error_bound_mean,final_error_bound_ci95,final_empirical_error_mean,"
      "final_empirical_error_ci95,time_averaged_error_bound_mean,time_averaged_error_bound_ci95,"
      "time_averaged_empirical_error_mean,time_averaged_empirical_error_ci95,connected_fraction_mean,"
      "connected_fraction_ci95\n";
  for (const auto& r : rows)
    s += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{}\n", r.strategy, r.runs, r.final_error_bound.mean,
                     r.final_error_bound.ci95, r.final_empirical_error.mean, r.final_empirical_error.ci95,
                     r.time_averaged_error_bound.mean, r.time_averaged_error_bound.ci95,
                     r.time_averaged_empirical_error.mean, r.time_averaged_empirical_error.ci95,
                     r.connected_fraction.mean, r.connected_fraction.ci95);
  return s;
}

std::string aggregate_markdown(const std::vector<StrategyAggregate>& rows) {
  std::string s =
      "| strategy | runs | final error bound | final empirical error | time-averaged bound | connected fraction |\n"
      "|---|---|---|---|---|---|\n";
  auto f = [](const MeanCi& m) { return fmt::format("{:.4f} ± {:.4f}", m.mean, m.ci95); };
  for (const auto& r : rows)
    s += fmt::format("| {} | {} | {} | {} | {} | {} |\n", r.strategy, r.runs, f(r.final_error_bound),
                     f(r.final_empirical_error), f(r.time_averaged_error_bound), f(r.connected_fraction));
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
  struct Task {
    std::size_t variant;
    std::uint64_t seed;
  };
  std::vector<std::pair<std::string, Scenario>> variants;  // label, scenario
  std::vector<Task> tasks;
  for (const auto& st : strategies) {
    variants.emplace_back(st, apply_variant(base, parse_variant(st)));
    for (int i = 0; i < runs; ++i) tasks.push_back({variants.size() - 1, base.seed + static_cast<std::uint64_t>(i)});
  }
  std::vector<RunSummary> results(tasks.size());
  std::vector<std::exception_ptr> errors(tasks.size());
  std::atomic<std::size_t> next{0};
  std::mutex progress_mutex;
  int done = 0;
  auto worker = [&] {
    for (;;) {
      const std::size_t i = next.fetch_add(1);
      if (i >= tasks.size()) return;
      try {
        const std::string& label = variants[tasks[i].variant].first;
        Scenario s = variants[tasks[i].variant].second;
        s.seed = tasks[i].seed;
        const auto t0 = std::chrono::steady_clock::now();
        Simulation sim(s);
        ResultsWriter w(out / "runs" / label / fmt::format("seed-{}", s.seed), false);
        StepStatus st;
        for (int k = 0; k < s.steps; ++k) {
          st = sim.step();
          w.write_step(st, sim.base_station().last_rows());
        }
        const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
        w.write_summary(s, sim.base_station(), wall);
        const auto& bs = sim.base_station();
        std::uint64_t outcomes = 0, connected = 0;
        for (const auto& r : bs.records()) outcomes += r.outcomes, connected += r.connected;
        results[i] = {label, s.seed, st.error_bound, st.empirical_error, bs.mean_error_bound(),
                      bs.mean_empirical_error(), outcomes ? double(connected) / outcomes : 0.0, wall};
      } catch (...) {
        errors[i] = std::current_exception();
      }
      if (progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress(++done, static_cast<int>(tasks.size()));
      }
    }
  };
  std::vector<std::thread> pool;
  for (int j = 0; j < std::max(1, jobs); ++j) pool.emplace_back(worker);
  for (auto& t : pool) t.join();
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
  return results;
}

}  // namespace cas
