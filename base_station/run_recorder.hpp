// run.mcap: the recording of a run (docs/watching.md), made from what the
// base station holds after each closed step, so that cas_sim, a study's runs
// and the distributed base station write the same bytes for the same
// scenario and seed. JSON messages with jsonschema schemas, Foxglove's
// well-known schemas where one fits:
//
//   /channel/power_db, /channel/connected, /map/truth   foxglove.Grid, once (t = 0)
//   /base_station                                       foxglove.SceneUpdate, once
//   /map/fused, /map/error_bound, /map/error_probability  foxglove.Grid, whole
//       maps at step 1, every keyframe_period steps (25; more for very large
//       grids) and the last step
//   /map/changes                                        cas.GridChanges, each step: the
//       cells whose fused decision, bound or error probability (as float32)
//       changed in the step, with their new values: the maps at any step are
//       the last whole ones with the changes since applied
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

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <exception>
#include <filesystem>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <tuple>
#include <vector>

#include "base_station.hpp"
#include "cas/channel.hpp"
#include "cas/config.hpp"
#include "cas/grid.hpp"
#include "cas/mcap_writer.hpp"

namespace cas {

// A recording's channel as a sink sees it: its MCAP id, topic, schema (JSON
// messages, jsonschema schemas), and what a late joiner needs of it: the
// last message (kLast), those since the last whole maps (kSinceKeyframe:
// /map/changes) or all so far (kHistory: /metrics, /log).
struct SinkChannel {
  enum class Keep { kLast, kSinceKeyframe, kHistory };
  std::uint16_t id = 0;
  std::string topic, schema_name, schema;
  Keep keep = Keep::kLast;
};

// Where a recording's messages go besides run.mcap: the live stream
// (cas::live::Server). Called in order from one thread at a time (the
// run's, or a held recording's worker); must not block.
class RecordingSink {
 public:
  virtual ~RecordingSink() = default;
  virtual void channels(const std::vector<SinkChannel>& all) = 0;  // first, once
  virtual void message(std::uint16_t channel, std::uint64_t log_time_ns, std::string_view data) = 0;
  virtual void keyframe() = 0;                      // whole maps follow (the changes before are superseded)
  virtual void step_done(std::uint64_t t_ns) = 0;  // a step's messages are all given
};

class RunRecorder {
 public:
  static constexpr std::uint64_t kStepPeriodNs = 1'000'000'000;  // step k at k seconds
  static constexpr const char* kFileName = "run.mcap";
  // Whole maps every this many steps, and at most kGridCellBudget cells per
  // map channel in a run (a longer period for larger grids; at least the
  // first and last steps' maps).
  static constexpr std::uint32_t kKeyframePeriod = 25;
  static constexpr double kGridCellBudget = 2097152;  // 2^21 cells: 8 MB of float32 per map channel
  // Deferred, at most this many bytes of steps' inputs are kept.
  static constexpr std::size_t kDeferBytes = std::size_t{64} << 20;

  // A new recording in `dir`: the schemas, channels, the scenario (as
  // metadata "scenario": resolved_yaml) and, at time 0, the static
  // channels and the run's first log line. Throws std::runtime_error if it
  // cannot write. `streamed` (the base station): each step reaches the
  // .part file as it is recorded, so that a restart continues it; otherwise
  // (cas_sim, studies) the file is written by finish() (mcap::Writer).
  // Held, `worker` makes the steps' messages on a thread of the recorder's
  // own; without, record_step makes them (a caller whose thread has time to
  // spare), or with `defer` keeps them (up to kDeferBytes of the steps'
  // inputs; past that, it makes them) for write_pending(), release() or
  // finish() to make: cas_sim's base-station thread when it would wait for
  // the robots, and then the outputs' fsyncs.
  // `sink` (optional, outlives the recorder) gets every message too; with
  // `keep_file` false run.mcap is not kept (a live stream without a
  // recording: --no-record with --live).
  RunRecorder(const std::filesystem::path& dir, const Scenario& s, const ChannelField& field, const BaseStation& bs,
              bool streamed = true, RecordingSink* sink = nullptr, bool keep_file = true, bool worker = true,
              bool defer = false);
  // Continues the recording in `dir` whose steps 1..last_step are written
  // (what follows is cut), `bs` restored at the end of step last_step.
  // Throws std::runtime_error if there is none or it ends earlier.
  // With a `sink`, the static channels (made from `field`) go to it again,
  // not to the file, which has them.
  RunRecorder(const std::filesystem::path& dir, const Scenario& s, const BaseStation& bs, std::uint32_t last_step,
              RecordingSink* sink = nullptr, const ChannelField* field = nullptr, bool keep_file = true);

  RunRecorder(const RunRecorder&) = delete;
  RunRecorder& operator=(const RunRecorder&) = delete;
  ~RunRecorder();  // an unfinished recording stays as run.mcap.part (resume continues it)

  // Step st.step, just closed by `bs`. With `flush` (streamed) the bytes
  // reach the operating system before it returns (a checkpoint may follow).
  // Held, the step's messages are made by a worker thread in order; a
  // failure there is thrown by the next record_step or by finish().
  void record_step(const StepStatus& st, const BaseStation& bs, bool flush = false);
  // Deferred: makes the messages of the oldest step kept, on the calling
  // thread (the one that calls record_step); false if none was kept.
  bool write_pending();
  // Deferred: keep at most `bytes` of steps' inputs (default kDeferBytes).
  void set_defer_budget(std::size_t bytes) { defer_bytes_ = bytes; }
  // Deferred, from any thread: from the next record_step on, the steps kept
  // and those to come are made by a thread of the recorder's own (cas_sim:
  // once the robots' thread is done, a core is free).
  void request_worker();
  // Deferred, after the last record_step: the steps kept and the file's end
  // are made by a thread of their own (while the caller writes and syncs
  // its other outputs); finish() waits for it and renames.
  void release();
  // The summary, the rename to run.mcap.
  void finish();
  // A refused run: removes the .part file.
  void discard();

  // Every how many steps the whole maps are written: kKeyframePeriod, or
  // more when the grid's cells times the run's whole maps would exceed
  // kGridCellBudget (then as many as fit, at least two).
  static std::uint32_t keyframe_period(const Scenario& s);
  std::uint64_t bytes_written() const { return writer_.bytes_written(); }

 private:
  struct Channels {
    std::uint16_t power, connected, truth, base, fused, bound, perr, changes, robots, metrics, log;
  };
  RunRecorder(const std::filesystem::path& dir, const Scenario& s, const BaseStation& bs, mcap::Writer w,
              RecordingSink* sink, bool keep_file);
  // A message to the file and the sink; the static channels (t = 0).
  void emit(std::uint16_t channel, std::uint64_t t_ns, std::string_view data, bool to_file = true);
  void emit_static(const ChannelField& field, const BaseStation& bs, bool to_file);
  // A step's inputs, taken from the base station by record_step.
  struct Step {
    StepStatus status;
    std::vector<TrajectoryRow> rows;
    std::vector<RobotRecord> records;
    double mean_bound = 0, mean_error = 0;
    std::string cells, fused, bound, perr;  // the changes: uint32 cells, uint8, float32, float32
    std::optional<std::tuple<std::string, std::string, std::string>> whole;  // the whole maps, when due
  };
  void write_step(const Step& step);  // the step's messages and its chunk
  void work();                        // the worker thread
  void stop_worker();
  void log(std::uint64_t t_ns, const std::string& line);
  static std::string log_json(std::uint64_t t_ns, const std::string& line);
  std::string grid_json(std::uint64_t t_ns, const std::string& data, int cell_bytes, int type,
                        const char* field) const;

  std::filesystem::path dir_;
  Scenario s_;
  Grid grid_;
  std::uint32_t period_;
  mcap::Writer writer_;
  Channels ch_{};
  // The maps as the recording last gave them (the changes are against
  // these), the bound and error probability in the base station's fixed point.
  std::vector<std::uint8_t> fused_;
  std::vector<std::int64_t> bound_, perr_;
  std::vector<std::uint32_t> seen_;  // per cell, the last step whose changes looked at it
  // Held recordings: the steps waiting for the worker.
  std::thread worker_;
  std::mutex queue_mutex_;
  std::condition_variable queue_cv_;
  std::deque<Step> queue_;
  bool defer_ = false;            // steps kept for write_pending / release / finish
  bool released_ = false;         // release() called: the queue is its thread's
  std::atomic<bool> worker_wanted_{false};  // request_worker()
  bool end_in_worker_ = false;    // released: the worker ends the file after the last step
  std::size_t queued_bytes_ = 0;  // deferred: the inputs kept (about)
  std::size_t defer_bytes_ = kDeferBytes;
  bool done_ = false;
  std::exception_ptr worker_error_;
  bool finished_ = false;  // run.mcap is whole and in place
  bool held_ = false;      // written by finish() (not streamed)
  RecordingSink* sink_ = nullptr;
  bool keep_file_ = true;
  std::vector<SinkChannel> sink_channels_;
};

}  // namespace cas
