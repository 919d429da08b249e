#include "emulator_links.hpp"

#include <fmt/format.h>

#include <chrono>
#include <stdexcept>
#include <utility>

#include "cas_dds/convert.hpp"
#include "cas_dds/trace.hpp"

namespace cas {

EmulatorLinks::EmulatorLinks(const cas_dds::Participant& p, const Scenario& s,
                             std::function<void(std::uint32_t, const cas_idl::DecisionMap&)> on_map,
                             std::function<void(const cas_idl::StepCommand&)> on_end)
    : steps_(static_cast<std::uint32_t>(s.steps)),
      survey_(p, cas_dds::topics::kChannelSurvey),
      transmissions_(p, cas_dds::topics::kTransmission),
      end_(p, cas_dds::topics::kRunEnd, std::move(on_end)) {
  const auto n = static_cast<std::uint32_t>(s.robots.size());
  if (s.assessment.share_measurements)
    shared_reports_.emplace(p, cas_dds::topics::kLinkReport);
  else
    for (std::uint32_t i = 0; i < n; ++i)
      own_reports_.push_back(std::make_unique<cas_dds::Writer<cas_idl::LinkReport>>(
          p, cas_dds::topics::own_link_report_topic(i), cas_dds::topics::kLinkReport.profile));
  for (std::uint32_t i = 0; i < n; ++i)
    maps_.push_back(std::make_unique<cas_dds::Reader<cas_idl::DecisionMap>>(
        p, cas_dds::topics::decision_map_topic(i), cas_dds::topics::kDecisionMap.profile,
        [on_map, i](const cas_idl::DecisionMap& w) { on_map(i, w); }));
}

void EmulatorLinks::publish_survey(const ChannelSurvey& survey) {
  if (!survey_.write(cas_dds::to_wire(survey))) throw std::runtime_error("could not publish the channel survey");
}

void EmulatorLinks::send(Transmission out) {
  const LinkReport r = out.report;
  const auto report = cas_dds::to_wire(r);
  transmissions_.write(cas_dds::to_wire(std::move(out)));
  cas_dds::trace::mark("tx_tx", r.step, r.robot);
  if (r.step >= steps_) return;
  if (shared_reports_)
    shared_reports_->write(report);
  else
    own_reports_[r.robot]->write(report);
  cas_dds::trace::mark("own_tx", r.step, r.robot);
}

std::string EmulatorLinks::missing() const {
  std::string out;
  for (std::size_t i = 0; i < maps_.size(); ++i) {
    const bool ok = maps_[i]->matched() >= 1 && (shared_reports_ || own_reports_[i]->matched() >= 1);
    if (!ok) out += (out.empty() ? "robot " : ", robot ") + std::to_string(i);
  }
  if (shared_reports_ && shared_reports_->matched() < maps_.size())
    out += (out.empty() ? "" : ", ") +
           fmt::format("link reports reach {} of {} robots", shared_reports_->matched(), maps_.size());
  if (transmissions_.matched() < 1 || end_.matched() < 1) out += (out.empty() ? "" : ", ") + std::string("base_station");
  return out;
}

void EmulatorLinks::flush() {
  transmissions_.wait_for_acknowledgments(std::chrono::seconds(2));
  if (shared_reports_) shared_reports_->wait_for_acknowledgments(std::chrono::seconds(2));
  for (auto& w : own_reports_) w->wait_for_acknowledgments(std::chrono::seconds(2));
}

}  // namespace cas
