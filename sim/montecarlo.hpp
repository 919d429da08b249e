// Monte Carlo studies: N seeds per strategy, run in parallel, each run's
// results in its own folder, and an aggregate table with 95 % confidence
// intervals per strategy.
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "cas/config.hpp"

namespace cas {

// What one run contributes to the aggregate.
struct RunSummary {
  std::string strategy;
  std::uint64_t seed = 0;
  double final_error_bound = 0, final_empirical_error = 0;
  double time_averaged_error_bound = 0, time_averaged_empirical_error = 0;
  double connected_fraction = 0;
  double wall_seconds = 0;
};

// Mean and half-width of the 95 % confidence interval of the mean (Student t
// with n - 1 degrees of freedom; 0 half-width for n < 2).
struct MeanCi {
  double mean = 0, ci95 = 0;
};
MeanCi mean_ci95(const std::vector<double>& x);
// The 0.975 quantile of Student's t with `dof` degrees of freedom.
double student_t975(int dof);

struct StrategyAggregate {
  std::string strategy;
  int runs = 0;
  MeanCi final_error_bound, final_empirical_error, time_averaged_error_bound, time_averaged_empirical_error,
      connected_fraction;
};
// One row per strategy, in the order the strategies first appear.
std::vector<StrategyAggregate> aggregate(const std::vector<RunSummary>& runs);

// aggregate.csv (the columns are a contract) and a Markdown table. A sweep
// adds a column per swept key at the end (`keys`; `values[row]` one per key).
std::string aggregate_csv(const std::vector<StrategyAggregate>& rows, const std::vector<std::string>& keys = {},
                          const std::vector<std::vector<std::string>>& values = {});
std::string aggregate_markdown(const std::vector<StrategyAggregate>& rows, const std::vector<std::string>& keys = {},
                               const std::vector<std::vector<std::string>>& values = {});
// A CSV field: quoted (RFC 4180) when it holds a comma, a quote or a newline.
std::string csv_field(const std::string& text);

// One entry of a batch's strategy list: a planner name, optionally with
// settings of its own section, "NAME:KEY=VALUE[:KEY=VALUE]...":
// "horizon:connect_weight=30" runs planner.strategy=horizon with
// planner.horizon.connect_weight=30. The whole text labels its results.
struct StrategyVariant {
  std::string label, strategy;
  std::vector<std::string> overrides;  // dotted-key overrides, planner.strategy last
};
// Throws ConfigError (naming the entry) for a malformed entry.
StrategyVariant parse_variant(const std::string& text);
// `s` with the variant's overrides applied and validated (ConfigError naming
// the key); the name is kept.
Scenario apply_variant(const Scenario& s, const StrategyVariant& v);

// Runs `runs` seeds (s.seed, s.seed + 1, ...) of every strategy (a variant) with `jobs`
// threads; run (strategy, seed) writes into out/runs/<strategy>/seed-<seed>/.
// `out` becomes a study folder (study.hpp): runs it already holds complete
// are not run again. Results do not depend on `jobs`. `progress(done, total)` is called from the
// worker threads (serialised). Throws on the first failed run, after the
// others finished.
std::vector<RunSummary> run_batch(const Scenario& s, const std::vector<std::string>& strategies, int runs, int jobs,
                                  const std::filesystem::path& out,
                                  const std::function<void(int, int)>& progress = {});

}  // namespace cas
