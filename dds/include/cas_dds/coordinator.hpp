// The base station's lockstep policy, as state machines without middleware
// (events in, actions out, time injected): StepCoordinator for the steps,
// RunEnd for the end of the run. The node (base_station_node.cpp) feeds them
// what Presence sees and does what they say: announce, mark lost, abort.
//
// The rules (README, docs/distributed.md and docs/faults.md):
//  * A step waits for every live robot's outcome. A robot is lost when it is
//    gone (peer_gone: lapsed past the grace time, or restarted without
//    checkpoints), or when its outcome is not in within the step deadline
//    (--step-timeout) of the step's command. The emulator gone ends the run.
//  * With checkpoints a restarted peer (a new incarnation) is waited for,
//    and gets the open step's command again once it is ready; the command
//    also goes out again every kReannouncePeriod while a peer is away and
//    for kRejoinWindow after a rejoin (or after this node resumed). While a
//    peer is away the deadline waits too.
//  * The run ends once every live peer has said goodbye or is gone: see
//    RunEnd.
#pragma once

#include <chrono>
#include <cstdint>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "cas_dds/clock.hpp"
#include "cas_dds/peer.hpp"

namespace cas_dds {

struct LockstepOptions {
  bool resumable = false;                   // --checkpoint-dir given
  std::chrono::milliseconds step_timeout{5000};
  std::chrono::milliseconds grace{2000};    // --peer-grace
  std::chrono::milliseconds reannounce_period = kReannouncePeriod;
  std::chrono::milliseconds rejoin_window = kRejoinWindow;
};

// A restart to record in summary.json's `restarts`: the node, and the open
// step when it was noticed.
struct RestartSeen {
  std::string node;
  std::uint32_t step = 0;
};

class StepCoordinator {
 public:
  struct Loss {
    std::uint32_t robot = 0;
    std::string why;
  };
  // What the node must do now.
  struct Actions {
    std::optional<std::string> abort;  // the emulator is gone: end the run (why)
    std::vector<Loss> lost;            // robots to mark lost (already off live())
    bool announce = false;             // send the open step's command again
    std::vector<RestartSeen> restarts;
    std::vector<std::string> notes;    // lines for the log
  };

  // `robots`: the team size; `lost_before`: robots lost before this node
  // (re)started; `resumed`: this node continues from a checkpoint (the
  // re-announce window is open from the start).
  StepCoordinator(LockstepOptions options, const Clock& clock, std::uint32_t robots,
                  std::vector<std::uint32_t> lost_before, bool resumed);

  // The peers once every one is ready: the incarnations a restart is
  // counted from (and, for a resumed node, the start of the re-announce window).
  void start(const PeerTable& peers);
  // Step k is open: its command went out for the first time now.
  void opened(std::uint32_t k);
  // A command (any) went out now: the re-announce period counts from here.
  void announced();

  // Step k waits. First the losses: peers gone (peer_gone). An abort ends
  // the run; the lost robots are off live() on return.
  Actions losses(const PeerTable& peers);
  // Then, while the step still waits for the outcomes of `missing` (live
  // robots): restarts and rejoins, the re-announce cadence, the deadline.
  Actions waiting(const PeerTable& peers, const std::vector<std::uint32_t>& missing);

  std::uint32_t open_step() const { return step_; }
  const std::vector<std::uint32_t>& live() const { return live_; }
  // Every robot lost, in the order of their losses (those before a restart first).
  const std::vector<std::uint32_t>& lost() const { return lost_; }
  bool is_live(std::uint32_t robot) const;

 private:
  void drop(std::uint32_t robot, std::string why, Actions& a);

  LockstepOptions opt_;
  const Clock& clock_;
  std::vector<std::uint32_t> live_, lost_;
  std::map<PeerId, std::uint32_t> incarnations_;
  std::set<PeerId> to_reannounce_;
  std::uint32_t step_ = 0;
  bool resumed_ = false;
  TimePoint deadline_{}, last_announce_{}, last_rejoin_{};
};

// The end of the run: the final command must reach every live peer, and the
// run ends once each has said goodbye (PeerView::finished) or is gone
// (lost). The final command goes out again every kReannouncePeriod to peers
// that are there and have not said goodbye (one not matched yet when it
// first went out: a volatile command does not reach it later), and at once
// to a restarted peer (with checkpoints) once it is ready. A peer seen for
// the first time here is no restart (a base station resumed after the final
// command sees its peers anew); one never seen for the grace time has ended
// (a resumed base station cannot see the peers that ended before it came
// back). A peer that is there but never says goodbye is given up after the
// step timeout plus the grace time.
class RunEnd {
 public:
  struct Actions {
    bool done = false;
    bool announce = false;  // send the final command again, to `waiting` (no one else needs it)
    std::vector<PeerId> waiting;         // the peers not ended yet
    std::optional<std::string> gave_up;  // done, but these peers never said goodbye
    std::vector<RestartSeen> restarts;
    std::vector<std::string> notes;
  };
  // `final_step` = steps + 1; the final command went out at construction.
  RunEnd(LockstepOptions options, const Clock& clock, std::vector<PeerId> watched,
         std::vector<std::uint32_t> lost_robots, std::uint32_t final_step, const PeerTable& peers_now);
  // `since_presence_start`: how long this node has been on the bus.
  Actions poll(const PeerTable& peers, std::chrono::milliseconds since_presence_start);

 private:
  LockstepOptions opt_;
  const Clock& clock_;
  std::vector<PeerId> watched_;
  std::vector<std::uint32_t> lost_;
  std::uint32_t final_step_;
  std::map<PeerId, std::uint32_t> incarnations_;
  std::set<PeerId> restarted_;
  TimePoint started_, last_announce_;
};

}  // namespace cas_dds
