// The robot node's Fast DDS endpoints: the channel survey, the step
// commands and the link reports it reads (each sample handed on as a
// RobotEvent), and its decision-map writer.
#pragma once

#include <cstdint>
#include <functional>
#include <string>

#include "cas/config.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/types.hpp"
#include "recent_maps.hpp"
#include "robot_intake.hpp"

namespace cas {

class RobotLinks {
 public:
  // `on_event(event, pump)` runs on a Fast DDS thread for each sample;
  // `pump` is true for the samples that may let the robot act (commands,
  // reports). A robot reads every robot's reports when the scenario shares
  // measurements, else only its own topic's.
  RobotLinks(const cas_dds::Participant& p, const Scenario& s, std::uint32_t robot,
             std::function<void(RobotEvent, bool)> on_event);
  // Which peers' endpoints are not matched yet (empty: all are).
  std::string missing() const;
  // Throws std::runtime_error if the write fails.
  void publish(const DecisionMap& m);

 private:
  std::uint32_t robot_;
  std::function<void(RobotEvent, bool)> on_event_;
  cas_dds::Reader<cas_idl::ChannelSurvey> survey_;
  cas_dds::Reader<cas_idl::StepCommand> commands_;
  cas_dds::Reader<cas_idl::LinkReport> reports_;
  cas_dds::Writer<cas_idl::DecisionMap> maps_;
};

// A restarted robot: replays its journal (the reports it was given) up to
// `step` (RobotAgent::replay, logged with its time) and keeps the maps of the
// last two steps, for a step announced again.
RecentMaps replay(RobotAgent& agent, std::uint32_t step, const std::vector<LinkReport>& journal);

}  // namespace cas
