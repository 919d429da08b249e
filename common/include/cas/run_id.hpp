// The identity of a run: every node of one distributed run derives the same
// id from what decides its results (the effective scenario after --seed and
// --set, which includes the seed, and the wire protocol version), announces
// it, and talks only to peers with the same id (one DDS partition per run
// id). Two runs of different scenarios or seeds on one DDS domain then never
// see each other; two processes of the same run with the same role and id
// are duplicates.
#pragma once

#include <cstdint>
#include <string>

#include "cas/config.hpp"

namespace cas {

// Bumped whenever a wire type or the lockstep protocol changes meaning, so
// that nodes of different versions refuse to form a team instead of
// misreading each other. 2: per-identity Hello with ready/run_id, per-robot
// decision map topics, StepCommand::lost_robots. 3: one Transmission per
// outcome to the base station (cas_transmission), the final command to the
// emulator on cas_run_end. 4: Hello::finished (a node's goodbye: the base
// station ends the run once every live peer has said it).
inline constexpr std::uint32_t kProtocolVersion = 4;

// 16 lowercase hex digits: FNV-1a (64 bit) of the canonical YAML of `s`
// (cas::to_yaml, so key order and number formatting are fixed) followed by
// the protocol version. Not a cryptographic hash: it tells runs apart, it
// does not authenticate them (that is DDS-Security's job).
std::string run_id(const Scenario& s);

// The fully resolved scenario as a results folder records it (scenario.yaml):
// `name: <s.name>` and then to_yaml(s), every key with its value. `cas_sim
// --scenario` on this text runs the same run (the same name, seed and keys).
std::string resolved_yaml(const Scenario& s);
// 16 lowercase hex digits: FNV-1a (64 bit) of resolved_yaml(s). summary.json
// and montecarlo.json record it; a resumed study compares it to tell a finished
// run of the same scenario from one of another.
std::string scenario_hash(const Scenario& s);
// FNV-1a, 64 bit, of `text` continuing from `h`; as 16 lowercase hex digits.
std::uint64_t fnv1a64(const std::string& text, std::uint64_t h = 0xcbf29ce484222325ULL);
std::string hex64(std::uint64_t h);

}  // namespace cas
