// What a robot node is given, checked before it reaches the robot: the
// channel survey and the link reports go to RobotAgent (which validates
// them), step commands are validated against the scenario's bounds and kept
// for the step driver. Each rejection is reported through `on_rejected`.
// Middleware-free; not thread-safe (the node calls it under its lock).
#pragma once

#include <functional>
#include <string>
#include <variant>
#include <vector>

#include "cas/messages.hpp"
#include "cas/validate.hpp"
#include "robot_agent.hpp"

namespace cas {

using RobotEvent = std::variant<ChannelSurvey, StepCommand, LinkReport>;

class RobotIntake {
 public:
  RobotIntake(RobotAgent& agent, const Scenario& s, std::function<void(const std::string&)> on_rejected);
  void dispatch(std::vector<RobotEvent> events);
  // The valid step commands since the last call, in arrival order.
  std::vector<StepCommand> take_commands();
  // A valid final command is waiting: the run ended (it may come before the
  // survey, to a robot restarted after its last step).
  bool run_ended() const;

 private:
  RobotAgent& agent_;
  MessageBounds bounds_;
  std::function<void(const std::string&)> on_rejected_;
  std::vector<StepCommand> commands_;
};

}  // namespace cas
