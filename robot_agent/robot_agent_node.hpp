// The robot node: one run of it, as a class whose parts read one at a time.
// Its start-up, the end of the run and main() are in robot_agent_node.cpp;
// acting on the step commands (pump) in robot_agent_steps.cpp. Every sample
// goes to one inbox; each callback queues its sample and then pumps the
// robot on its own (Fast DDS) thread, so a step command is acted on without
// a hand-over to another thread; the node's thread pumps too, for timeouts.
// `mutex_` makes the robot single-threaded. Liveliness does not depend on
// this: Presence asserts it from a thread of its own.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "cas/checkpoint.hpp"
#include "cas_dds/checkpointer.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/presence.hpp"
#include "cas_dds/step_driver.hpp"
#include "node_links.hpp"
#include "recent_maps.hpp"
#include "robot_agent.hpp"
#include "robot_intake.hpp"

namespace cas {

class RobotNode {
 public:
  RobotNode(const cas_dds::NodeOptions& opt, std::uint32_t id, double step_timeout_s);
  // The whole run; returns the exit code (cas_dds/exit_codes.hpp).
  int run();

 private:
  // Waits for the survey (or a final command: a robot restarted after its
  // last step) and the peers' endpoints; nullopt once ready.
  std::optional<int> await_start();
  // Applies what arrived and acts every step that can run now; sets
  // `outcome_` when the run is over for this robot. Any thread.
  void pump();
  void act(std::uint32_t step);  // under `mutex_`
  int finish();                  // after the loop: the goodbye, the last lines

  const cas_dds::NodeOptions& opt_;
  const std::uint32_t id_;
  const double step_timeout_s_;
  const Scenario s_;
  RobotAgent agent_;
  // Checkpoints: the reports this robot was given (a journal), written after
  // each step before its map goes out; a resumed robot replays them.
  cas_dds::Checkpointer checkpoints_;
  const std::optional<Checkpoint> restored_;
  const bool ended_before_;
  const std::vector<LinkReport> journal_;  // of the checkpoint, decoded before any DDS entity exists
  const int domain_;
  cas_dds::Participant p_;
  const cas_dds::PeerId base_{"base", 0}, emulator_{"emulator", 0};
  cas_dds::Presence presence_;

  cas_dds::Inbox<RobotEvent> inbox_;
  std::mutex mutex_;
  std::atomic<int> outcome_{-1};  // -1 while running, else the exit code
  std::atomic<bool> pump_enabled_{false};
  std::string failure_;  // why outcome_ is a failure (logged once)
  cas_dds::RateLimitedLog junk_;
  RobotIntake intake_;
  RecentMaps recent_;                        // with checkpoints: for a step announced again
  std::optional<cas_dds::StepDriver> driver_;  // once started
  RobotLinks links_;  // last: its callbacks use the members above
};

}  // namespace cas
