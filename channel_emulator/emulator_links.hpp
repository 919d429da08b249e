// The channel emulator node's Fast DDS endpoints: the survey it publishes
// (latched), the decision maps it reads (one topic a robot), the outcomes it
// sends (to the base station, and to the robots on the common topic when
// they share measurements, else each on its own), the final command it ends
// on. The channel's verdict is not here (ChannelEmulator).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "cas/config.hpp"
#include "cas/messages.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/types.hpp"

namespace cas {

class EmulatorLinks {
 public:
  // `on_map(robot, map)`: a map on robot `robot`'s topic; `on_end(command)`:
  // a sample on cas_run_end. Both run on Fast DDS threads.
  EmulatorLinks(const cas_dds::Participant& p, const Scenario& s,
                std::function<void(std::uint32_t, const cas_idl::DecisionMap&)> on_map,
                std::function<void(const cas_idl::StepCommand&)> on_end);
  // Throws std::runtime_error if the write fails.
  void publish_survey(const ChannelSurvey& survey);
  // The base station first: it closes the step once every outcome is in,
  // while a robot needs its report only with the next command. The last
  // step's report would serve nothing, and could reach a robot that already
  // quit on the final command (written as soon as this transmission is in),
  // after its reader is gone: it is not sent.
  void send(Transmission out);
  // The robots and the base station whose endpoints are not matched yet
  // (empty: all are).
  std::string missing() const;
  // Waits (up to 2 s each) until every reader has acknowledged what the
  // writers sent.
  void flush();

 private:
  const std::uint32_t steps_;
  cas_dds::Writer<cas_idl::ChannelSurvey> survey_;
  cas_dds::Writer<cas_idl::Transmission> transmissions_;
  std::optional<cas_dds::Writer<cas_idl::LinkReport>> shared_reports_;
  std::vector<std::unique_ptr<cas_dds::Writer<cas_idl::LinkReport>>> own_reports_;
  std::vector<std::unique_ptr<cas_dds::Reader<cas_idl::DecisionMap>>> maps_;
  cas_dds::Reader<cas_idl::StepCommand> end_;
};

}  // namespace cas
