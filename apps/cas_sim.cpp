// cas_sim: the single-process simulator, and Monte Carlo studies.
//   cas_sim --scenario FILE [--seed N] [--steps N] [--strategy NAME] [--out DIR]
//           [--set KEY=VALUE]... [--dump-objective ROBOT:STEP] [--maps]
//   cas_sim --scenario FILE --runs N [--strategy a,b,...] [--jobs J] [--out DIR]
// Exit status: 0 done, 2 bad scenario or arguments (nothing written), 1 failure.
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "cas/config.hpp"
#include "cas/data_files.hpp"
#include "cas/maps_output.hpp"
#include "montecarlo.hpp"
#include "results_writer.hpp"
#include "simulation.hpp"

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

// A progress line on a terminal, for runs longer than a second.
class Progress {
 public:
  explicit Progress(bool enabled) : enabled_(enabled && ::isatty(STDERR_FILENO)), start_(Clock::now()) {}
  void update(const std::string& line, bool force = false) {
    if (!enabled_) return;
    const auto now = Clock::now();
    if (now - start_ < std::chrono::seconds(1) || (!force && now - last_ < std::chrono::milliseconds(200))) return;
    last_ = now;
    std::fprintf(stderr, "\r\033[K%s", line.c_str());
    shown_ = true;
  }
  ~Progress() {
    if (shown_) std::fprintf(stderr, "\n");
  }

 private:
  bool enabled_, shown_ = false;
  Clock::time_point start_, last_{};
};

int run_single(const cas::Scenario& s, const std::string& out_dir, const std::optional<DumpRequest>& dump,
               bool maps, bool quiet) {
  const auto t0 = Clock::now();
  cas::Simulation sim(s);
  const cas::Grid g(s.workspace);
  cas::ResultsWriter writer(out_dir, /*flush_each_step=*/false);
  Progress progress(!quiet);
  for (int k = 1; k <= s.steps; ++k) {
    const cas::StepStatus st = sim.step();
    writer.write_step(st, sim.base_station().last_rows());
    spdlog::debug("step {}: bound {:.5f}, error {:.5f}, {} of {} connected", k, st.error_bound, st.empirical_error,
                  st.robots_connected, s.robots.size());
    const double el = std::chrono::duration<double>(Clock::now() - t0).count();
    progress.update(fmt::format("step {}/{}  {:.0f} steps/s  connected {}/{}  bound {:.4f}  error {:.4f}", k, s.steps,
                                k / std::max(el, 1e-9), st.robots_connected, s.robots.size(), st.error_bound,
                                st.empirical_error),
                    k == s.steps);
    if (dump && dump->step == static_cast<std::uint32_t>(k)) {
      auto& robot = sim.robot(dump->robot);
      for (const auto& row : sim.base_station().last_rows())
        robot.on_link_report({row.robot, row.step, *g.cell_at({row.x_m, row.y_m}), row.power_db, row.connected});
      write_objective(std::filesystem::path(out_dir) / fmt::format("objective_{}_{}.csv", dump->robot, dump->step),
                      robot.objective_window(5.0), g);
    }
  }
  const double wall = std::chrono::duration<double>(Clock::now() - t0).count();
  if (maps) {
    writer.write_maps(s, sim.base_station());
    cas::write_file_atomically(std::filesystem::path(out_dir) / "field.csv",
                               cas::channel_field_csv(g, sim.emulator().field()));
  }
  writer.write_summary(s, sim.base_station(), wall);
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

int run_montecarlo(const cas::Scenario& s, const std::vector<std::string>& strategies, int runs, int jobs,
                   const std::string& out_dir, bool quiet) {
  const auto t0 = Clock::now();
  Progress progress(!quiet);
  const auto results = cas::run_batch(s, strategies, runs, jobs, out_dir, [&](int done, int total) {
    const double el = std::chrono::duration<double>(Clock::now() - t0).count();
    progress.update(fmt::format("run {}/{}  {:.1f} runs/s", done, total, done / std::max(el, 1e-9)), done == total);
  });
  const auto rows = cas::aggregate(results);
  cas::write_file_atomically(std::filesystem::path(out_dir) / "aggregate.csv", cas::aggregate_csv(rows));
  nlohmann::json j;
  j["scenario"] = s.name;
  j["first_seed"] = s.seed;
  j["runs_per_strategy"] = runs;
  j["steps"] = s.steps;
  j["jobs"] = jobs;
  j["wall_seconds"] = std::chrono::duration<double>(Clock::now() - t0).count();
  j["command"] = fmt::format("cas_sim --scenario {} --runs {} --strategy {}", s.name, runs, fmt::join(strategies, ","));
  cas::write_file_atomically(std::filesystem::path(out_dir) / "montecarlo.json", j.dump(2) + "\n");
  const std::string table = cas::aggregate_markdown(rows);
  cas::write_file_atomically(std::filesystem::path(out_dir) / "aggregate.md", table);
  plot_montecarlo(out_dir, quiet);
  if (!quiet)
    std::cout << table << fmt::format("cas_sim: {} runs in {:.1f} s on {} threads; results in {}\n", results.size(),
                                      j["wall_seconds"].get<double>(), jobs, out_dir);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cas_sim: single-process simulator of communication-aware surveillance"};
  std::string scenario_path, out_dir, strategy, dump_spec, seed;
  std::optional<int> steps;
  std::vector<std::string> sets;
  int runs = 0, jobs = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  bool describe = false, maps = false, no_maps = false, quiet = false, verbose = false, allow_large = false;
  app.add_option("--scenario", scenario_path, "scenario YAML file")->required();
  app.add_option("--seed", seed, "override the scenario seed (the first seed with --runs)");
  app.add_option("--steps", steps, "override the number of steps");
  app.add_option("--strategy", strategy, "override planner.strategy; with --runs a comma-separated list; an entry NAME:KEY=VALUE also sets planner.NAME.KEY");
  app.add_option("--out", out_dir, "results folder (default results/<scenario>-<seed>, or results/<scenario>-mc)");
  app.add_option("--set", sets, "override any scenario key: --set workspace.cell_m=0.25")->take_all();
  app.add_option("--dump-objective", dump_spec, "write objective_<ROBOT>_<STEP>.csv (Fig. 3): ROBOT:STEP");
  app.add_option("--runs", runs, "Monte Carlo: run N seeds per strategy")->check(CLI::PositiveNumber);
  app.add_option("--jobs", jobs, "Monte Carlo: parallel runs (default: the cores)")->check(CLI::PositiveNumber);
  app.add_flag("--maps", maps, "always write maps.csv and field.csv (default: up to 400k cells)");
  app.add_flag("--no-maps", no_maps, "never write maps.csv and field.csv");
  app.add_flag("--describe", describe, "print the scenario (after overrides) as JSON and exit; runs nothing");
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
  auto logger = spdlog::stderr_color_mt("cas_sim");
  logger->set_pattern("[%H:%M:%S.%e] [%n] %l: %v");
  logger->set_level(verbose ? spdlog::level::debug : quiet ? spdlog::level::warn : spdlog::level::info);
  spdlog::set_default_logger(logger);

  cas::Scenario s;
  std::optional<DumpRequest> dump;
  std::vector<std::string> strategies;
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
      const double total = static_cast<double>(runs) * static_cast<double>(strategies.size());
      jobs = static_cast<int>(std::min<double>(jobs, total));  // no idle threads
      cas::check_resources(s, limits, total, jobs);
    }
    std::error_code ec;
    if (!out_dir.empty() && std::filesystem::exists(out_dir, ec) && !std::filesystem::is_directory(out_dir, ec))
      throw cas::ConfigError("--out " + out_dir + ": exists and is not a folder");
  } catch (const cas::ConfigError& e) {
    spdlog::error("{}", e.what());
    return 2;
  }
  if (out_dir.empty()) out_dir = runs ? fmt::format("results/{}-mc", s.name) : fmt::format("results/{}-{}", s.name, s.seed);
  if (describe) {
    std::cout << fmt::format(R"({{"name": "{}", "seed": {}, "steps": {}, "robots": {}, "strategy": "{}", "out": "{}"}})",
                             s.name, s.seed, s.steps, s.robots.size(), s.planner.strategy, out_dir)
              << "\n";
    return 0;
  }
  try {
    if (runs) return run_montecarlo(s, strategies, runs, jobs, out_dir, quiet);
    return run_single(s, out_dir, dump, !no_maps && (maps || cas::maps_by_default(s)), quiet);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
}
