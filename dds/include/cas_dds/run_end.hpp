// The node side of the end of a run (docs/faults.md, "Killed after the last
// step"), the same in every node: a robot or the emulator that acts on the
// final command records the end in its checkpoint and says goodbye; one
// restarted from that record says goodbye again; the base station waits
// for every goodbye (RunEnd, coordinator.hpp).
#pragma once

#include <functional>
#include <mutex>
#include <string>

#include "cas_dds/checkpointer.hpp"
#include "cas_dds/coordinator.hpp"
#include "cas_dds/presence.hpp"

namespace cas_dds {

// A robot or the emulator has the final command: the test hook "final", the
// record of the end in its checkpoint (step steps + 1), the hook "finished",
// then the goodbye (Presence::set_finished), acknowledged within
// kGoodbyeTimeout or warned about. `who` names the node in the warning.
void say_goodbye(Checkpointer& checkpoints, Presence& presence, int steps, const std::string& who);

// A node restarted from its record of the end: if the base station is there
// (seen within kGoodbyeTimeout) it may be waiting for this node's goodbye,
// so say it again; a base station not seen has ended too. Call after
// Presence::start().
void say_goodbye_again(Presence& presence, const PeerId& base);

// The base station's side: polls `end` (every kPhasePollPeriod, with `lock`
// released between polls) until every live peer has said goodbye or is
// gone, handing each poll's actions to `act` (under `lock`). Returns
// kExitOk, or kExitInterrupted.
int await_goodbyes(RunEnd& end, const Presence& presence, std::unique_lock<std::mutex>& lock,
                   const std::function<void(const RunEnd::Actions&)>& act);

}  // namespace cas_dds
