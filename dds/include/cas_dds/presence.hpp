// Who is on the bus. Every node announces a Hello {role, id, nonce, pid,
// started, ready, run id, protocol} on its own latched topic
// (cas_hello_<role>_<id>) and watches the Hellos of the peers it depends on:
//
//   cas_dds::Presence presence(participant, {"robot", 3},
//                              {{"base", 0}, {"emulator", 0}}, options);
//   ...                                  // the node's other endpoints
//   participant.enable(); presence.start();   // when it started disabled
//   ...                                                      // endpoints matched
//   presence.ensure_unique(std::chrono::milliseconds(500));  // throws on a duplicate id
//   presence.set_ready();
//   if (presence.ready({"base", 0})) ...
//
// Watching only the peers a node needs keeps the background traffic linear
// in the team size: robots do not watch each other.
//
// When a peer counts as lost (the rule the README documents):
//   * its Hello writer's liveliness lapsed (the 1 s MANUAL_BY_TOPIC lease of
//     the cas_presence profile: a process killed, stopped or starved) or the
//     writer unmatched (a clean exit), and it has not come back for longer
//     than the grace time (Options::grace, the nodes' --peer-grace), or
// A lapse shorter than the grace time is forgotten. Another process that
// announces the identity of a peer that is not alive is that peer's next
// incarnation (a restart): incarnations() counts them, and the nodes decide
// what a restart means (without --resume: the old one is lost). Liveliness is asserted by
// a thread of this class alone, never by the thread that computes a step.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "cas_dds/participant.hpp"
#include "cas_dds/peer.hpp"

namespace cas_dds {

// Thrown by Presence::ensure_unique / throw_if_duplicate when another process
// holds this identity.
class DuplicateIdentity : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Presence {
 public:
  struct Options {
    std::string run_id;                          // announced; a peer with another is ignored
    std::chrono::milliseconds grace{2000};       // see the rule above
  };
  // What a node knows of one watched peer (peer.hpp).
  using State = PeerState;
  // Called on a Fast DDS thread when a watched peer appears (joined = true)
  // or its liveliness lapses (joined = false; it may still come back).
  using PeerCallback = std::function<void(const PeerId&, bool joined)>;

  Presence(const Participant& p, PeerId self, std::vector<PeerId> watched, Options options,
           PeerCallback on_change = {});
  ~Presence();
  Presence(const Presence&) = delete;
  Presence& operator=(const Presence&) = delete;

  // Publishes this node's Hello and starts asserting its liveliness. The
  // constructor does it when the participant is enabled; a node whose
  // participant starts disabled calls it after Participant::enable().
  void start();
  // Republishes this node's Hello with ready = true.
  void set_ready();
  // Republishes this node's Hello with finished = true (its goodbye: it has
  // ended the run) and waits up to `timeout` for every matched reader to
  // acknowledge it; false if some did not.
  bool set_finished(std::chrono::milliseconds timeout);
  // State, incarnations and goodbye of one watched peer, or of all of them.
  PeerView view(const PeerId& peer) const;
  PeerTable table() const;
  // Whether the current incarnation of `peer` said goodbye (set_finished).
  // It stays true after that process is gone; a restart starts afresh.
  bool finished(const PeerId& peer) const;
  // Time since start() (since construction before it).
  std::chrono::milliseconds since_start() const;

  State state(const PeerId& peer) const;
  bool ready(const PeerId& peer) const { return state(peer) == State::ready; }
  // The watched peers in `state`, sorted.
  std::vector<PeerId> in_state(State s) const;
  // Watched peers not ready now, each with why ("never seen", "not ready",
  // "lost"), e.g. "robot 4 (never seen), channel emulator (not ready)".
  std::string not_ready_description() const;
  // How many incarnations (processes) of `peer` were seen.
  std::uint32_t incarnations(const PeerId& peer) const;

  // Non-empty once an older process is found announcing this node's
  // identity in the same run: this node is the duplicate and must not run.
  std::string duplicate() const;
  // Waits until `settle`, or as long again as the node has waited for its
  // peers (at most 5 s), has passed since this Presence announced itself;
  // call it after the other start-up waits, just before set_ready. Throws
  // DuplicateIdentity if a duplicate of this node's identity showed up
  // meanwhile (returns early then).
  void ensure_unique(std::chrono::milliseconds settle) const;
  void throw_if_duplicate() const;

  // The longest time between two liveliness assertions of this node so far.
  // Longer than the lease means the peers saw this node lapse (it was
  // stopped, or starved of CPU).
  std::chrono::milliseconds longest_assert_gap() const;
  // Time since the last assertion (0 before start()).
  std::chrono::milliseconds since_last_assert() const;

  std::uint64_t nonce() const;

  struct State_;  // defined in presence.cpp

 private:
  std::unique_ptr<State_> state_;
};


}  // namespace cas_dds
