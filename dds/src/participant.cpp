#include "cas_dds/participant.hpp"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cctype>
#include <cerrno>
#include <cstdlib>
#include <memory>
#include <filesystem>
#include <mutex>
#include <regex>
#include <set>
#include <stdexcept>
#include <utility>

#include <fastdds/dds/domain/DomainParticipantFactory.hpp>
#include <fastdds/dds/publisher/DataWriter.hpp>
#include <fastdds/dds/subscriber/DataReader.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantQos.hpp>
#include <fastdds/dds/domain/qos/DomainParticipantFactoryQos.hpp>
#include <fastdds/dds/log/Log.hpp>
#include <fastdds/dds/log/StdoutErrConsumer.hpp>
#include <fastdds/rtps/attributes/RTPSParticipantAttributes.h>
#include <fastdds/rtps/attributes/ServerAttributes.h>
#include <fastdds/rtps/transport/UDPv4TransportDescriptor.h>
#include <fastdds/rtps/transport/test_UDPv4TransportDescriptor.h>
#include <spdlog/spdlog.h>
#include <fastdds/dds/publisher/qos/PublisherQos.hpp>
#include <fastdds/dds/subscriber/qos/SubscriberQos.hpp>
#include <fastrtps/utils/IPLocator.h>

#include "participant_core.hpp"

namespace cas_dds {

namespace dds = eprosima::fastdds::dds;
namespace rtps = eprosima::fastrtps::rtps;

// --- Discovery Server list ----------------------------------------------------

namespace {

std::string trimmed(const std::string& s) {
  std::size_t b = 0, e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  return s.substr(b, e - b);
}

// `host` as a dotted IPv4 address: taken as is if it is one, else resolved
// (first IPv4 answer). Resolving here, once, means a typo in a host name
// fails at start with exit 2 rather than as a silent discovery timeout.
std::string ipv4_of(const std::string& host, const std::string& where) {
  in_addr parsed{};
  if (inet_pton(AF_INET, host.c_str(), &parsed) == 1) return host;
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* found = nullptr;
  const int rc = getaddrinfo(host.c_str(), nullptr, &hints, &found);
  if (rc != 0 || found == nullptr) {
    throw std::invalid_argument(where + ": cannot resolve host '" + host + "' to an IPv4 address (" +
                                gai_strerror(rc) + ")");
  }
  // RAII for the addrinfo list.
  std::unique_ptr<addrinfo, decltype(&freeaddrinfo)> owner(found, &freeaddrinfo);
  char text[INET_ADDRSTRLEN] = {};
  const auto* sin = reinterpret_cast<const sockaddr_in*>(found->ai_addr);
  if (inet_ntop(AF_INET, &sin->sin_addr, text, sizeof text) == nullptr) {
    throw std::invalid_argument(where + ": cannot convert the address of '" + host + "'");
  }
  return text;
}

DiscoveryServer parse_one_server(const std::string& entry, int id, const std::string& where) {
  if (entry.empty()) {
    throw std::invalid_argument(where + ": entry " + std::to_string(id + 1) +
                                " is empty (expected HOST[:PORT]; its position is the server id)");
  }
  if (entry.front() == '[' || entry.find(':') != entry.rfind(':')) {
    throw std::invalid_argument(where + ": '" + entry +
                                "': expected HOST[:PORT] (IPv6 is not supported: the profiles use UDPv4)");
  }
  DiscoveryServer s;
  s.id = id;
  const std::size_t colon = entry.find(':');
  s.host = trimmed(entry.substr(0, colon));
  if (s.host.empty()) throw std::invalid_argument(where + ": '" + entry + "': no host (expected HOST[:PORT])");
  if (colon != std::string::npos) {
    const std::string port = trimmed(entry.substr(colon + 1));
    errno = 0;
    char* end = nullptr;
    const long value = std::strtol(port.c_str(), &end, 10);
    if (port.empty() || !std::isdigit(static_cast<unsigned char>(port.front())) || errno != 0 ||
        *end != '\0' || value < 1 || value > 65535) {
      throw std::invalid_argument(where + ": '" + entry + "': port '" + port +
                                  "' is not an integer in [1, 65535]");
    }
    s.port = static_cast<std::uint16_t>(value);
  }
  s.address = ipv4_of(s.host, where + ": '" + entry + "'");
  if (s.address == "0.0.0.0") {
    throw std::invalid_argument(where + ": '" + entry +
                                "': 0.0.0.0 is where a server listens, not an address a client can reach");
  }
  return s;
}

}  // namespace

std::string DiscoveryServer::to_string() const {
  std::string out = "id " + std::to_string(id) + " at " + host + ":" + std::to_string(port);
  if (address != host) out += " (" + address + ")";
  return out;
}

std::vector<DiscoveryServer> parse_discovery_servers(const std::string& list, const std::string& origin) {
  const std::string where = origin.empty() ? std::string("discovery servers") : origin;
  if (trimmed(list).empty()) {
    throw std::invalid_argument(where + ": empty server list (expected HOST[:PORT][,HOST[:PORT]...])");
  }
  std::vector<DiscoveryServer> out;
  std::size_t begin = 0;
  for (;;) {
    const std::size_t sep = list.find_first_of(",;", begin);
    const std::string entry = trimmed(list.substr(begin, sep == std::string::npos ? std::string::npos : sep - begin));
    // Fast DDS puts the id in one byte of the GUID prefix.
    if (out.size() == 256) throw std::invalid_argument(where + ": more than 256 servers");
    out.push_back(parse_one_server(entry, static_cast<int>(out.size()), where));
    if (sep == std::string::npos) break;
    begin = sep + 1;
  }
  return out;
}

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
    // Fast DDS reports some losses (a sample or instance refused by a
    // resource limit, a history that overflowed) only as warnings, which its
    // default verbosity (errors) hides. Show them: the end-to-end tests fail
    // on any Fast DDS warning in a node's log.
    dds::Log::SetVerbosity(dds::Log::Kind::Warning);
  });
}

// Under DDS-Security, while two participants exchange keys, a submessage
// may arrive before the key of its sender: the crypto plugin drops it and
// warns "No key material yet" (about a thousand times per node while a team
// of three discovers), and reliability sends it again once the keys are
// there. Those warnings say nothing is lost, and would bury the ones that do,
// so that one message is filtered out; every other warning stays.
void drop_key_exchange_noise() {
  static std::once_flag once;
  std::call_once(once, [] { dds::Log::SetErrorStringFilter(std::regex("^(?!No key material yet)")); });
}

// Turns the profile's QoS into a Discovery Server CLIENT of `servers`. Done
// in code rather than in a profile so that one profile file (transports,
// QoS) serves both modes and the server list can come from the command line.
// Fast DDS applies ROS_DISCOVERY_SERVER only to SIMPLE and SERVER
// participants (fastdds/rtps/attributes/ServerAttributes.h), so with CLIENT
// set here the list given here is the one that counts.
void make_discovery_client(dds::DomainParticipantQos& qos, const std::vector<DiscoveryServer>& servers) {
  auto& discovery = qos.wire_protocol().builtin.discovery_config;
  discovery.discoveryProtocol = rtps::DiscoveryProtocol_t::CLIENT;
  // How often a client pings servers it has not matched yet (and resends
  // its announcement): the 450 ms default put up to that much on every
  // start-up, and 50 ms still ~30 ms of a paper run's discovery (177 -> 143
  // ms median at 10 ms, 10 runs each, interleaved; 5 and 2 ms gained no
  // more). 100 unicast datagrams a second per unmatched client is negligible.
  discovery.discoveryServer_client_syncperiod = eprosima::fastrtps::Duration_t(0, 10000000);
  discovery.m_DiscoveryServers.clear();
  for (const DiscoveryServer& s : servers) {
    rtps::RemoteServerAttributes remote;
    if (!rtps::get_server_client_default_guidPrefix(s.id, remote.guidPrefix)) {
      throw std::invalid_argument("cas_dds: no default GUID prefix for discovery server id " +
                                  std::to_string(s.id));
    }
    rtps::Locator_t locator;  // kind UDPv4 by default
    if (!rtps::IPLocator::setIPv4(locator, s.address)) {
      throw std::invalid_argument("cas_dds: bad discovery server address '" + s.address + "'");
    }
    locator.port = s.port;
    remote.metatrafficUnicastLocatorList.push_back(locator);
    discovery.m_DiscoveryServers.push_back(remote);
  }
}

// Raises the UDP transports' maxInitialPeersRange to cover `participants`
// plus a margin. Unicast discovery to 127.0.0.1 sends the announcements to
// the metatraffic port of every participant id below that range; each
// process on a domain takes the lowest free id, so a run of P processes
// needs ids 0..P-1 (and a few more for tools joining the same domain).
void cover_participants(dds::DomainParticipantQos& qos, int participants) {
  if (participants <= 0) return;
  constexpr std::uint32_t kMargin = 8;
  const std::uint32_t wanted = static_cast<std::uint32_t>(participants) + kMargin;
  for (auto& t : qos.transport().user_transports) {
    auto* udp = dynamic_cast<eprosima::fastdds::rtps::UDPv4TransportDescriptor*>(t.get());
    if (udp == nullptr || udp->maxInitialPeersRange >= wanted) continue;
    // A copy: the descriptor object belongs to the loaded XML profile.
    auto copy = std::make_shared<eprosima::fastdds::rtps::UDPv4TransportDescriptor>(*udp);
    copy->maxInitialPeersRange = wanted;
    t = copy;
  }
}

// Test only ($CAS_DDS_TEST_DROP_PERCENT=N, 0-100): every transport of the
// profile is replaced by Fast DDS's test UDPv4 shim, which drops N % of the
// datagrams it sends (discovery and data alike), and every locator is pinned
// to 127.0.0.1 (the shim has no interface whitelist, so nothing is announced
// or sent but the loopback). Shared memory is off, so all traffic is lossy.
// Returns the percentage applied (0: none). Throws on a malformed value.
int apply_test_drop(dds::DomainParticipantQos& qos) {
  const char* env = std::getenv("CAS_DDS_TEST_DROP_PERCENT");
  if (env == nullptr || *env == '\0') return 0;
  char* end = nullptr;
  errno = 0;
  const long pct = std::strtol(env, &end, 10);
  if (errno != 0 || *end != '\0' || pct < 0 || pct > 100) {
    throw std::invalid_argument(std::string("CAS_DDS_TEST_DROP_PERCENT: not an integer in [0, 100]: '") + env + "'");
  }
  auto shim = std::make_shared<eprosima::fastdds::rtps::test_UDPv4TransportDescriptor>();
  shim->percentageOfMessagesToDrop = static_cast<std::uint8_t>(pct);
  for (const auto& t : qos.transport().user_transports) {
    if (auto* udp = dynamic_cast<eprosima::fastdds::rtps::UDPv4TransportDescriptor*>(t.get())) {
      shim->maxInitialPeersRange = udp->maxInitialPeersRange;
      shim->maxMessageSize = udp->maxMessageSize;
    }
  }
  qos.transport().user_transports = {shim};
  qos.transport().use_builtin_transports = false;
  rtps::Locator_t loopback;
  rtps::IPLocator::setIPv4(loopback, "127.0.0.1");
  auto& wire = qos.wire_protocol();
  wire.default_unicast_locator_list.clear();
  wire.default_unicast_locator_list.push_back(loopback);
  wire.default_multicast_locator_list.clear();
  wire.builtin.metatrafficUnicastLocatorList.clear();
  wire.builtin.metatrafficUnicastLocatorList.push_back(loopback);
  wire.builtin.metatrafficMulticastLocatorList.clear();
  wire.builtin.initialPeersList.clear();
  wire.builtin.initialPeersList.push_back(loopback);
  return static_cast<int>(pct);
}

// True if nothing on this machine has the UDP port bound (a probe: bind
// 127.0.0.1:port, then close; binding fails when another socket has the
// port on 127.0.0.1 or on every address).
bool udp_port_free(int port) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) return false;
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<std::uint16_t>(port));
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const bool ok = ::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0;
  ::close(fd);
  return ok;
}

// The lowest participant id of `domain` that no live process holds (its
// metatraffic and user unicast UDP ports, 7400 + 250 domain + 10 / 11 + 2 id,
// are free) and whose shared-memory port file does not exist (the SHM
// transport names its port after the user unicast port; a dead process's
// port file is held open by the live peers, which would keep writing into
// it). -1 if none below 120. A dead process's freed UDP ports are fine to
// reuse: datagrams for its GUID are not addressed to the new participant.
int unused_participant_id(int domain) {
  for (int id = 0; id < 120; ++id) {
    const int port = 7400 + 250 * domain + 11 + 2 * id;
    std::error_code ec;
    if (std::filesystem::exists("/dev/shm/fastrtps_port" + std::to_string(port), ec)) continue;
    if (udp_port_free(port - 1) && udp_port_free(port)) return id;
  }
  return -1;
}

}  // namespace

ParticipantCore::ParticipantCore(int domain_id, std::string file, const std::string& profile,
                                 const Participant::Options& options)
    : domain(domain_id), profiles_file(std::move(file)) {
  const std::string& name = options.name;
  const std::vector<DiscoveryServer>& servers = options.discovery_servers;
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
  if (!servers.empty()) make_discovery_client(qos, servers);
  cover_participants(qos, options.expected_participants);
  if (options.security) {
    security_identity = options.security->identity;
    add_security_properties(qos.properties(), *options.security);
    drop_key_exchange_noise();
  }
  if (options.fresh_participant_id) {
    const int id = unused_participant_id(domain_id);
    if (id >= 0) {
      qos.wire_protocol().participant_id = id;
      spdlog::info("participant id {} (free on domain {}, and no shared-memory port of a dead process)", id, domain_id);
    }
  }
  if (const int pct = apply_test_drop(qos); pct > 0)
    spdlog::warn("test transport: dropping {} % of UDP datagrams ($CAS_DDS_TEST_DROP_PERCENT)", pct);

  if (options.start_disabled) {
    // The factory's QoS is process-global: disable auto-enabling only for
    // this creation. Contained entities are enabled with the participant.
    static std::mutex factory_mutex;
    std::lock_guard<std::mutex> lock(factory_mutex);
    dds::DomainParticipantFactoryQos fq;
    factory->get_qos(fq);
    fq.entity_factory().autoenable_created_entities = false;
    factory->set_qos(fq);
    participant = factory->create_participant(domain, qos);
    fq.entity_factory().autoenable_created_entities = true;
    factory->set_qos(fq);
  } else {
    participant = factory->create_participant(domain, qos);
  }
  if (participant == nullptr) {
    throw std::runtime_error("cas_dds: cannot create a DomainParticipant on domain " +
                             std::to_string(domain) + " with profile '" + profile + "' from '" +
                             profiles_file + "'" +
                             (options.security ? " with the DDS-Security files of " + options.security->identity : "") +
                             " (see the Fast DDS log above)");
  }
  dds::PublisherQos pub_qos = dds::PUBLISHER_QOS_DEFAULT;
  dds::SubscriberQos sub_qos = dds::SUBSCRIBER_QOS_DEFAULT;
  if (!options.partition.empty()) {
    pub_qos.partition().push_back(options.partition.c_str());
    sub_qos.partition().push_back(options.partition.c_str());
  }
  publisher = participant->create_publisher(pub_qos);
  subscriber = participant->create_subscriber(sub_qos);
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
          options.participant_profile, options)) {}

Participant::~Participant() = default;
Participant::Participant(Participant&&) noexcept = default;
Participant& Participant::operator=(Participant&&) noexcept = default;

int Participant::domain() const { return core_->domain; }

void Participant::enable() const {
  if (core_->participant->is_enabled()) return;
  if (core_->participant->enable() != ReturnCode_t::RETCODE_OK) {
    throw std::runtime_error("cas_dds: cannot enable the participant on domain " + std::to_string(core_->domain));
  }
  // Fast DDS enables the endpoints made while the participant was disabled
  // without reporting which failed; one that did would only show up later
  // as a write that fails or a peer that never matches. Under DDS-Security
  // that is an endpoint the permissions do not grant (e.g. a PKI made for a
  // smaller team): bad input, named here.
  std::string refused;
  std::vector<dds::DataWriter*> writers;
  core_->publisher->get_datawriters(writers);
  for (const auto* w : writers)
    if (!w->is_enabled()) refused += (refused.empty() ? "write " : ", write ") + w->get_topic()->get_name();
  std::vector<dds::DataReader*> readers;
  core_->subscriber->get_datareaders(readers);
  for (const auto* r : readers)
    if (!r->is_enabled()) refused += (refused.empty() ? "read " : ", read ") + r->get_topicdescription()->get_name();
  if (refused.empty()) return;
  if (!core_->security_identity.empty())
    throw std::invalid_argument("DDS-Security: the permissions of " + core_->security_identity + " do not allow: " +
                                refused + " (a PKI made for another scenario or team size? see the Fast DDS log above)");
  throw std::runtime_error("cas_dds: Fast DDS could not enable: " + refused + " (see the Fast DDS log above)");
}
const std::string& Participant::profiles_file() const { return core_->profiles_file; }
dds::DomainParticipant& Participant::native() const { return *core_->participant; }
dds::Publisher& Participant::publisher() const { return *core_->publisher; }
dds::Subscriber& Participant::subscriber() const { return *core_->subscriber; }

dds::Topic& Participant::topic(const std::string& name, const dds::TypeSupport& type) const {
  return core_->topic(name, type);
}

}  // namespace cas_dds
