// Every wire message as a hostile peer could send it: the first byte picks
// the type, the rest is the serialized payload (encapsulation + CDR), decoded
// with the generated TypeSupport exactly as a DataReader does, converted to
// the plain struct (dds/src/convert.cpp) and validated (cas/validate.hpp).
// Properties: nothing but a decoding failure or InvalidMessage comes out; a
// message that passes is used by the role that accepts it without any error
// (the emulator's outcome of a valid map is itself valid).
//
// CAS_FUZZ_WRITE_SEEDS=DIR writes one seed per type from a real step of the
// paper scenario and exits (fuzz/corpus/fuzz_messages was made that way).
#include <cas_dds/convert.hpp>
#include <cas_idl/casPubSubTypes.h>
#include <fastcdr/exceptions/Exception.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>

#include "base_station.hpp"
#include "cas/validate.hpp"
#include "channel_emulator.hpp"
#include "fuzz_util.hpp"
#include "robot_agent.hpp"

namespace {

using eprosima::fastrtps::rtps::SerializedPayload_t;

struct Roles {
  const cas::Scenario& s = cas::fuzz::paper();
  cas::MessageBounds bounds = cas::MessageBounds::of(s);
  cas::ChannelEmulator emulator{s};
  cas::BaseStation base{s};
  cas::RobotAgent robot{s, 0};
};
Roles& roles() {
  static Roles r;
  return r;
}

// Decodes `size` bytes as a T with its TypeSupport; false if it does not decode.
template <class PubSub, class T>
bool decode(const std::uint8_t* data, std::size_t size, T& out) {
  PubSub type;
  SerializedPayload_t payload(static_cast<std::uint32_t>(size));
  std::copy(data, data + size, payload.data);
  payload.length = static_cast<std::uint32_t>(size);
  try {
    return type.deserialize(&payload, &out);
  } catch (const eprosima::fastcdr::exception::Exception&) {
    // A bool byte other than 0 / 1 or an unknown encapsulation: Fast CDR
    // throws BadParamException, which the generated deserialize does not catch.
    return false;
  }
}

template <class M>
bool valid(const M& m) {
  try {
    cas::validate(m, roles().bounds);
    return true;
  } catch (const cas::InvalidMessage&) {
    return false;
  }
}

// The base station takes a valid message of the open step; of another step it
// may only refuse with InvalidMessage.
template <class F>
void base_takes(std::uint32_t step, F take) {
  try {
    take();
  } catch (const cas::InvalidMessage&) {
    cas::fuzz::require(step != roles().base.open_step(), "a valid message of the open step is accepted");
  }
}

template <class PubSub, class W>
void write_seed(const std::string& dir, int type, const W& wire, const char* name) {
  PubSub ts;
  W copy = wire;
  SerializedPayload_t payload(ts.getSerializedSizeProvider(&copy)());
  cas::fuzz::require(ts.serialize(&copy, &payload), "seed serializes");
  std::ofstream out(dir + "/" + name, std::ios::binary);
  out.put(static_cast<char>(type));
  out.write(reinterpret_cast<const char*>(payload.data), payload.length);
}

void write_seeds(const std::string& dir) {
  cas::Scenario s = cas::fuzz::paper();
  s.robots[0].start_m = {15.2, 15.2};  // next to the base station: a kept map
  cas::ChannelEmulator em(s);
  cas::RobotAgent robot(s, 0);
  cas::BaseStation base(s);
  const auto survey = em.survey();
  robot.on_survey(survey);
  const auto map = robot.act(1);
  const auto out = em.transmit(map);
  base.on_transmission(out);
  const auto status = base.close_step();
  write_seed<cas_idl::StepCommandPubSubType>(dir, 0, cas_dds::to_wire(cas::StepCommand{2, {0, 1, 2}, false}),
                                             "step_command");
  write_seed<cas_idl::StepCommandPubSubType>(dir, 0, cas_dds::to_wire(cas::StepCommand{151, {0, 2}, true}),
                                             "step_command_final");
  write_seed<cas_idl::DecisionMapPubSubType>(dir, 1, cas_dds::to_wire(map), "decision_map");
  write_seed<cas_idl::DeliveredMapPubSubType>(dir, 2, cas_dds::to_wire(*out.delivered), "delivered_map");
  write_seed<cas_idl::LinkReportPubSubType>(dir, 3, cas_dds::to_wire(out.report), "link_report");
  cas::ChannelSurvey small{{survey.cells.begin(), survey.cells.begin() + 8},
                           {survey.power_db.begin(), survey.power_db.begin() + 8}};
  write_seed<cas_idl::ChannelSurveyPubSubType>(dir, 4, cas_dds::to_wire(small), "channel_survey");
  write_seed<cas_idl::StepStatusPubSubType>(dir, 5, cas_dds::to_wire(status), "step_status");
  write_seed<cas_idl::TransmissionPubSubType>(dir, 6, cas_dds::to_wire(cas::Transmission(out)), "transmission");
}

}  // namespace

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  if (const char* dir = std::getenv("CAS_FUZZ_WRITE_SEEDS")) {
    write_seeds(dir);
    std::exit(0);
  }
  roles();
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size == 0) return 0;
  Roles& r = roles();
  const std::uint8_t* p = data + 1;
  const std::size_t n = size - 1;
  switch (data[0] % 7) {
    case 0: {
      cas_idl::StepCommand w;
      if (decode<cas_idl::StepCommandPubSubType>(p, n, w)) valid(cas_dds::from_wire(w));
      break;
    }
    case 1: {
      cas_idl::DecisionMap w;
      if (!decode<cas_idl::DecisionMapPubSubType>(p, n, w)) break;
      const cas::DecisionMap m = cas_dds::from_wire(std::move(w));
      if (!valid(m)) break;
      const auto out = r.emulator.transmit(m);  // must not throw: the map is valid
      cas::fuzz::require(valid(out.report), "the emulator's link report of a valid map is valid");
      cas::fuzz::require(!out.delivered || valid(*out.delivered), "the emulator's delivered map is valid");
      break;
    }
    case 2: {
      cas_idl::DeliveredMap w;
      if (!decode<cas_idl::DeliveredMapPubSubType>(p, n, w)) break;
      const cas::DeliveredMap m = cas_dds::from_wire(std::move(w));
      if (!valid(m)) break;
      base_takes(m.step, [&] { r.base.on_delivered(m); });
      break;
    }
    case 3: {
      cas_idl::LinkReport w;
      if (!decode<cas_idl::LinkReportPubSubType>(p, n, w)) break;
      const cas::LinkReport m = cas_dds::from_wire(w);
      if (!valid(m)) {
        cas::fuzz::require(!r.robot.on_link_report(m), "the robot drops an invalid report");
        break;
      }
      cas::fuzz::require(r.robot.on_link_report(m), "the robot takes a valid report");
      base_takes(m.step, [&] { r.base.on_outcome(m); });
      break;
    }
    case 4: {
      cas_idl::ChannelSurvey w;
      if (!decode<cas_idl::ChannelSurveyPubSubType>(p, n, w)) break;
      const cas::ChannelSurvey m = cas_dds::from_wire(w);
      cas::RobotAgent robot(r.s, 1);
      const bool ok = valid(m);
      cas::fuzz::require(robot.on_survey(m) == ok, "the robot takes exactly the valid surveys");
      if (ok && !m.cells.empty()) robot.act(1);  // the predictor on the survey's samples
      break;
    }
    case 5: {
      cas_idl::StepStatus w;
      if (decode<cas_idl::StepStatusPubSubType>(p, n, w)) valid(cas_dds::from_wire(w));
      break;
    }
    default: {
      cas_idl::Transmission w;
      if (!decode<cas_idl::TransmissionPubSubType>(p, n, w)) break;
      const cas::Transmission m = cas_dds::from_wire(std::move(w));
      if (!valid(m)) break;
      cas::fuzz::require(valid(m.report) && (!m.delivered || valid(*m.delivered)), "a valid transmission's parts are valid");
      base_takes(m.report.step, [&] { r.base.on_transmission(m); });
      break;
    }
  }
  return 0;
}
