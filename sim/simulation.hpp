// The single-process simulator: the three roles wired through an in-memory
// bus, step by step in the same lockstep order as the distributed system. It
// is the reference the DDS system reproduces bit for bit, and the fast path
// for batch studies.
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <vector>

#include "base_station.hpp"
#include "channel_emulator.hpp"
#include "robot_agent.hpp"

namespace cas {

class Simulation {
 public:
  explicit Simulation(const Scenario& s);
  // With each robot's planner made by `planners` (instead of the registry's
  // planner.strategy); the Python module's planner=fn.
  Simulation(const Scenario& s, const PlannerFactory& planners);
  // Runs one step (1-based, in order) and returns its metrics;
  // trajectory rows are in base_station().last_rows().
  StepStatus step();
  // Runs the remaining steps as step() does, with the base station's part of
  // each (on_transmission, close_step, then `closed`) on a second thread
  // while the robots and the channel go on with the next steps: as in the
  // distributed system, the robots never read the base station's state, so
  // every step is step()'s bit for bit. `closed(status)` is called on that
  // thread, in step order, with base_station().last_rows() those of the step;
  // nothing else may touch the base station meanwhile. For a single run with
  // a core to spare (cas_sim); a study's runs use every core already. What
  // either thread throws is rethrown here, after both stopped.
  // `idle` (optional) is called on the base station's thread whenever it
  // would wait for the robots' next step: work that is not the run's (a
  // deferred recording, RunRecorder::write_pending), one piece a call; it
  // returns false when it has none, and the thread then waits.
  // `robots_done` (optional) is called on the calling thread once the
  // robots' part of the last step is handed over, before it waits for the
  // base station's thread (a core is free from then on).
  void run_overlapped(const std::function<void(const StepStatus&)>& closed,
                      const std::function<bool()>& idle = {}, const std::function<void()>& robots_done = {});
  const Scenario& scenario() const { return scenario_; }

  BaseStation& base_station() { return base_; }
  ChannelEmulator& emulator() { return emulator_; }
  RobotAgent& robot(std::uint32_t i) { return *robots_.at(i); }
  std::size_t robot_count() const { return robots_.size(); }

 private:
  Scenario scenario_;
  ChannelEmulator emulator_;
  BaseStation base_;
  std::vector<std::unique_ptr<RobotAgent>> robots_;
  std::uint32_t done_ = 0;
  std::vector<LinkReport> reports_;
};

}  // namespace cas
