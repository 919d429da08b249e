#include "cas_dds/coordinator.hpp"

#include <fmt/format.h>

#include <algorithm>

namespace cas_dds {
namespace {

const PeerId kEmulator{"emulator", 0};

double seconds(std::chrono::milliseconds d) { return std::chrono::duration<double>(d).count(); }

const PeerView& view_of(const PeerTable& peers, const PeerId& who) {
  static const PeerView unseen;
  auto it = peers.find(who);
  return it == peers.end() ? unseen : it->second;
}

}  // namespace

StepCoordinator::StepCoordinator(LockstepOptions options, const Clock& clock, std::uint32_t robots,
                                 std::vector<std::uint32_t> lost_before, bool resumed)
    : opt_(options), clock_(clock), lost_(std::move(lost_before)) {
  for (std::uint32_t i = 0; i < robots; ++i)
    if (std::find(lost_.begin(), lost_.end(), i) == lost_.end()) live_.push_back(i);
  last_announce_ = clock_.now();
  resumed_ = resumed;
}

void StepCoordinator::start(const PeerTable& peers) {
  for (const auto& [who, view] : peers) incarnations_[who] = view.incarnations;
  if (resumed_) last_rejoin_ = clock_.now();
}

void StepCoordinator::opened(std::uint32_t k) {
  step_ = k;
  deadline_ = clock_.now() + opt_.step_timeout;
  // Restarts noticed in an earlier step and not rejoined yet stay awaited.
}

void StepCoordinator::announced() { last_announce_ = clock_.now(); }

bool StepCoordinator::is_live(std::uint32_t robot) const {
  return std::find(live_.begin(), live_.end(), robot) != live_.end();
}

void StepCoordinator::drop(std::uint32_t robot, std::string why, Actions& a) {
  auto it = std::find(live_.begin(), live_.end(), robot);
  if (it == live_.end()) return;
  live_.erase(it);
  lost_.push_back(robot);
  a.lost.push_back({robot, std::move(why)});
}

StepCoordinator::Actions StepCoordinator::losses(const PeerTable& peers) {
  Actions a;
  const double grace_s = seconds(opt_.grace);
  if (auto why = peer_gone(view_of(peers, kEmulator), opt_.resumable, grace_s)) {
    a.abort = *why;
    return a;
  }
  const std::vector<std::uint32_t> live = live_;
  for (auto id : live)
    if (auto why = peer_gone(view_of(peers, {"robot", id}), opt_.resumable, grace_s)) drop(id, *why, a);
  return a;
}

StepCoordinator::Actions StepCoordinator::waiting(const PeerTable& peers, const std::vector<std::uint32_t>& missing) {
  Actions a;
  const auto now = clock_.now();
  if (opt_.resumable) {
    bool waiting_for_peer = false;
    for (const auto& [who, view] : peers) {
      if (who.role == "robot" && !is_live(who.id)) continue;
      auto& seen = incarnations_[who];
      if (view.incarnations > seen) {
        seen = view.incarnations;
        a.restarts.push_back({who.node_name(), step_});
        to_reannounce_.insert(who);
        a.notes.push_back(fmt::format("{} restarted at step {}: waiting for it to rejoin", who.to_string(), step_));
      }
      if (view.state != PeerState::ready) waiting_for_peer = true;
    }
    bool again = now - last_announce_ > opt_.reannounce_period &&
                 (waiting_for_peer || now - last_rejoin_ < opt_.rejoin_window);
    for (auto it = to_reannounce_.begin(); it != to_reannounce_.end();) {
      if (view_of(peers, *it).state == PeerState::ready) {
        a.notes.push_back(fmt::format("{} rejoined at step {}", it->to_string(), step_));
        again = true;
        last_rejoin_ = now;
        it = to_reannounce_.erase(it);
      } else {
        ++it;
      }
    }
    a.announce = again;
    // A peer on its way back is bounded by the grace time, not by the deadline.
    if (waiting_for_peer) deadline_ = std::max(deadline_, now + opt_.step_timeout);
  }
  if (now > deadline_) {
    const std::string why = fmt::format("no outcome within the step deadline of {} s", seconds(opt_.step_timeout));
    for (auto id : missing) drop(id, why, a);
  }
  return a;
}

RunEnd::RunEnd(LockstepOptions options, const Clock& clock, std::vector<PeerId> watched,
               std::vector<std::uint32_t> lost_robots, std::uint32_t final_step, const PeerTable& peers_now)
    : opt_(options),
      clock_(clock),
      watched_(std::move(watched)),
      lost_(std::move(lost_robots)),
      final_step_(final_step),
      started_(clock.now()),
      last_announce_(clock.now()) {
  for (const auto& w : watched_) incarnations_[w] = view_of(peers_now, w).incarnations;
}

RunEnd::Actions RunEnd::poll(const PeerTable& peers, std::chrono::milliseconds since_presence_start) {
  Actions a;
  std::vector<PeerId> waiting;
  bool resend = false;
  for (const auto& w : watched_) {
    if (w.role == "robot" && std::find(lost_.begin(), lost_.end(), w.id) != lost_.end()) continue;
    const PeerView& v = view_of(peers, w);
    auto& seen = incarnations_[w];
    if (v.incarnations > seen && seen > 0) {
      seen = v.incarnations;
      if (!opt_.resumable) continue;  // without checkpoints a restart is a loss
      restarted_.insert(w);
      a.restarts.push_back({w.node_name(), final_step_});
      a.notes.push_back(fmt::format("{} restarted after the last step: waiting for it to end the run", w.to_string()));
    } else if (seen == 0) {
      seen = v.incarnations;  // the first sighting
    }
    if (v.finished || v.state == PeerState::lost) continue;
    if (v.state == PeerState::unseen && since_presence_start > opt_.grace) continue;
    if (v.state == PeerState::ready && restarted_.erase(w) > 0) resend = true;
    waiting.push_back(w);
  }
  if (waiting.empty()) {
    a.done = true;
    return a;
  }
  const auto now = clock_.now();
  if (now - started_ > opt_.step_timeout + opt_.grace) {
    std::string who;
    for (const auto& w : waiting) who += (who.empty() ? "" : ", ") + w.to_string();
    a.done = true;
    a.gave_up = fmt::format("{} did not end the run within {} s of the final command: not waiting any longer", who,
                            seconds(opt_.step_timeout + opt_.grace));
    return a;
  }
  if (resend || now - last_announce_ > opt_.reannounce_period) {
    a.announce = true;
    last_announce_ = now;
  }
  a.waiting = std::move(waiting);
  return a;
}

}  // namespace cas_dds
