#include "cas_dds/run_end.hpp"

#include <spdlog/spdlog.h>

#include <thread>

#include "cas_dds/node.hpp"

namespace cas_dds {

void say_goodbye(Checkpointer& checkpoints, Presence& presence, int steps, const std::string& who) {
  checkpoints.crash_point("final");  // test hook: the final command in, nothing recorded
  if (checkpoints.enabled()) checkpoints.save(static_cast<std::uint32_t>(steps + 1), std::string());
  checkpoints.crash_point("finished");  // test hook: the record written, no goodbye said
  // Not acknowledged by every matched reader: after a restart of the base
  // station its dead predecessor's reader stays matched until its
  // participant's lease ends, and never acknowledges. The base station that
  // counts has the goodbye, or counts this node ended once it is gone.
  if (!presence.set_finished(kGoodbyeTimeout))
    spdlog::debug("{}: not every reader acknowledged the goodbye within {} ms", who, kGoodbyeTimeout.count());
}

void say_goodbye_again(Presence& presence, const PeerId& base) {
  const bool base_there = wait_until(
      [&] {
        const auto st = presence.state(base);
        return st == PeerState::ready || st == PeerState::starting;
      },
      kGoodbyeTimeout);
  if (base_there) presence.set_finished(kGoodbyeTimeout);
}

int await_goodbyes(RunEnd& end, const Presence& presence, std::unique_lock<std::mutex>& lock,
                   const std::function<void(const RunEnd::Actions&)>& act) {
  for (;;) {
    lock.unlock();  // the reader callbacks take the lock
    std::this_thread::sleep_for(kPhasePollPeriod);
    lock.lock();
    if (interrupted()) return kExitInterrupted;
    note_progress();
    const auto a = end.poll(presence.table(), presence.since_start());
    act(a);
    if (a.done) return kExitOk;
  }
}

}  // namespace cas_dds
