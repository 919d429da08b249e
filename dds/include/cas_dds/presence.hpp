// Who is on the bus: every node announces a Hello {role, id, nonce, pid} on a
// latched topic keyed by (role, id) and tracks the Hellos of the others.
//
//   cas_dds::Presence presence(participant, "robot", 3);
//   presence.ensure_unique(std::chrono::milliseconds(500));   // throws on a duplicate id
//   presence.wait_for_count("robot", 4, std::chrono::seconds(10));
//
// A peer counts as lost when its Hello writer loses liveliness (process killed
// or hung: noticed ~1 s later, the lease of the cas_presence profile) or
// unmatches (clean exit: noticed at once). A peer that regains liveliness
// counts as back. Presence runs one thread that asserts this node's liveliness.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "cas_dds/participant.hpp"

namespace cas_dds {

// Thrown by Presence::ensure_unique when another process holds this identity.
class DuplicateIdentity : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct PeerId {
  std::string role;
  std::uint32_t id = 0;
  bool operator<(const PeerId& o) const { return role != o.role ? role < o.role : id < o.id; }
  bool operator==(const PeerId& o) const { return role == o.role && id == o.id; }
};

class Presence {
 public:
  // Called on a Fast DDS thread when a peer appears (joined=true) or is lost.
  using PeerCallback = std::function<void(const PeerId&, bool joined)>;

  Presence(const Participant& p, std::string role, std::uint32_t id, PeerCallback on_change = {});
  ~Presence();
  Presence(const Presence&) = delete;
  Presence& operator=(const Presence&) = delete;

  // Live peers (never this node itself), sorted.
  std::vector<PeerId> peers() const;
  std::size_t count(const std::string& role) const;
  // True once at least `n` live peers of `role` are known; false on timeout.
  bool wait_for_count(const std::string& role, std::size_t n,
                      std::chrono::milliseconds timeout) const;
  // Peers seen and then lost, in the order they were lost.
  std::vector<PeerId> lost() const;

  // Non-empty once an older process is found announcing this node's
  // (role, id): this node is the duplicate and must not run. (The older one
  // ignores the newcomer.) Nodes poll it while they wait and run.
  std::string duplicate() const;
  // Waits up to `settle` for a duplicate of this node's identity and throws
  // std::runtime_error describing it if one shows up (returns early then).
  void ensure_unique(std::chrono::milliseconds settle) const;
  // Throws DuplicateIdentity if duplicate() is non-empty.
  void throw_if_duplicate() const;

  std::uint64_t nonce() const;

  struct State;  // defined in presence.cpp

 private:
  std::unique_ptr<State> state_;
};

}  // namespace cas_dds
