#include "robot_intake.hpp"

#include <algorithm>
#include <utility>

namespace cas {

RobotIntake::RobotIntake(RobotAgent& agent, const Scenario& s, std::function<void(const std::string&)> on_rejected)
    : agent_(agent), bounds_(MessageBounds::of(s)), on_rejected_(std::move(on_rejected)) {}

void RobotIntake::dispatch(std::vector<RobotEvent> events) {
  for (auto& ev : events) {
    if (auto* c = std::get_if<StepCommand>(&ev)) {
      try {
        validate(*c, bounds_);
        commands_.push_back(std::move(*c));
      } catch (const InvalidMessage& e) {
        on_rejected_(std::string("dropped a malformed step command: ") + e.what());
      }
    } else if (auto* v = std::get_if<ChannelSurvey>(&ev); v && !agent_.on_survey(*v)) {
      on_rejected_("dropped a malformed channel survey: " + agent_.last_rejection());
    } else if (auto* r = std::get_if<LinkReport>(&ev); r && !agent_.on_link_report(*r)) {
      on_rejected_("dropped a malformed link report: " + agent_.last_rejection());
    }
  }
}

std::vector<StepCommand> RobotIntake::take_commands() { return std::exchange(commands_, {}); }

bool RobotIntake::run_ended() const {
  return std::any_of(commands_.begin(), commands_.end(), [](const StepCommand& c) { return c.final; });
}

}  // namespace cas
