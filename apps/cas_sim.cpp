// cas_sim: the single-process simulator.
//   cas_sim --scenario FILE [--seed N] [--steps N] [--strategy NAME] [--out DIR]
//           [--set KEY=VALUE]... [--dump-objective ROBOT:STEP]
// Exit status: 0 done, 2 bad scenario or arguments (nothing written), 1 failure.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>

#include "cas/config.hpp"
#include "results_writer.hpp"
#include "simulation.hpp"

namespace {

struct DumpRequest {
  std::uint32_t robot = 0, step = 0;
};

std::optional<DumpRequest> parse_dump(const std::string& spec, const cas::Scenario& s) {
  if (spec.empty()) return std::nullopt;
  const auto colon = spec.find(':');
  DumpRequest d;
  try {
    if (colon == std::string::npos) throw std::invalid_argument("");
    d.robot = static_cast<std::uint32_t>(std::stoul(spec.substr(0, colon)));
    d.step = static_cast<std::uint32_t>(std::stoul(spec.substr(colon + 1)));
  } catch (const std::exception&) {
    throw cas::ConfigError("--dump-objective " + spec + ": expected ROBOT:STEP, e.g. 0:40");
  }
  if (d.robot >= s.robots.size())
    throw cas::ConfigError("--dump-objective " + spec + ": robot " + std::to_string(d.robot) + " does not exist");
  if (d.step < 1 || d.step >= static_cast<std::uint32_t>(s.steps))
    throw cas::ConfigError("--dump-objective " + spec + ": step must be in 1.." + std::to_string(s.steps - 1));
  return d;
}

void write_objective(const std::filesystem::path& path, const cas::ObjectiveDump& d, const cas::Grid& g) {
  std::string text = "x_m,y_m,comm,sensing,current\n";
  for (std::size_t i = 0; i < d.cells.size(); ++i) {
    const auto p = g.centre(d.cells[i]);
    text += fmt::format("{},{},{},{},{}\n", p[0], p[1], d.comm[i], d.sensing[i], d.cells[i] == d.current ? 1 : 0);
  }
  cas::write_file_atomically(path, text);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"cas_sim: single-process simulator of communication-aware surveillance"};
  std::string scenario_path, out_dir, strategy, dump_spec;
  std::optional<std::uint64_t> seed;
  std::optional<int> steps;
  std::vector<std::string> sets;
  app.add_option("--scenario", scenario_path, "scenario YAML file")->required();
  app.add_option("--seed", seed, "override the scenario seed");
  app.add_option("--steps", steps, "override the number of steps");
  app.add_option("--strategy", strategy, "override planner.strategy");
  app.add_option("--out", out_dir, "results folder (default results/<scenario>-<seed>)");
  app.add_option("--set", sets, "override any scenario key: --set workspace.cell_m=0.25")->take_all();
  app.add_option("--dump-objective", dump_spec, "write objective_<ROBOT>_<STEP>.csv (Fig. 3): ROBOT:STEP");
  bool describe = false;
  app.add_flag("--describe", describe, "print the scenario (after overrides) as JSON and exit; runs nothing");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : 2;
  }

  cas::Scenario s;
  std::optional<DumpRequest> dump;
  try {
    std::vector<std::string> overrides = sets;
    if (seed) overrides.push_back("seed=" + std::to_string(*seed));
    if (steps) overrides.push_back("steps=" + std::to_string(*steps));
    if (!strategy.empty()) overrides.push_back("planner.strategy=" + strategy);
    s = cas::load_scenario(scenario_path, overrides);
    dump = parse_dump(dump_spec, s);
  } catch (const cas::ConfigError& e) {
    std::cerr << "cas_sim: " << e.what() << "\n";
    return 2;
  }
  if (out_dir.empty()) out_dir = fmt::format("results/{}-{}", s.name, s.seed);
  if (describe) {
    std::cout << fmt::format(R"({{"name": "{}", "seed": {}, "steps": {}, "robots": {}, "strategy": "{}", "out": "{}"}})",
                             s.name, s.seed, s.steps, s.robots.size(), s.planner.strategy, out_dir)
              << "\n";
    return 0;
  }

  try {
    const auto t0 = std::chrono::steady_clock::now();
    cas::Simulation sim(s);
    cas::ResultsWriter writer(out_dir, /*flush_each_step=*/false);
    for (int k = 1; k <= s.steps; ++k) {
      const cas::StepStatus st = sim.step();
      writer.write_step(st, sim.base_station().last_rows());
      if (dump && dump->step == static_cast<std::uint32_t>(k)) {
        auto& robot = sim.robot(dump->robot);
        for (const auto& row : sim.base_station().last_rows()) {
          const cas::LinkReport rep{row.robot, row.step, *cas::Grid(s.workspace).cell_at({row.x_m, row.y_m}),
                                    row.power_db, row.connected};
          robot.on_link_report(rep);
        }
        write_objective(std::filesystem::path(out_dir) / fmt::format("objective_{}_{}.csv", dump->robot, dump->step),
                        robot.objective_window(5.0), cas::Grid(s.workspace));
      }
    }
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    writer.write_summary(s, sim.base_station(), wall);
    std::cout << "cas_sim: " << s.steps << " steps of " << s.name << " (seed " << s.seed << ", " << s.planner.strategy
              << ") in " << fmt::format("{:.3f}", wall) << " s; results in " << out_dir << "\n";
  } catch (const std::exception& e) {
    std::cerr << "cas_sim: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
