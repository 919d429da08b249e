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
// std::runtime_error naming the file, profile and domain. With
// Options::discovery_servers set, the participant is a Discovery Server
// CLIENT of those servers instead of using the profile's discovery (for
// networks without multicast; see docs/deployment.md). Writers and Readers
// made from a Participant share ownership of its DDS entities, so they may be
// destroyed in any order relative to the Participant object itself.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <fastdds/dds/topic/TypeSupport.hpp>

#include "cas_dds/domain.hpp"
#include "cas_dds/security.hpp"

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

// The port `fastdds discovery` listens on when not given -p.
inline constexpr std::uint16_t kDefaultDiscoveryServerPort = 11811;

// One Fast DDS Discovery Server that a participant joins as a CLIENT.
struct DiscoveryServer {
  std::string host;     // as written (a name or a dotted IPv4 address)
  std::string address;  // the IPv4 address `host` resolved to
  std::uint16_t port = kDefaultDiscoveryServerPort;
  // The server's id, `fastdds discovery -i ID`: Fast DDS derives the server's
  // GUID prefix from it (44.53.ID.5f.45.50.52.4f.53.49.4d.41), and a client
  // must know that prefix to talk to the server.
  int id = 0;

  std::string to_string() const;  // "id 0 at host:port (address)"
};

// Parses a server list "HOST[:PORT][,HOST[:PORT]...]" (';' also separates,
// as in Fast DDS's ROS_DISCOVERY_SERVER). As in ROS_DISCOVERY_SERVER, the
// position in the list is the server id: the first entry is the server
// started with `-i 0`, the second `-i 1`, and so on. PORT defaults to 11811.
// HOST is an IPv4 address or a name resolved now to its first IPv4 address.
// Throws std::invalid_argument, starting with `origin` (e.g.
// "--discovery-server"), on an empty list or entry, a bad port, an
// unresolvable host, IPv6, 0.0.0.0 or more than 256 servers.
std::vector<DiscoveryServer> parse_discovery_servers(const std::string& list,
                                                     const std::string& origin);

class Participant {
 public:
  struct Options {
    std::string profiles_file;  // empty: resolve_profiles_file()
    std::string participant_profile = profiles::kParticipant;
    std::string name;           // participant name seen by discovery tools; empty: profile's
    // Empty: discovery as the profile says (loopback.xml: unicast to
    // 127.0.0.1; udp_only.xml: multicast). Not empty: Discovery Server
    // CLIENT of these servers; the profile's transports still apply, so they
    // must reach the servers' addresses (loopback.xml only reaches 127.0.0.1).
    std::vector<DiscoveryServer> discovery_servers;
    // The DDS partition of every publisher and subscriber of the participant
    // (empty: the default partition). Nodes use "cas_" + run id, so runs
    // with different ids share a domain without matching each other.
    std::string partition;
    // How many participants the run will have on this domain (0: unknown).
    // Unicast discovery over UDP reaches participant ids below the UDP
    // transport's maxInitialPeersRange; it is raised to cover this count
    // plus a margin for tools (injectors, monitors) on the same domain.
    int expected_participants = 0;
    // Create the participant disabled: it joins discovery only at enable().
    // A node creates all its endpoints first and then joins, so that a team
    // of dozens does not renegotiate each new endpoint with every peer while
    // their discovery traffic floods in. Writes fail until enable().
    bool start_disabled = false;
    // DDS-Security (security.hpp): authenticate as this identity, encrypt,
    // and let Fast DDS enforce its permissions. Unset: no security (the
    // default), and no secure participant will talk to this one.
    std::optional<SecurityFiles> security;
    // Take a participant id that no process of this domain has used since
    // its shared-memory files were cleaned (no /dev/shm/fastrtps_port<P>
    // for its port P), instead of the lowest free one. A node restarted
    // after a kill -9 needs it: the lowest free id is the dead process's,
    // whose shared-memory port the live peers still hold open, so they
    // would keep sending into the dead port and never reach the new one.
    bool fresh_participant_id = false;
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
  // Joins discovery (Options::start_disabled); a no-op when enabled already.
  // Throws std::runtime_error if Fast DDS refuses.
  void enable() const;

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
