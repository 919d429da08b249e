// RAII owner of one Fast DDS DomainParticipant with one Publisher and one
// Subscriber, plus the Topics created through it.
//
//   cas_dds::Participant::Options opts;
//   opts.name = "robot_3";
//   cas_dds::Participant p(cas_dds::resolve_domain(cli_domain), opts);
//
// The constructor loads the XML profiles (explicit path, else
// $FASTRTPS_DEFAULT_PROFILES_FILE, else dds/profiles/loopback.xml) and creates
// the participant from the named participant profile; any failure throws
// std::runtime_error naming the file, profile and domain. Writers and Readers
// made from a Participant share ownership of its DDS entities, so they may be
// destroyed in any order relative to the Participant object itself.
#pragma once

#include <memory>
#include <string>

#include <fastdds/dds/topic/TypeSupport.hpp>

#include "cas_dds/domain.hpp"

namespace eprosima::fastdds::dds {
class DomainParticipant;
class Publisher;
class Subscriber;
class Topic;
}  // namespace eprosima::fastdds::dds

namespace cas_dds {

namespace profiles {
// Names defined in dds/profiles/*.xml. Writer and reader profiles live in
// separate namespaces in Fast DDS, so each name exists once for each side.
inline constexpr const char* kParticipant = "cas_participant";
// Reliable, transient local, keep last 1 (per instance): late joiners get the
// latest value. For the channel survey.
inline constexpr const char* kLatched = "cas_latched";
// Reliable, volatile, keep all: per-step traffic, nothing may be dropped.
inline constexpr const char* kStep = "cas_step";
// As kLatched, with MANUAL_BY_TOPIC liveliness (1 s lease): Hello / Presence,
// which asserts it from a thread.
inline constexpr const char* kPresence = "cas_presence";
}  // namespace profiles

namespace detail {
class ParticipantCore;
}  // namespace detail

class Participant {
 public:
  struct Options {
    std::string profiles_file;  // empty: resolve_profiles_file()
    std::string participant_profile = profiles::kParticipant;
    std::string name;           // participant name seen by discovery tools; empty: profile's
  };

  explicit Participant(int domain);
  Participant(int domain, Options options);
  ~Participant();

  Participant(Participant&&) noexcept;
  Participant& operator=(Participant&&) noexcept;
  Participant(const Participant&) = delete;
  Participant& operator=(const Participant&) = delete;

  int domain() const;
  const std::string& profiles_file() const;

  // Escape hatches for what the helpers do not cover. Owned by this object.
  eprosima::fastdds::dds::DomainParticipant& native() const;
  eprosima::fastdds::dds::Publisher& publisher() const;
  eprosima::fastdds::dds::Subscriber& subscriber() const;

  // The topic `name` of wire type `type`, created on first use (and the type
  // registered). Throws if `name` exists with another type.
  eprosima::fastdds::dds::Topic& topic(const std::string& name,
                                       const eprosima::fastdds::dds::TypeSupport& type) const;

  // Shared ownership handle for Writer/Reader; not for node code.
  const std::shared_ptr<detail::ParticipantCore>& core() const { return core_; }

 private:
  std::shared_ptr<detail::ParticipantCore> core_;
};

}  // namespace cas_dds
