// The base station's checkpoint: BaseStation's own state (save_state) after
// what the lockstep and the result files need to continue a run exactly
// where it stood. The DDS node writes it after every step and, once the run
// is over, as its record of the end (step = steps + 1; docs/faults.md).
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "base_station.hpp"
#include "cas/checkpoint.hpp"
#include "results_writer.hpp"

namespace cas {

struct BaseStationCheckpoint {
  std::vector<std::uint32_t> reported;   // the outcomes of the last step, for the next command
  std::vector<std::uint32_t> lost_ids;   // robots lost so far, in the order of their losses
  ResultsWriter::Position files;         // where metrics.csv and trajectories.csv stand
  std::map<std::string, std::vector<std::uint32_t>> restarts;  // node -> open step at each restart
};

// The checkpoint's payload: `c`, then bs.save_state().
std::string encode_base_station_checkpoint(const BaseStationCheckpoint& c, const BaseStation& bs);
// Restores `bs` from a payload and returns the rest; throws CheckpointError
// (naming `where`) for a torn or corrupt payload.
BaseStationCheckpoint decode_base_station_checkpoint(const std::string& payload, const std::string& where,
                                                     BaseStation& bs);

// A base station's state at its start: from its checkpoint `c` (restores
// `bs`; refuses, with a CheckpointError naming `where`, a checkpoint whose
// step and state disagree), with this start recorded as a restart at the
// open step when `resuming`. `ended` says whether `c` is the record of a run
// this node had ended (step steps + 1: only the results to write again).
struct BaseStationStart {
  BaseStationCheckpoint state;
  bool ended = false;
};
BaseStationStart start_base_station(const std::optional<Checkpoint>& c, bool resuming, int steps,
                                    const std::string& where, BaseStation& bs);

// summary.json's `restarts`: {count, nodes: [{node, count, steps}], duplicate_messages}.
nlohmann::json restarts_json(const std::map<std::string, std::vector<std::uint32_t>>& restarts,
                             std::uint64_t duplicate_messages);

}  // namespace cas
