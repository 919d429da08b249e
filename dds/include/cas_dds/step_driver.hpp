// The robot's lockstep policy, as a state machine without middleware
// (events in, actions out, time injected). The node (robot_agent_node.cpp)
// hands it the step commands that arrived, asks it what to do next and does
// it: publish maps again, act a step, finish, or fail.
//
// The rules (docs/distributed.md, docs/faults.md):
//  * Steps are acted in order, each once; a repeat is skipped, a gap fails
//    ("steps were missed"). A step waits for the link reports of the step
//    before (they may trail its command, on another topic), at most the
//    step timeout.
//  * A command that declares this robot lost stops it before it publishes
//    anything stale.
//  * After a pause longer than the liveliness lease (SIGSTOP, starvation)
//    it acts on nothing for kPauseSettle: the commands sent meanwhile, which
//    may declare it lost, are on their way.
//  * With checkpoints a step announced again (a peer restarted), or the
//    first after a resume, has its maps published again.
//  * A robot that has done nothing and hears of a later step joined a run in
//    progress: another process runs with its identity.
//  * The base station gone (peer_gone), or silent for longer than the
//    discovery timeout before step 1 and the step timeout after, ends it.
#pragma once

#include <chrono>
#include <cstdint>
#include <deque>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "cas/messages.hpp"
#include "cas_dds/clock.hpp"
#include "cas_dds/exit_codes.hpp"
#include "cas_dds/peer.hpp"

namespace cas_dds {

class StepDriver {
 public:
  struct Options {
    std::uint32_t robot = 0;
    bool resumable = false;  // --checkpoint-dir
    bool resume = false;     // --resume
    double step_timeout_s = 30.0;
    double discovery_timeout_s = 30.0;
    double grace_s = 2.0;
  };
  struct Action {
    enum Kind {
      idle,       // nothing to do until more arrives (or time passes)
      act,        // act `step`, then call acted(step)
      finish,     // the final command: the run is over
      fail,       // exit 1 with `message`
      duplicate,  // exit 3 with `message`
    } kind = idle;
    std::uint32_t step = 0;
    std::string message;
    std::string warning;  // a line to log first (a pause noticed)
    // The node's exit code for finish, fail and duplicate (cas_dds/node.hpp).
    int exit_code() const { return kind == finish ? kExitOk : kind == duplicate ? kExitDuplicate : kExitFailure; }
  };

  // `last_step`: the step this robot had done (a replayed checkpoint's, else
  // 0); `restored`: it continues from a checkpoint of a step > 0, so its
  // first command counts as announced again.
  StepDriver(Options options, const Clock& clock, std::uint32_t last_step, bool restored);

  // Valid commands that arrived, in order. Returns the steps whose maps must
  // be published again (re-announced steps, with checkpoints).
  std::vector<std::uint32_t> receive(std::vector<cas::StepCommand> commands);
  // What to do now. `assert_gap`: the longest time this node went without
  // asserting its liveliness (Presence); `continued`: SIGCONT was seen since
  // the last call; `reports_in(cmd)`: the link reports cmd needs are in.
  Action next(std::chrono::milliseconds assert_gap, bool continued,
              const std::function<bool(const cas::StepCommand&)>& reports_in);
  // The node acted `step` (after next() said act).
  void acted(std::uint32_t step);
  // Why this robot must give up on the base station, if it must.
  std::optional<std::string> watch(const PeerView& base) const;

  std::uint32_t last_step() const { return last_step_; }

 private:
  Options opt_;
  const Clock& clock_;
  std::deque<cas::StepCommand> pending_;
  std::uint32_t last_step_ = 0;
  // The highest step announced so far: a command at or below it is a
  // re-announcement (~0: the first command after a resume counts as one).
  std::uint32_t highest_announced_ = 0;
  TimePoint blocked_since_{};   // the front step waits for its reports since then (zero: not waiting)
  TimePoint last_progress_;     // last heard from the base station, or acted
  TimePoint settle_until_{};
  std::chrono::milliseconds gap_seen_{0};
};

}  // namespace cas_dds
