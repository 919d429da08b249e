#include "cas_dds/peer.hpp"

#include <fmt/format.h>

namespace cas_dds {

std::string PeerId::to_string() const {
  if (role == "emulator") return "channel_emulator";
  if (role == "base") return "base_station";
  return role + " " + std::to_string(id);
}

std::string PeerId::node_name() const {
  if (role == "robot") return "robot_" + std::to_string(id);
  return role == "emulator" ? "channel_emulator" : "base_station";
}

const char* to_string(PeerState s) {
  switch (s) {
    case PeerState::unseen: return "never seen";
    case PeerState::starting: return "not ready";
    case PeerState::ready: return "ready";
    case PeerState::lapsed: return "liveliness lapsed";
    case PeerState::lost: return "lost";
  }
  return "?";
}

std::optional<std::string> peer_gone(const PeerView& peer, bool resumable, double grace_s) {
  if (peer.state == PeerState::lost) return fmt::format("no liveliness for more than {} s", grace_s);
  if (peer.incarnations > 1 && !resumable)
    return std::string("it restarted, and a restarted node cannot rejoin a run without --checkpoint-dir");
  return std::nullopt;
}

}  // namespace cas_dds
