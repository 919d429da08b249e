#include "cas_dds/participant.hpp"

#include <memory>
#include <mutex>
#include <set>
#include <stdexcept>
#include <utility>

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/dds/log/Log.hpp>
#include <fastdds/dds/log/StdoutErrConsumer.hpp>

#include "participant_core.hpp"

namespace cas_dds {

namespace dds = eprosima::fastdds::dds;

namespace detail {

namespace {

// XML profiles are process-global in Fast DDS. Load each file once: a second
// load of the same file re-registers the same profile names, which Fast DDS
// reports as errors.
void load_profiles_once(const std::string& file) {
  static std::mutex mutex;
  static std::set<std::string> loaded;
  std::lock_guard<std::mutex> lock(mutex);
  if (loaded.count(file) != 0) return;
  if (dds::DomainParticipantFactory::get_instance()->load_XML_profiles_file(file) !=
      ReturnCode_t::RETCODE_OK) {
    throw std::runtime_error("cas_dds: cannot load Fast DDS XML profiles from '" + file +
                             "' (missing file or XML error; Fast DDS logs the details)");
  }
  loaded.insert(file);
}

// Fast DDS logs to stdout by default; nodes and benchmarks print results
// (JSON) on stdout, so send all Fast DDS log output to stderr instead. Done
// once per process, before the first participant exists.
void route_fastdds_log_to_stderr() {
  static std::once_flag once;
  std::call_once(once, [] {
    auto consumer = std::make_unique<dds::StdoutErrConsumer>();
    consumer->stderr_threshold(dds::Log::Kind::Info);
    dds::Log::ClearConsumers();
    dds::Log::RegisterConsumer(std::move(consumer));
  });
}

}  // namespace

ParticipantCore::ParticipantCore(int domain_id, std::string file, const std::string& profile,
                                 const std::string& name)
    : domain(domain_id), profiles_file(std::move(file)) {
  route_fastdds_log_to_stderr();
  load_profiles_once(profiles_file);
  auto* factory = dds::DomainParticipantFactory::get_instance();

  // Take the QoS from the named profile rather than the factory default: the
  // default only reflects XML if load_profiles() ran and the file marked a
  // default profile, which is easy to get wrong silently.
  dds::DomainParticipantQos qos;
  if (factory->get_participant_qos_from_profile(profile, qos) != ReturnCode_t::RETCODE_OK) {
    throw std::runtime_error("cas_dds: no participant profile '" + profile + "' in '" +
                             profiles_file + "'");
  }
  if (!name.empty()) qos.name(name);

  participant = factory->create_participant(domain, qos);
  if (participant == nullptr) {
    throw std::runtime_error("cas_dds: cannot create a DomainParticipant on domain " +
                             std::to_string(domain) + " with profile '" + profile + "' from '" +
                             profiles_file + "' (see the Fast DDS log above)");
  }
  publisher = participant->create_publisher(dds::PUBLISHER_QOS_DEFAULT);
  subscriber = participant->create_subscriber(dds::SUBSCRIBER_QOS_DEFAULT);
  if (publisher == nullptr || subscriber == nullptr) {
    participant->delete_contained_entities();
    factory->delete_participant(participant);
    throw std::runtime_error("cas_dds: cannot create the publisher/subscriber on domain " +
                             std::to_string(domain));
  }
}

ParticipantCore::~ParticipantCore() {
  // Writers/readers hold a shared_ptr to this core, so by now they are gone;
  // what is left are the publisher, subscriber and topics.
  participant->delete_contained_entities();
  dds::DomainParticipantFactory::get_instance()->delete_participant(participant);
}

dds::Topic& ParticipantCore::topic(const std::string& name, const dds::TypeSupport& type) {
  std::lock_guard<std::mutex> lock(topics_mutex_);
  auto it = topics_.find(name);
  if (it != topics_.end()) {
    if (it->second->get_type_name() != type.get_type_name()) {
      throw std::runtime_error("cas_dds: topic '" + name + "' already exists with type '" +
                               it->second->get_type_name() + "', not '" +
                               type.get_type_name() + "'");
    }
    return *it->second;
  }
  // register_type is idempotent for the same name and type.
  if (type.register_type(participant) != ReturnCode_t::RETCODE_OK) {
    throw std::runtime_error("cas_dds: cannot register type '" + type.get_type_name() + "'");
  }
  dds::Topic* t = participant->create_topic(name, type.get_type_name(), dds::TOPIC_QOS_DEFAULT);
  if (t == nullptr) {
    throw std::runtime_error("cas_dds: cannot create topic '" + name + "'");
  }
  topics_.emplace(name, t);
  return *t;
}

}  // namespace detail

Participant::Participant(int domain) : Participant(domain, Options{}) {}

Participant::Participant(int domain, Options options)
    : core_(std::make_shared<detail::ParticipantCore>(
          resolve_domain(domain), resolve_profiles_file(options.profiles_file),
          options.participant_profile, options.name)) {}

Participant::~Participant() = default;
Participant::Participant(Participant&&) noexcept = default;
Participant& Participant::operator=(Participant&&) noexcept = default;

int Participant::domain() const { return core_->domain; }
const std::string& Participant::profiles_file() const { return core_->profiles_file; }
dds::DomainParticipant& Participant::native() const { return *core_->participant; }
dds::Publisher& Participant::publisher() const { return *core_->publisher; }
dds::Subscriber& Participant::subscriber() const { return *core_->subscriber; }

dds::Topic& Participant::topic(const std::string& name, const dds::TypeSupport& type) const {
  return core_->topic(name, type);
}

}  // namespace cas_dds
