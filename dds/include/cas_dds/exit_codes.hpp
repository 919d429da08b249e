// Exit codes of the node programs (documented in docs/programs.md).
// Middleware-free: the lockstep's classes name them too.
#pragma once

namespace cas_dds {

inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;     // runtime failure (peer lost, timeout, I/O)
inline constexpr int kExitBadInput = 2;    // bad scenario, flags or id
inline constexpr int kExitDuplicate = 3;   // another process already has this identity
inline constexpr int kExitInterrupted = 130;

}  // namespace cas_dds
