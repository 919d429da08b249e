// cas_sim: the single-process simulator, and studies (Monte Carlo, sweeps).
//   cas_sim --scenario FILE [--seed N] [--steps N] [--strategy NAME] [--out DIR]
//           [--set KEY=VALUE]... [--dump-objective ROBOT:STEP] [--maps]
//   cas_sim --scenario FILE --runs N [--strategy a,b,...] [--sweep KEY=V1,V2,...]...
//           [--jobs J] [--shard I/K] [--out DIR]
//   cas_sim merge --out DIR SHARD_DIR...
// Exit status: 0 done, 2 bad scenario or arguments (nothing written), 1 failure.
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "cas/config.hpp"
#include "cas/data_files.hpp"
#include "cas/maps_output.hpp"
#include "cas/run_id.hpp"
#include "montecarlo.hpp"
#include "results_writer.hpp"
#include "live_flags.hpp"
#include "live_server.hpp"
#include "run_recorder.hpp"
#include "simulation.hpp"
#include "study.hpp"

namespace {

using Clock = std::chrono::steady_clock;
constexpr int kMaxJobs = 1024;  // --jobs

struct DumpRequest {
  std::uint32_t robot = 0, step = 0;
};

std::optional<DumpRequest> parse_dump(const std::string& spec, const cas::Scenario& s) {
  if (spec.empty()) return std::nullopt;
  const auto colon = spec.find(':');
  const auto robot = colon == std::string::npos ? std::nullopt : cas::parse_unsigned(spec.substr(0, colon));
  const auto step = colon == std::string::npos ? std::nullopt : cas::parse_unsigned(spec.substr(colon + 1));
  if (!robot || !step) throw cas::ConfigError("--dump-objective " + spec + ": expected ROBOT:STEP, e.g. 0:40");
  if (*robot >= s.robots.size())
    throw cas::ConfigError("--dump-objective " + spec + ": robot " + std::to_string(*robot) + " does not exist");
  if (*step < 1 || *step >= static_cast<std::uint64_t>(s.steps))
    throw cas::ConfigError("--dump-objective " + spec + ": step must be in 1.." + std::to_string(s.steps - 1));
  return DumpRequest{static_cast<std::uint32_t>(*robot), static_cast<std::uint32_t>(*step)};
}

std::vector<std::string> split_list(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

void write_objective(const std::filesystem::path& path, const cas::ObjectiveDump& d, const cas::Grid& g) {
  std::string text = "x_m,y_m,comm,sensing,current\n";
  for (std::size_t i = 0; i < d.cells.size(); ++i) {
    const auto p = g.centre(d.cells[i]);
    text += fmt::format("{},{},{},{},{}\n", p[0], p[1], d.comm[i], d.sensing[i], d.cells[i] == d.current ? 1 : 0);
  }
  cas::write_file_atomically(path, text);
}

// "42 s", "3:07", "1:02:03".
std::string duration_text(double s) {
  if (!(s >= 0) || s > 1e9) return "?";
  const auto t = static_cast<long long>(s + 0.5);
  if (t < 60) return fmt::format("{} s", t);
  if (t < 3600) return fmt::format("{}:{:02}", t / 60, t % 60);
  return fmt::format("{}:{:02}:{:02}", t / 3600, t / 60 % 60, t % 60);
}

// Progress on stderr. On a terminal: one line, rewritten at most five times a
// second once the work has taken a second, ended by a newline (finish());
// otherwise (a log file, a batch system) a line at most every 10 s. Off with
// --quiet.
class Progress {
 public:
  explicit Progress(bool enabled)
      : enabled_(enabled), tty_(::isatty(STDERR_FILENO) != 0), start_(Clock::now()), last_(start_) {}
  double elapsed() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }
  void update(const std::string& line, bool force = false) {
    if (!enabled_) return;
    const auto now = Clock::now();
    if (tty_) {
      // Nothing in the first second, then at most five times a second; the
      // last update (force) always, so that a study ends with its line.
      if (!force && (now - start_ < std::chrono::seconds(1) || (shown_ && now - last_ < std::chrono::milliseconds(200))))
        return;
      std::fprintf(stderr, "\r\033[K%s", line.c_str());
      shown_ = true;
    } else {
      if (now - last_ < std::chrono::seconds(10)) return;
      std::fprintf(stderr, "%s\n", line.c_str());
    }
    last_ = now;
  }
  // Ends the terminal line (before anything else is printed).
  void finish() {
    if (shown_) std::fprintf(stderr, "\n");
    shown_ = false;
  }
  ~Progress() { finish(); }

 private:
  bool enabled_, tty_, shown_ = false;
  Clock::time_point start_, last_;
};

int run_single(const cas::Scenario& s, const std::string& out_dir, const std::optional<DumpRequest>& dump,
               bool maps, bool record, const cas::live::Flags& live_flags, bool quiet,
               const std::vector<std::string>& argv) {
  // The live stream first: a port in use fails before any file is written.
  std::optional<cas::live::Server> live;
  if (!live_flags.live.empty()) live.emplace(live_flags.options("cas_sim " + s.name));
  cas::live::Pacer pacer(live_flags.steps_per_second());
  const auto t0 = Clock::now();
  cas::Simulation sim(s);
  const cas::Grid g(s.workspace);
  cas::ResultsWriter writer(out_dir, /*flush_each_step=*/false);
  // scenario.yaml, and field.csv (the field is fixed from the start), are
  // formatted and synced on a second thread while the run goes on: their
  // fsyncs wait for the disk, not for a processor. Read-only access to the
  // field, which nothing changes after the emulator's construction.
  writer.write_in_background([&, yaml = writer.provenance(s, argv)]() {
    std::vector<cas::FileText> files{{writer.dir() / "scenario.yaml", yaml}};
    if (maps) files.push_back({writer.dir() / "field.csv", cas::channel_field_csv(g, sim.emulator().field())});
    return files;
  });
  // run.mcap (docs/watching.md), renamed into place after summary.json (a
  // held file: no fsync of its own). The live stream gets the same messages.
  // Stepped overlapped (below), the recording is made on the base station's
  // thread whenever it would wait for the robots, by a worker of its own
  // once the robots' thread is done (a core is free), and what is left
  // while the outputs are written and synced (RunRecorder's defer); a live
  // stream's viewers want each step as it closes: it is made there at once.
  // Stepped one by one, on a worker beside the run.
  const bool overlapped = !dump && std::thread::hardware_concurrency() > 1;
  std::optional<cas::RunRecorder> recorder;
  if (record || live)
    recorder.emplace(out_dir, s, sim.emulator().field(), sim.base_station(), /*streamed=*/false,
                     live ? &*live : nullptr, record, /*worker=*/!overlapped, /*defer=*/overlapped && !live);
  Clock::duration waited{};  // for a viewer: not the run's own time
  if (live && live_flags.wait) {
    spdlog::info("live: waiting for a viewer to subscribe at {}", live->url());
    const auto w0 = Clock::now();
    live->wait_for_subscriber(-1);
    waited = Clock::now() - w0;
  }
  Progress progress(!quiet);
  // A closed step (--pace: no sooner than its time): its rows, its
  // recording, its log line, the progress line.
  const auto closed = [&](const cas::StepStatus& st) {
    pacer.wait(st.step);
    writer.write_step(st, sim.base_station().last_rows());
    if (recorder) recorder->record_step(st, sim.base_station());
    spdlog::debug("step {}: bound {:.5f}, error {:.5f}, {} of {} connected", st.step, st.error_bound,
                  st.empirical_error, st.robots_connected, s.robots.size());
    if (quiet) return;
    const double el = std::chrono::duration<double>(Clock::now() - t0).count();
    progress.update(fmt::format("step {}/{}  {:.0f} steps/s  connected {}/{}  bound {:.4f}  error {:.4f}", st.step,
                                s.steps, st.step / std::max(el, 1e-9), st.robots_connected, s.robots.size(),
                                st.error_bound, st.empirical_error),
                    static_cast<int>(st.step) == s.steps);
  };
  if (overlapped) {
    // The base station's fusion of each step, and the step's rows, on a
    // second core while the robots act for the next (the same results:
    // Simulation::run_overlapped).
    sim.run_overlapped(
        closed, [&] { return recorder && recorder->write_pending(); },
        [&] {
          if (recorder) recorder->request_worker();
        });
  } else {
    for (int k = 1; k <= s.steps; ++k) {
      closed(sim.step());
      if (dump && dump->step == static_cast<std::uint32_t>(k)) {
        auto& robot = sim.robot(dump->robot);
        for (const auto& row : sim.base_station().last_rows())
          robot.on_link_report({row.robot, row.step, *g.cell_at({row.x_m, row.y_m}), row.power_db, row.connected});
        write_objective(std::filesystem::path(out_dir) / fmt::format("objective_{}_{}.csv", dump->robot, dump->step),
                        robot.objective_window(5.0), g);
      }
    }
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t0 - waited).count();
  progress.finish();
  if (recorder) recorder->release();  // the steps still kept, while the files below are made and synced
  std::vector<cas::FileText> files;  // synced with summary.json, which appears last
  if (maps) files.push_back({std::filesystem::path(out_dir) / "maps.csv", cas::maps_csv(s, sim.base_station())});
  writer.write_summary(s, sim.base_station(), wall, "{}", std::move(files));
  if (recorder) recorder->finish();
  if (live) {
    live->stop("run finished: " + std::to_string(s.steps) + " steps");
    const auto st = live->stats();
    spdlog::info("live: {} clients, {} dropped, {} messages ({:.1f} MB) sent, {} client messages ignored",
                 st.clients_connected, st.clients_dropped, st.messages_sent, st.bytes_sent / 1e6,
                 st.malformed_messages);
  }
  if (!quiet)
    std::cout << fmt::format("cas_sim: {} steps of {} (seed {}, {}) in {:.3f} s; results in {}\n", s.steps, s.name,
                             s.seed, s.planner.strategy, wall, out_dir);
  return 0;
}

// The Monte Carlo figure is drawn by tools/plot_montecarlo.py when Python and
// matplotlib are there; the table never depends on it.
void plot_montecarlo(const std::string& out_dir, bool quiet) {
  const char* env = std::getenv("CAS_TOOLS_DIR");
  const std::string tools = env ? env : cas::data_file("tools", "tools").string();
  const std::string script = tools + "/plot_montecarlo.py";
  if (!std::filesystem::exists(script)) {
    spdlog::warn("no {}: the Monte Carlo figure is not drawn (set CAS_TOOLS_DIR)", script);
    return;
  }
  const std::string cmd = "python3 '" + script + "' '" + out_dir + "'" + (quiet ? " >/dev/null" : "");
  if (std::system(cmd.c_str()) != 0) spdlog::warn("the Monte Carlo figure failed ({}); the table is written", cmd);
}

// The tables, montecarlo.json and the figure of a whole study in `out_dir`.
void finish_study(const cas::Study& study, const std::vector<cas::RunRecord>& records, const std::string& out_dir,
                  double wall, int jobs, const std::vector<std::string>& argv, bool quiet) {
  cas::write_study_tables(study, records, out_dir);
  cas::write_file_atomically(std::filesystem::path(out_dir) / "montecarlo.json",
                             cas::montecarlo_json(study, wall, jobs, argv));
  plot_montecarlo(out_dir, quiet);
  if (!quiet) {
    std::ifstream in(std::filesystem::path(out_dir) / "aggregate.md", std::ios::binary);
    std::cout << in.rdbuf();
  }
}

// A rough time of one run, from the loader's work estimate
// (cas::estimate_resources, which leaves the planner out): 3.5 ns an operation
// and, for the horizon planner, 30 times that at its default depth, beam and
// branching (both measured with scenarios/paper.yaml on this project's 2-core
// machine: comm_aware 0.089 s a run, horizon 2.7 s).
double estimated_run_seconds(const cas::Scenario& s) {
  double seconds = cas::estimate_resources(s).work * 3.5e-9;
  if (s.planner.strategy == "horizon") {
    const auto& h = s.planner.horizon;
    seconds *= 30.0 * (h.steps * h.beam_width * h.branching) / (6.0 * 8 * 12);
  }
  return seconds;
}

int run_study(const cas::Study& study, const cas::Shard& shard, int jobs, const std::string& out_dir, bool record,
              bool quiet, const std::vector<std::string>& argv) {
  const auto t0 = Clock::now();
  cas::prepare_study_folder(study, out_dir);
  const auto todo = cas::missing_tasks(study, out_dir, shard);
  const std::size_t mine = study.shard_tasks(shard).size();
  if (!quiet) {
    std::vector<std::size_t> per_cell(study.cells().size(), 0);
    for (const auto t : todo) ++per_cell[t / static_cast<std::size_t>(study.spec().runs)];
    double seconds = 0;
    for (std::size_t c = 0; c < per_cell.size(); ++c)
      if (per_cell[c]) seconds += per_cell[c] * estimated_run_seconds(study.cells()[c].scenario);
    const double est = seconds / std::max(1, std::min<int>(jobs, static_cast<int>(todo.size())));
    const std::size_t points = study.cells().size() / study.spec().strategies.size();
    std::string size = fmt::format("{} runs ({} point{} x {} strateg{} x {} seed{})", study.tasks(), points,
                                   points == 1 ? "" : "s", study.spec().strategies.size(),
                                   study.spec().strategies.size() == 1 ? "y" : "ies", study.spec().runs,
                                   study.spec().runs == 1 ? "" : "s");
    if (shard.count > 1) size += fmt::format(", shard {}/{}: {} runs", shard.index, shard.count, mine);
    if (todo.size() < mine) size += fmt::format(", {} already done", mine - todo.size());
    if (est > 60)
      spdlog::info("study of {}: about {} to run on {} threads (estimated from the scenario's work)", size,
                   duration_text(est), jobs);
    else if (todo.size() < mine)
      spdlog::info("study of {}", size);
  }
  // Test hook: CAS_TEST_KILL_IN_RUN=N:STEP kills the process (SIGKILL) when the
  // N-th run it starts (from 0) has written step STEP.
  std::optional<std::pair<std::size_t, int>> kill_at;
  if (const char* k = std::getenv("CAS_TEST_KILL_IN_RUN")) {
    const std::string spec = k;
    const auto colon = spec.find(':');
    const auto n = cas::parse_unsigned(spec.substr(0, colon)), step = cas::parse_unsigned(spec.substr(colon + 1));
    if (colon == std::string::npos || !n || !step) throw cas::ConfigError("CAS_TEST_KILL_IN_RUN=" + spec + ": expected N:STEP");
    kill_at = {static_cast<std::size_t>(*n), static_cast<int>(*step)};
  }
  Progress progress(!quiet);
  cas::StudyOptions o;
  o.jobs = jobs;
  o.shard = shard;
  o.argv = argv;
  o.record = record;
  o.progress = [&](const cas::StudyProgress& p) {
    const double el = progress.elapsed();
    const double rate = p.done / std::max(el, 1e-9);
    progress.update(fmt::format("run {}/{}  {:.1f} runs/s  elapsed {}  ETA {}", p.done, p.total, rate,
                                duration_text(el), duration_text((p.total - p.done) / std::max(rate, 1e-12))),
                    p.done == p.total);
  };
  if (kill_at)
    o.step_hook = [&](std::size_t started, int step) {
      if (started == kill_at->first && step == kill_at->second) std::raise(SIGKILL);
    };
  const cas::StudyOutcome outcome = cas::run_study(study, out_dir, o);
  progress.finish();
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  if (shard.count > 1) {
    if (!quiet)
      std::cout << fmt::format("cas_sim: shard {}/{}: {} runs in {:.1f} s ({} already done); results in {}; merge the "
                               "shards with cas_sim merge --out DIR SHARD_DIR...\n",
                               shard.index, shard.count, outcome.ran, wall, outcome.skipped, out_dir);
    return 0;
  }
  finish_study(study, cas::collect_runs(study, {out_dir}), out_dir, wall, jobs, argv, quiet);
  if (!quiet)
    std::cout << fmt::format("cas_sim: {} runs in {:.1f} s on {} threads{}; results in {}\n", outcome.ran, wall, jobs,
                             outcome.skipped ? fmt::format(" ({} already done)", outcome.skipped) : "", out_dir);
  return 0;
}

// cas_sim merge --out DIR SHARD_DIR...
int merge_main(int argc, char** argv, const std::vector<std::string>& all_argv) {
  CLI::App app{"cas_sim merge: the shards of one study into one study folder"};
  std::string out_dir;
  std::vector<std::string> shards;
  bool quiet = false;
  app.add_option("--out", out_dir, "the merged study folder")->required();
  app.add_option("shards", shards, "the shard folders (cas_sim --shard I/K --out SHARD_DIR)")->required();
  app.add_flag("--quiet", quiet, "no table, no summary line");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  const auto t0 = Clock::now();
  try {
    std::vector<std::filesystem::path> dirs(shards.begin(), shards.end());
    std::vector<cas::RunRecord> records;
    const cas::Study study = cas::merge_shards(dirs, out_dir, &records);
    const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
    finish_study(study, records, out_dir, wall, 0, all_argv, quiet);
    if (!quiet)
      std::cout << fmt::format("cas_sim merge: {} runs of {} shard folders in {:.2f} s; results in {}\n",
                               records.size(), shards.size(), wall, out_dir);
  } catch (const cas::ConfigError& e) {
    spdlog::error("{}", e.what());
    return 2;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const std::vector<std::string> all_argv(argv, argv + argc);
  auto logger = spdlog::stderr_color_mt("cas_sim");
  logger->set_pattern("[%H:%M:%S.%e] [%n] %l: %v");
  spdlog::set_default_logger(logger);
  if (argc > 1 && std::string(argv[1]) == "merge") return merge_main(argc - 1, argv + 1, all_argv);

  CLI::App app{"cas_sim: single-process simulator of communication-aware surveillance"};
  app.footer("The shards of a study (--shard) are joined by: cas_sim merge --out DIR SHARD_DIR... (see cas_sim merge --help)");
  std::string scenario_path, out_dir, strategy, dump_spec, seed, shard_spec;
  std::optional<int> steps;
  std::vector<std::string> sets, sweeps;
  int runs = 0, jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  bool describe = false, describe_json = false, maps = false, no_maps = false, quiet = false, verbose = false,
       allow_large = false, no_record = false, record_runs = false;
  cas::live::Flags live;
  app.add_option("--scenario", scenario_path, "scenario YAML file")->required();
  app.add_option("--seed", seed, "override the scenario seed (the first seed with --runs)");
  app.add_option("--steps", steps, "override the number of steps");
  app.add_option("--strategy", strategy, "override planner.strategy; with --runs a comma-separated list; an entry NAME:KEY=VALUE also sets planner.NAME.KEY");
  app.add_option("--out", out_dir, "results folder (default results/<scenario>-<seed>, or results/<scenario>-mc)");
  app.add_option("--set", sets, "override any scenario key: --set workspace.cell_m=0.25")->take_all();
  app.add_option("--sweep", sweeps,
                 "a study over the values of a key: --sweep KEY=V1,V2,... or KEY=[V1, V2, ...] (YAML values; "
                 "repeated: every combination)");
  app.add_option("--dump-objective", dump_spec, "write objective_<ROBOT>_<STEP>.csv (Fig. 3): ROBOT:STEP");
  app.add_option("--runs", runs, "Monte Carlo: run N seeds per strategy (and point of a sweep)")->check(CLI::PositiveNumber);
  app.add_option("--jobs", jobs, "Monte Carlo: parallel runs (default: the cores)")->check(CLI::PositiveNumber);
  app.add_option("--shard", shard_spec,
                 "run the I-th of K slices of the study (0-based), I/K or auto/K (SLURM_ARRAY_TASK_ID, "
                 "JOB_COMPLETION_INDEX); join them with cas_sim merge");
  app.add_flag("--maps", maps, "always write maps.csv and field.csv (default: up to 400k cells)");
  app.add_flag("--no-maps", no_maps, "never write maps.csv and field.csv");
  app.add_flag("--no-record", no_record, "do not write run.mcap (the run's MCAP recording)");
  app.add_flag("--record-runs", record_runs, "Monte Carlo: write each run's run.mcap too (off by default)");
  cas::live::add_flags(app, live);
  app.add_flag("--describe", describe, "print the resolved scenario (after overrides) as YAML and exit; runs nothing");
  app.add_flag("--describe-json", describe_json,
               "print name, seed, steps, robots, strategy and the results folder as one JSON line and exit");
  app.add_flag("--allow-large", allow_large,
               "raise the resource ceiling (memory, work, output) 64-fold: see README, Bad input and limits");
  app.add_flag("--quiet", quiet, "no progress line, no summary line");
  app.add_flag("--verbose", verbose, "log every step");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }
  logger->set_level(verbose ? spdlog::level::debug : quiet ? spdlog::level::warn : spdlog::level::info);

  cas::Scenario s;
  std::optional<DumpRequest> dump;
  std::vector<std::string> strategies;
  std::optional<cas::Study> study;
  cas::Shard shard;
  try {
    const cas::ResourceLimits limits = allow_large ? cas::ResourceLimits::large() : cas::ResourceLimits{};
    // Each override with the flag that gave it, which a message names.
    std::vector<cas::Override> overrides;
    for (const auto& o : sets) overrides.push_back({o, ""});
    if (!seed.empty()) {
      if (!cas::parse_unsigned(seed))
        throw cas::ConfigError("--seed " + seed + ": expected an integer in 0.." + std::to_string(UINT64_MAX));
      overrides.push_back({"seed=" + seed, "--seed " + seed});
    }
    if (steps) overrides.push_back({"steps=" + std::to_string(*steps), "--steps " + std::to_string(*steps)});
    std::vector<std::string> given;  // as the study records them
    for (const auto& o : overrides) given.push_back(o.spec);
    std::vector<cas::SweepAxis> axes;
    for (const auto& sw : sweeps) axes.push_back(cas::parse_sweep(sw));
    if (!axes.empty() && runs == 0) runs = 1;  // a sweep is a study
    if (!shard_spec.empty()) {
      if (runs == 0) throw cas::ConfigError("--shard " + shard_spec + ": a shard is a slice of a study (--runs, --sweep)");
      shard = cas::parse_shard(shard_spec);
    }
    strategies = split_list(strategy);
    if (strategies.size() > 1 && runs == 0)
      throw cas::ConfigError("--strategy " + strategy + ": a list of strategies needs --runs N");
    const auto variant_overrides = [](const std::string& st) {
      std::vector<cas::Override> out;
      for (const auto& o : cas::parse_variant(st).overrides) out.push_back({o, "--strategy " + st});
      return out;
    };
    if (strategies.size() == 1)
      for (const auto& o : variant_overrides(strategies[0])) overrides.push_back(o);
    s = cas::load_scenario(scenario_path, overrides, limits);
    // Each strategy of a list with this scenario (a lawnmower needs lanes a
    // cell apart), its variant's keys validated too.
    for (const auto& st : strategies) {
      auto with = overrides;
      for (const auto& o : variant_overrides(st)) with.push_back(o);
      cas::load_scenario(scenario_path, with, limits);
      cas::apply_variant(s, cas::parse_variant(st));
    }
    if (strategies.empty()) strategies = {s.planner.strategy};
    dump = parse_dump(dump_spec, s);
    if (dump && runs) throw cas::ConfigError("--dump-objective applies to a single run, not to --runs");
    if (runs) {
      if (jobs > kMaxJobs)
        throw cas::ConfigError("--jobs " + std::to_string(jobs) + ": at most " + std::to_string(kMaxJobs) +
                               " parallel runs");
      cas::StudySpec spec;
      spec.base = s;
      spec.strategies = strategies;
      spec.axes = axes;
      spec.runs = runs;
      spec.overrides = given;
      spec.limits = limits;
      study.emplace(spec);  // every point and strategy resolved and validated here
      const double total = static_cast<double>(study->tasks());
      jobs = static_cast<int>(std::min<double>(jobs, total));  // no idle threads
      for (const auto& c : study->cells()) cas::check_resources(c.scenario, limits, total, jobs);
    }
    if (live.live.empty() && (live.wait || live.buffer_mb != 32))
      throw cas::ConfigError("--live-wait and --live-buffer-mb need --live [HOST:]PORT");
    if (!live.live.empty()) {
      if (runs) throw cas::ConfigError("--live " + live.live + ": streams a single run, not a study (--runs, --sweep)");
      try {
        live.options("");
      } catch (const std::invalid_argument& e) {
        throw cas::ConfigError(e.what());
      }
    }
    std::error_code ec;
    if (!out_dir.empty() && std::filesystem::exists(out_dir, ec) && !std::filesystem::is_directory(out_dir, ec))
      throw cas::ConfigError("--out " + out_dir + ": exists and is not a folder");
  } catch (const cas::ConfigError& e) {
    spdlog::error("{}", e.what());
    return 2;
  }
  if (out_dir.empty()) out_dir = runs ? fmt::format("results/{}-mc", s.name) : fmt::format("results/{}-{}", s.name, s.seed);
  if (describe_json) {
    std::cout << fmt::format(R"({{"name": "{}", "seed": {}, "steps": {}, "robots": {}, "strategy": "{}", "out": "{}"}})",
                             s.name, s.seed, s.steps, s.robots.size(), s.planner.strategy, out_dir)
              << "\n";
    return 0;
  }
  if (describe) {
    std::cout << cas::resolved_yaml(s);
    return 0;
  }
  try {
    if (study) return run_study(*study, shard, jobs, out_dir, record_runs && !no_record, quiet, all_argv);
    return run_single(s, out_dir, dump, !no_maps && (maps || cas::maps_by_default(s)), !no_record, live, quiet, all_argv);
  } catch (const cas::ConfigError& e) {
    spdlog::error("{}", e.what());
    return 2;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
}
