// run.mcap: the recording of a run (docs/watching.md), made from what the
// base station holds after each closed step, so that cas_sim, a study's runs
// and the distributed base station write the same bytes for the same
// scenario and seed. JSON messages with jsonschema schemas, Foxglove's
// well-known schemas where one fits:
//
//   /channel/power_db, /channel/connected, /map/truth   foxglove.Grid, once (t = 0)
//   /base_station                                       foxglove.SceneUpdate, once
//   /map/fused, /map/error_bound, /map/error_probability  foxglove.Grid, at step 1
//       and then at every step where a kept map changed them (fewer for very
//       large grids: grid_stride)
//   /robots                                             foxglove.SceneUpdate, each step
//   /metrics                                            cas.Metrics (metrics.csv's row), each step
//   /log                                                foxglove.Log: the run's own events
//
// Times are simulated: step k is logged at k * kStepPeriodNs (1 s), the static
// channels and the run's first line at 0. Nothing in the file comes from a
// clock, a host or a process, and the log holds only lines that depend on
// the run alone (no process logs), so the file is a function of the
// scenario and seed. One chunk per step.
//
// The file is written as run.mcap.part and renamed to run.mcap by finish()
// (a reader never sees half a recording). A restarted base station continues
// the .part file after its checkpoint's step (the second constructor).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "base_station.hpp"
#include "cas/channel.hpp"
#include "cas/config.hpp"
#include "cas/grid.hpp"
#include "cas/mcap_writer.hpp"

namespace cas {

class RunRecorder {
 public:
  static constexpr std::uint64_t kStepPeriodNs = 1'000'000'000;  // step k at k seconds
  static constexpr const char* kFileName = "run.mcap";
  // The dynamic grids of a run get at most this many cells per channel in
  // all (a stride in steps for larger ones; none below it).
  static constexpr double kGridCellBudget = 4194304;  // 2^22 cells: 16 MB of float32 per grid channel

  // A new recording in `dir`: the schemas, channels, the scenario (as
  // metadata "scenario": resolved_yaml) and, at time 0, the static
  // channels and the run's first log line. Throws std::runtime_error if it
  // cannot write.
  RunRecorder(const std::filesystem::path& dir, const Scenario& s, const ChannelField& field, const BaseStation& bs);
  // Continues the recording in `dir` whose steps 1..last_step are written
  // (what follows is cut). Throws std::runtime_error if there is none.
  RunRecorder(const std::filesystem::path& dir, const Scenario& s, std::uint32_t last_step);

  // Step st.step, just closed by `bs`. With `flush` the bytes reach the
  // operating system before it returns (a checkpoint may follow).
  void record_step(const StepStatus& st, const BaseStation& bs, bool flush = false);
  // The summary, the rename to run.mcap.
  void finish();
  // A refused run: removes the .part file.
  void discard();

  // Every how many steps the dynamic grids may be written (1 for grids up
  // to kGridCellBudget / steps cells, e.g. every paper-sized run).
  static std::uint32_t grid_stride(const Scenario& s);
  std::uint64_t bytes_written() const { return writer_.bytes_written(); }

 private:
  struct Channels {
    std::uint16_t power, connected, truth, base, fused, bound, perr, robots, metrics, log;
  };
  RunRecorder(const std::filesystem::path& dir, const Scenario& s, mcap::Writer w);
  void log(std::uint64_t t_ns, const std::string& line);
  std::string grid_json(std::uint64_t t_ns, const std::string& data, int cell_bytes, int type,
                        const char* field) const;

  std::filesystem::path dir_;
  Scenario s_;
  Grid grid_;
  std::uint32_t stride_;
  mcap::Writer writer_;
  Channels ch_{};
};

}  // namespace cas
