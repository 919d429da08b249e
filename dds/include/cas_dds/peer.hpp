// What a node knows of a peer, and the one rule, shared by all three nodes,
// of when a peer is gone for good. Middleware-free: cas_dds::Presence fills
// a PeerView from the Hellos and liveliness it sees (presence.hpp); the
// policies (coordinator.hpp, step_driver.hpp) decide from PeerViews alone.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <optional>
#include <string>

namespace cas_dds {

struct PeerId {
  std::string role;  // "robot", "emulator", "base"
  std::uint32_t id = 0;
  bool operator<(const PeerId& o) const { return role != o.role ? role < o.role : id < o.id; }
  bool operator==(const PeerId& o) const { return role == o.role && id == o.id; }
  bool operator!=(const PeerId& o) const { return !(*this == o); }
  std::string to_string() const;  // "robot 3", "channel_emulator", "base_station"
  // The node's name in logs, checkpoints and summary.json ("robot_3").
  std::string node_name() const;
};

// What a node knows of one watched peer (Presence's view of it).
enum class PeerState {
  unseen,    // never announced itself
  starting,  // announced, not ready yet
  ready,     // announced ready
  lapsed,    // liveliness lost or writer gone, within the grace time
  lost,      // lapsed for longer than the grace time
};
const char* to_string(PeerState s);  // "never seen", "not ready", ...

struct PeerView {
  PeerState state = PeerState::unseen;
  std::uint32_t incarnations = 0;  // processes seen with this identity (a restart makes 2)
  bool finished = false;           // the current one said goodbye (ended the run)
};
using PeerTable = std::map<PeerId, PeerView>;

// The lockstep's timings, each named once.
// A step waits while a restarted peer is away, and for kRejoinWindow after it
// rejoined, announcing its command again every kReannouncePeriod: a command
// or a map may have died with the peer, or missed a reader not matched yet.
inline constexpr std::chrono::milliseconds kReannouncePeriod{1000};
inline constexpr std::chrono::milliseconds kRejoinWindow{10000};
// The liveliness lease of the cas_presence profile: a node that did not
// assert its liveliness for longer was seen lapsed by its peers.
inline constexpr std::chrono::milliseconds kLivelinessLease{1000};
// After such a gap a robot acts on nothing for kPauseSettle, so that the
// commands sent meanwhile (perhaps declaring it lost) reach it first
// (reliable repair follows a heartbeat, every 100 ms).
inline constexpr std::chrono::milliseconds kPauseSettle{500};
// How often the nodes' loops look at their peers.
inline constexpr std::chrono::milliseconds kPollPeriod{20};
// How often a wait that ends a phase of the run (start-up, the goodbyes)
// looks: each poll is a few locks, and the start-up is a chain of such waits
// across the nodes (survey -> robot ready -> base station), each of which
// added up to a whole period.
inline constexpr std::chrono::milliseconds kPhasePollPeriod{2};

// The peer-watch rule. A peer is gone for good when it is lost (its
// liveliness lapsed for longer than the grace time, Presence's rule) or, in
// a run without checkpoints, when it restarted (a new incarnation cannot
// rejoin: its state is gone). Returns why, or nullopt while it counts.
// `grace_s` is for the message.
std::optional<std::string> peer_gone(const PeerView& peer, bool resumable, double grace_s);

}  // namespace cas_dds
