// The wire types of idl/cas.idl, their Fast DDS type support, and the topics
// of the system with the QoS profile each one uses.
#pragma once

#include <cstdint>
#include <exception>
#include <string>

#include <fastdds/dds/topic/TypeSupport.hpp>

#include <cas_idl/cas.h>
#include <cas_idl/casPubSubTypes.h>

#include "cas_dds/participant.hpp"

namespace cas_dds {

// Maps a generated wire type to the TopicDataType fastddsgen made for it.
template <class T>
struct TypeSupportTraits;

#define CAS_DDS_WIRE_TYPE(T)                  \
  template <>                                 \
  struct TypeSupportTraits<cas_idl::T> {      \
    using PubSubType = cas_idl::T##PubSubType; \
  };
CAS_DDS_WIRE_TYPE(StepCommand)
CAS_DDS_WIRE_TYPE(DecisionMap)
CAS_DDS_WIRE_TYPE(DeliveredMap)
CAS_DDS_WIRE_TYPE(LinkReport)
CAS_DDS_WIRE_TYPE(Transmission)
CAS_DDS_WIRE_TYPE(ChannelSurvey)
CAS_DDS_WIRE_TYPE(StepStatus)
CAS_DDS_WIRE_TYPE(Hello)
#undef CAS_DDS_WIRE_TYPE

// How often a payload that arrived failed to decode (see DropUndecodable)
// since the start of the process; the first few are logged. Each such
// sample is dropped. Fast DDS 2.9 decodes a sample of a keyed type (one
// with an @key field) twice, once on arrival to find its instance and once
// when it is taken, so each undecodable keyed sample counts twice.
std::uint64_t decode_failures();
namespace detail {
void count_decode_failure(const std::string& type_name);
}  // namespace detail

// The generated type support, made safe against hostile bytes. fastddsgen's
// deserialize catches only Fast CDR's NotEnoughMemoryException; a boolean
// byte other than 0 or 1 or an unknown encapsulation throws
// BadParamException out of it, and from there out of take() (or, for a
// keyed sample without a key hash, out of Fast DDS's receive thread). Here
// every exception of the decoder means "does not decode": Fast DDS then
// drops the sample (a reader's take() skips it) and it is counted.
template <class PubSub>
class DropUndecodable : public PubSub {
 public:
  bool deserialize(eprosima::fastrtps::rtps::SerializedPayload_t* payload, void* data) override {
    try {
      if (PubSub::deserialize(payload, data)) return true;
    } catch (const std::exception&) {  // fastcdr's exceptions, and bad_alloc / length_error
    }
    detail::count_decode_failure(this->getName());
    return false;
  }
};

template <class T>
eprosima::fastdds::dds::TypeSupport make_type_support() {
  // TypeSupport takes ownership of the TopicDataType (it wraps a shared_ptr).
  return eprosima::fastdds::dds::TypeSupport(new DropUndecodable<typename TypeSupportTraits<T>::PubSubType>());
}

// A topic and the writer/reader profile (same name on both sides) it uses.
struct TopicSpec {
  const char* name;
  const char* profile;
};

namespace topics {
// Base station -> everyone. Volatile: the base station must wait until the
// writer matched every node (Writer::wait_for_matched) before step 1.
inline constexpr TopicSpec kStepCommand{"cas_step_command", profiles::kStep};
// Robot i -> channel emulator, on robot i's own topic (cas_decision_map_r<i>):
// the emulator knows the sender by the topic (and DDS-Security permissions
// can grant each robot only its own topic). Name prefix and profile here.
inline constexpr TopicSpec kDecisionMap{"cas_decision_map", profiles::kStep};
inline std::string decision_map_topic(std::uint32_t robot) { return std::string(kDecisionMap.name) + "_r" + std::to_string(robot); }
// Channel emulator -> base station: each transmission's outcome with its
// delivered map, if kept (protocol 3; protocol 2 sent a LinkReport and a
// DeliveredMap, on cas_link_report and cas_delivered_map).
inline constexpr TopicSpec kTransmission{"cas_transmission", profiles::kStep};
// Channel emulator -> every robot, keyed by robot, when they share
// measurements (else each robot reads its own topic, below).
inline constexpr TopicSpec kLinkReport{"cas_link_report", profiles::kStep};
// Base station -> channel emulator: the final command alone, once (the
// emulator needs no other; protocol 2 had it read every step's command).
inline constexpr TopicSpec kRunEnd{"cas_run_end", profiles::kStep};
// Channel emulator -> robot i alone: its own reports, when the robots do not
// share measurements (each report then reaches one robot, not all of them).
inline std::string own_link_report_topic(std::uint32_t robot) { return "cas_link_report_r" + std::to_string(robot); }
// Channel emulator -> robots; latched so robots that start late still get it.
inline constexpr TopicSpec kChannelSurvey{"cas_channel_survey", profiles::kLatched};
// Base station -> everyone.
inline constexpr TopicSpec kStepStatus{"cas_step_status", profiles::kStep};
// Presence (see presence.hpp): one latched topic per identity,
// cas_hello_<role>_<id>, written by that identity alone and read by the
// peers that need it (the base station: everyone; robots: the base station
// and the emulator; the emulator: the base station). Name prefix and profile.
inline constexpr TopicSpec kHello{"cas_hello", profiles::kPresence};
inline std::string hello_topic(const std::string& role, std::uint32_t id) {
  return std::string(kHello.name) + "_" + role + "_" + std::to_string(id);
}
}  // namespace topics

}  // namespace cas_dds
