// A node's checkpoints, the same way in all three nodes: with
// --checkpoint-dir DIR the node writes DIR/<node>.ckpt after every step
// (cas/checkpoint.hpp: atomic, named, checksummed), and with --resume it
// starts from that file. A node started without --resume removes what an
// earlier run left there; a run that ends normally removes its checkpoint.
//
// Test only: CAS_TEST_CRASH_IN_CHECKPOINT=NODE:STEP[,NODE:STEP...] makes the
// node named NODE (robot_1, base_station) exit with status 137 halfway
// through writing the temporary file of its checkpoint of step STEP, as a
// kill -9 at that moment would; a node started with --resume ignores it.
// CAS_TEST_CRASH_AT=NODE:POINT[,NODE:POINT...] kills the node named NODE
// with SIGKILL when it passes the named point (crash_point below; the
// points each node has are listed where it calls it, and in the README's
// "Faults"); a node started with --resume ignores it too.
#pragma once

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "cas/checkpoint.hpp"
#include "cas_dds/node.hpp"

namespace cas_dds {

class Checkpointer {
 public:
  // Throws std::invalid_argument for --resume without --checkpoint-dir, or
  // a folder that cannot be made.
  Checkpointer(const NodeOptions& opt, std::string node, std::string run_id);

  bool enabled() const { return !path_.empty(); }
  bool resuming() const { return resume_; }
  const std::filesystem::path& path() const { return path_; }
  // With --resume: removes the temporary files a killed writer left (never
  // read; logged), then reads the checkpoint. nullopt without --resume or
  // when there is none yet (the node was killed before its first one).
  // Throws cas::CheckpointError for a torn or foreign file.
  std::optional<cas::Checkpoint> load();
  // Writes the checkpoint of `step` if enabled.
  void save(std::uint32_t step, std::string payload);
  // Removes the checkpoint (the run ended normally).
  void remove();
  // The test hook: SIGKILL to this process if CAS_TEST_CRASH_AT names this
  // node and `point` (e.g. "step:75", "final") and the node was not started
  // with --resume. A no-op otherwise.
  void crash_point(const std::string& point) const {
    if (!crash_points_.empty()) crash_if_named(point);
  }
  // The same for "NAME:STEP" ("step", 75 -> "step:75").
  void crash_point(const char* name, std::uint32_t step) const {
    if (!crash_points_.empty()) crash_if_named(std::string(name) + ":" + std::to_string(step));
  }
  // A node's record of having ended a run (its checkpoint after the final
  // command, step = steps + 1): a node restarted from it knows the run is over.
  static bool is_finished_record(const cas::Checkpoint& c, int steps) {
    return c.step == static_cast<std::uint32_t>(steps) + 1;
  }
  // Median and largest time of one save() so far, in seconds (0 if none).
  double median_save_seconds() const;
  double max_save_seconds() const;

 private:
  void crash_if_named(const std::string& point) const;
  std::filesystem::path path_;
  std::string node_, run_id_;
  bool resume_ = false;
  std::optional<std::uint32_t> crash_step_;  // the test hook's step for this node
  std::vector<std::string> crash_points_;    // CAS_TEST_CRASH_AT's points for this node
  std::vector<double> save_seconds_;
};

}  // namespace cas_dds
