// Studies: a sweep over any scenario keys (the cartesian product of their
// values) x a list of strategies x N seeds, every point with the same seeds
// (common random numbers: differences between points are paired). A study is
// a folder: study.json (what it is), scenario.yaml (its scenario), one folder
// per run runs/<label>/seed-<N>/ (each with its own scenario.yaml and a
// summary.json that records the run's scenario hash), and the tables runs.csv,
// aggregate.csv, aggregate.md. It is resumable (a run whose folder is complete
// with the right hash is not run again), can be split into K deterministic
// shards (task t belongs to shard t mod K), and shards merge into the same
// tables as a study run on one machine, byte for byte.
#pragma once

#include <cstdint>
#include <exception>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cas/config.hpp"
#include "montecarlo.hpp"
#include "simulation.hpp"

namespace cas {

// One swept key and its values (YAML text each, parse_sweep_values).
struct SweepAxis {
  std::string key;
  std::vector<std::string> values;
};
// "KEY=VALUES" (--sweep). Throws ConfigError naming the flag for a malformed
// spec or a key that has a flag of its own (seed: --seed and --runs;
// planner.strategy: --strategy; name).
SweepAxis parse_sweep(const std::string& spec);

struct StudySpec {
  Scenario base;                        // after --set, --seed, --steps (and a single --strategy entry)
  std::vector<std::string> strategies;  // --strategy entries (parse_variant)
  std::vector<SweepAxis> axes;          // --sweep, the first outermost
  int runs = 1;                         // seeds base.seed .. base.seed + runs - 1 at every point
  std::vector<std::string> overrides;   // --set/--seed/--steps as given (for the recorded command)
  ResourceLimits limits;
};

// A (point, strategy) of a study: its runs share this scenario but the seed.
struct StudyCell {
  std::string label;                // its folder under runs/: the strategy, then @KEY=VALUE per swept key
  std::string strategy;             // the --strategy entry
  std::vector<std::string> values;  // the point: one value per axis
  Scenario scenario;                // resolved, seed = the first seed
};

// The shard I of K (`--shard I/K`, 0-based).
struct Shard {
  int index = 0, count = 1;
};
// "I/K" or "auto/K" (I from SLURM_ARRAY_TASK_ID, else JOB_COMPLETION_INDEX).
// Throws ConfigError naming the flag.
Shard parse_shard(const std::string& spec);

class Study {
 public:
  // Resolves and validates every cell before anything runs: ConfigError
  // naming the --sweep value or --strategy entry of a bad one.
  explicit Study(StudySpec spec);
  // The study recorded in a study.json (`origin` names it in messages).
  static Study from_manifest(const std::string& json_text, const std::string& origin);

  const StudySpec& spec() const { return spec_; }
  const std::vector<StudyCell>& cells() const { return cells_; }
  std::size_t tasks() const { return cells_.size() * static_cast<std::size_t>(spec_.runs); }
  const StudyCell& cell_of(std::size_t task) const { return cells_[task / static_cast<std::size_t>(spec_.runs)]; }
  std::uint64_t seed_of(std::size_t task) const;
  Scenario scenario_of(std::size_t task) const;  // the run's scenario (its seed set)
  std::filesystem::path run_dir(std::size_t task) const;  // runs/<label>/seed-<N>, relative
  // scenario_hash(scenario_of(task)), without writing the YAML again.
  std::string run_hash(std::size_t task) const;
  // The tasks of a shard, in order.
  std::vector<std::size_t> shard_tasks(const Shard& shard) const;

  // study.json: the definition (scenario, strategies, sweep, runs), its hash
  // and the recorded command. Equal studies have equal study_hash.
  std::string manifest_json() const;
  const std::string& hash() const { return hash_; }
  // "cas_sim --scenario NAME --runs N --strategy ... [--set ...] [--sweep ...]"
  std::string command() const;
  // Empty when `other` is the same study, else what differs, e.g.
  // "strategies: comm_aware,lawnmower there, comm_aware here".
  std::string difference(const Study& other) const;

 private:
  Study() = default;
  void resolve();
  StudySpec spec_;
  std::vector<StudyCell> cells_;
  std::string hash_, command_;
  // Per cell, resolved_yaml(cell.scenario) before and after the seed's digits.
  std::vector<std::pair<std::string, std::string>> yaml_around_seed_;
};

// What one run records, read back from its summary.json.
struct RunRecord {
  std::size_t task = 0;
  std::filesystem::path dir;  // the folder it was read from
  RunSummary summary;         // strategy: the --strategy entry
  std::vector<std::string> metrics;  // runs.csv's metric columns, as summary.json writes them
};

// A run folder is complete when summary.json (written last) records
// `scenario_hash`, scenario.yaml has that hash, and metrics.csv and
// trajectories.csv are there.
std::optional<RunRecord> read_complete_run(const std::filesystem::path& dir, const std::string& scenario_hash);

// Prepares `out` for the study: writes study.json and scenario.yaml, or, when
// `out` already holds a study, checks it is this one (ConfigError naming the
// difference otherwise).
void prepare_study_folder(const Study& study, const std::filesystem::path& out);

struct StudyProgress {
  std::size_t done = 0, total = 0;  // of the runs this call runs
};
struct StudyOptions {
  int jobs = 1;
  Shard shard;
  std::vector<std::string> argv;  // recorded in every summary.json
  bool record = false;             // each run's run.mcap (cas_sim --record-runs)
  std::function<void(const StudyProgress&)> progress;  // serialised
  // Called after every step of a run (test hook: `started` counts the runs
  // this call started, from 0).
  std::function<void(std::size_t started, int step)> step_hook;
};
struct StudyOutcome {
  std::size_t ran = 0, skipped = 0;  // of the shard's tasks: run now, found complete
};
// Runs the shard's tasks that `out` does not hold complete. Throws on the
// first failed run, after the others finished.
StudyOutcome run_study(const Study& study, const std::filesystem::path& out, const StudyOptions& options);
// The tasks `out` does not hold complete, of a shard.
std::vector<std::size_t> missing_tasks(const Study& study, const std::filesystem::path& out, const Shard& shard);

// Every run of the study, from the folders of `dirs` (one study folder, or
// the shards of one). Throws ConfigError naming missing runs (and the shards
// that hold none) and runs found complete in more than one folder.
std::vector<RunRecord> collect_runs(const Study& study, const std::vector<std::filesystem::path>& dirs);

// runs.csv, aggregate.csv and aggregate.md of `records` (collect_runs) into `out`.
void write_study_tables(const Study& study, const std::vector<RunRecord>& records, const std::filesystem::path& out);
// montecarlo.json's text.
std::string montecarlo_json(const Study& study, double wall_seconds, int jobs, const std::vector<std::string>& argv);

// `cas_sim merge`: checks that `shards` are of one study and hold every run
// once, writes study.json and scenario.yaml into `out` and links (or copies)
// the run folders there; returns the study and, in `records`, its runs (for
// write_study_tables). Throws ConfigError naming what is wrong, before
// anything is written.
Study merge_shards(const std::vector<std::filesystem::path>& shards, const std::filesystem::path& out,
                   std::vector<RunRecord>* records = nullptr);

// The columns of runs.csv after label, strategy, the swept keys and seed.
const std::vector<std::string>& run_metric_columns();
// runs.csv's metric fields (run_metric_columns()) of a run's summary.json
// object (its text): each value as JSON writes it (the shortest form that
// reads back to the same double), empty where it is missing or null.
// Throws nlohmann::json::exception for text that is not JSON.
std::vector<std::string> run_metric_fields(const std::string& summary_json);

// One row of runs.csv.
struct RunRow {
  std::string label, strategy;
  std::vector<std::string> values;   // one per swept key
  std::uint64_t seed = 0;
  std::vector<std::string> metrics;  // run_metric_fields
};
// runs.csv's text: label,strategy,<keys>,seed,<run_metric_columns()>, a line per row.
std::string runs_csv(const std::vector<std::string>& keys, const std::vector<RunRow>& rows);

// A run as run_study runs each of its tasks: the simulation of `s` (its
// robots' planners made by `planners` when given) to the last step, and
// `before_first_step(sim)` once the simulation is made, `after_step(sim,
// status)` after each step (either may throw to stop the run).
// `run` is the caller's, so that its simulation outlives a run that throws.
struct SimulatedRun {
  std::unique_ptr<Simulation> sim;
  StepStatus last;
  double wall_seconds = 0;  // from the simulation's construction to its last step
};
void simulate_run(const Scenario& s, const PlannerFactory& planners, SimulatedRun& run,
                  const std::function<void(Simulation&, const StepStatus&)>& after_step = {},
                  const std::function<void(Simulation&)>& before_first_step = {});

// Calls body(i) for i = 0..count-1 on min(jobs, count) threads (at least
// one), in order of i; returns the exception of each call (null for none).
// `finished(i)` (serialised) follows each call, failed or not. `poll`, when
// given, is called by the calling thread about every 50 ms until every call
// returned (the Python module checks for Ctrl-C there).
std::vector<std::exception_ptr> run_parallel(std::size_t count, int jobs, const std::function<void(std::size_t)>& body,
                                             const std::function<void(std::size_t)>& finished = {},
                                             const std::function<void()>& poll = {});

}  // namespace cas
