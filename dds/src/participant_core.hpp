// Private: the DDS entities behind a Participant, shared by its Writers and
// Readers so that none of them can outlive the entities it was created from.
#pragma once

#include <map>
#include <mutex>
#include <string>
#include <vector>

#include <fastdds/dds/domain/DomainParticipant.hpp>
#include <fastdds/dds/publisher/Publisher.hpp>
#include <fastdds/dds/subscriber/Subscriber.hpp>
#include <fastdds/dds/topic/Topic.hpp>
#include <fastdds/dds/topic/TypeSupport.hpp>

#include "cas_dds/participant.hpp"

namespace cas_dds::detail {

class ParticipantCore {
 public:
  // `servers` empty: the profile's discovery; else a Discovery Server CLIENT.
  ParticipantCore(int domain, std::string profiles_file, const std::string& participant_profile,
                  const Participant::Options& options);
  // Deletes every contained entity, then the participant. Runs when the last
  // of Participant/Writer/Reader holding this core goes away.
  ~ParticipantCore();

  ParticipantCore(const ParticipantCore&) = delete;
  ParticipantCore& operator=(const ParticipantCore&) = delete;

  eprosima::fastdds::dds::Topic& topic(const std::string& name,
                                       const eprosima::fastdds::dds::TypeSupport& type);

  const int domain;
  const std::string profiles_file;
  std::string security_identity;  // empty: no DDS-Security
  eprosima::fastdds::dds::DomainParticipant* participant = nullptr;
  eprosima::fastdds::dds::Publisher* publisher = nullptr;
  eprosima::fastdds::dds::Subscriber* subscriber = nullptr;

 private:
  std::mutex topics_mutex_;
  std::map<std::string, eprosima::fastdds::dds::Topic*> topics_;
};

}  // namespace cas_dds::detail
