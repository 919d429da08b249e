#include "node_links.hpp"

#include <spdlog/spdlog.h>

#include <chrono>
#include <stdexcept>
#include <utility>

#include "cas_dds/convert.hpp"
#include "cas_dds/trace.hpp"

namespace cas {

namespace {
std::string report_topic(const Scenario& s, std::uint32_t robot) {
  return s.assessment.share_measurements ? std::string(cas_dds::topics::kLinkReport.name)
                                         : cas_dds::topics::own_link_report_topic(robot);
}
}  // namespace

RobotLinks::RobotLinks(const cas_dds::Participant& p, const Scenario& s, std::uint32_t robot,
                       std::function<void(RobotEvent, bool)> on_event)
    : robot_(robot),
      on_event_(std::move(on_event)),
      survey_(p, cas_dds::topics::kChannelSurvey,
              [this](const cas_idl::ChannelSurvey& w) { on_event_(cas_dds::from_wire(w), false); }),
      commands_(p, cas_dds::topics::kStepCommand,
                [this](const cas_idl::StepCommand& w) {
                  cas_dds::trace::mark("cmd_rx", w.step(), robot_);
                  on_event_(cas_dds::from_wire(w), true);
                }),
      reports_(p, report_topic(s, robot), cas_dds::topics::kLinkReport.profile,
               [this](const cas_idl::LinkReport& w) {
                 cas_dds::trace::mark("rep_rx", w.step(), robot_);
                 on_event_(cas_dds::from_wire(w), true);
               }),
      maps_(p, cas_dds::topics::decision_map_topic(robot), cas_dds::topics::kDecisionMap.profile) {}

std::string RobotLinks::missing() const {
  if (maps_.matched() >= 1 && commands_.matched() >= 1 && reports_.matched() >= 1) return "";
  return std::string(commands_.matched() ? "" : "base_station (step commands); ") +
         (maps_.matched() && reports_.matched() ? "" : "channel_emulator (maps, reports)");
}

void RobotLinks::publish(const DecisionMap& m) {
  if (!maps_.write(cas_dds::to_wire(m)))
    throw std::runtime_error("could not publish the map of step " + std::to_string(m.step));
}

RecentMaps replay(RobotAgent& agent, std::uint32_t step, const std::vector<LinkReport>& journal) {
  const auto t0 = std::chrono::steady_clock::now();
  RecentMaps recent;
  for (auto& m : agent.replay(step, journal)) recent.push(std::move(m));
  spdlog::info("robot {}: replayed {} steps from the checkpoint in {:.3f} s", agent.id(), step,
               std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  return recent;
}

}  // namespace cas
