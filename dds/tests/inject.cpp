// dds_inject: a test publisher that injects malformed samples into a running
// system, to check that every node drops and counts them and carries on.
//   dds_inject --domain N --scenario FILE [--seed N] [--count K]
// It joins the run's partition (the run id of the scenario and seed), as a
// peer of the same run would.
// Publishes, K times each: decision maps from an unknown robot, with cells
// outside the grid and with bits that do not match the cells (to the channel
// emulator); delivered maps for a step that is not open, and with soft values
// that do not match the cells (to the base station); link reports from an
// unknown robot (to the base station and the robots).
#include <chrono>
#include <iostream>
#include <optional>
#include <thread>

#include <CLI/CLI.hpp>

#include "cas/config.hpp"
#include "cas/grid.hpp"
#include "cas_dds/convert.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/types.hpp"

int main(int argc, char** argv) {
  CLI::App app{"dds_inject: publishes malformed samples (tests only)"};
  int domain = 0, count = 3;
  std::string scenario_path;
  std::optional<std::uint64_t> seed;
  app.add_option("--domain", domain)->required();
  app.add_option("--scenario", scenario_path)->required();
  app.add_option("--seed", seed);
  app.add_option("--count", count);
  CLI11_PARSE(app, argc, argv);
  try {
    std::vector<std::string> sets;
    if (seed) sets.push_back("seed=" + std::to_string(*seed));
    const cas::Scenario s = cas::load_scenario(scenario_path, sets);
    const auto robots = static_cast<std::uint32_t>(s.robots.size());
    const auto steps = static_cast<std::uint32_t>(s.steps);
    const auto cells = static_cast<std::uint32_t>(cas::Grid(s.workspace).size());
    cas_dds::Participant::Options po;
    po.name = "dds_inject";
    po.partition = cas_dds::run_partition(s);
    po.expected_participants = static_cast<int>(robots) + 3;
    cas_dds::Participant p(cas_dds::resolve_domain(domain), po);
    // Robot 0's own topic: a map there from another robot is refused as
    // coming from the wrong writer, malformed ones as malformed.
    cas_dds::Writer<cas_idl::DecisionMap> maps(p, cas_dds::topics::decision_map_topic(0),
                                               cas_dds::topics::kDecisionMap.profile);
    cas_dds::Writer<cas_idl::DeliveredMap> delivered(p, cas_dds::topics::kDeliveredMap);
    cas_dds::Writer<cas_idl::LinkReport> reports(p, cas_dds::topics::kLinkReport);
    if (!maps.wait_for_matched(1, std::chrono::seconds(20)) || !delivered.wait_for_matched(1, std::chrono::seconds(20))) {
      std::cerr << "dds_inject: no channel emulator / base station to inject into\n";
      return 1;
    }
    int sent = 0;
    for (int i = 0; i < count; ++i) {
      cas::DecisionMap m;
      m.robot = robots + 7;  // unknown robot
      m.step = 1;
      m.poses = {0};
      m.cells = {{0, 8}};
      m.bits = {0};
      maps.write(cas_dds::to_wire(m));
      m.robot = 0;
      m.cells = {{cells - 4, 8}};  // runs past the end of the grid
      maps.write(cas_dds::to_wire(m));
      m.cells = {{0, 8}};
      m.bits = {0, 0, 0};  // 3 bytes of bits for 8 cells
      maps.write(cas_dds::to_wire(m));
      sent += 3;

      cas::DeliveredMap d;
      d.robot = 1;
      d.step = steps + 50;  // never the open step
      d.amplitude = 1e-3;
      d.poses = {0};
      d.cells = {{0, 4}};
      d.soft = {1, 1, 1, 1};
      delivered.write(cas_dds::to_wire(d));
      d.step = 0;
      d.soft = {1, 1};  // 2 soft values for 4 cells
      delivered.write(cas_dds::to_wire(d));
      cas::LinkReport r{robots + 3, 1, 0, -50.0, true};  // unknown robot
      reports.write(cas_dds::to_wire(r));
      sent += 3;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    maps.wait_for_acknowledgments(std::chrono::seconds(5));
    delivered.wait_for_acknowledgments(std::chrono::seconds(5));
    reports.wait_for_acknowledgments(std::chrono::seconds(5));
    std::cout << "dds_inject: " << sent << " malformed samples published\n";
  } catch (const std::exception& e) {
    std::cerr << "dds_inject: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
