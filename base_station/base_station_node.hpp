// The base station node: one run of it, as a class whose parts read one
// at a time. Its start-up waits, the end of the run and main() are in
// base_station_node.cpp; the steps (the transmissions' callback, the
// announcements, the wait for a step and its close) in
// base_station_steps.cpp. Each transmission is applied in the reader's
// callback, on the Fast DDS thread that received it (StepIntake), and the
// one that completes the step announces the next at once; the node's
// thread then fuses the step, writes it and watches the peers. The two
// share the members below `mutex_` under it.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include "base_station.hpp"
#include "cas/checkpoint.hpp"
#include "cas_dds/checkpointer.hpp"
#include "cas_dds/clock.hpp"
#include "cas_dds/coordinator.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/presence.hpp"
#include "node_checkpoint.hpp"
#include "node_io.hpp"
#include "live_server.hpp"
#include "results_writer.hpp"
#include "run_recorder.hpp"
#include "step_intake.hpp"

namespace cas {

class BaseStationNode {
 public:
  // `record`: write run.mcap (RunRecorder) beside the other results;
  // `live`: stream the run (live_server.hpp) and pace it.
  BaseStationNode(const cas_dds::NodeOptions& opt, double step_timeout_s, bool record = true,
                  const live::Flags& live = {});
  // The whole run; returns the exit code (cas_dds/node.hpp). Throws
  // cas_dds::DuplicateIdentity when another process has this identity
  // (a fresh run then removes the result files it created).
  int run(const std::string& out_dir);

 private:
  using Clock = std::chrono::steady_clock;
  static std::vector<cas_dds::PeerId> watched(std::uint32_t n);
  std::optional<int> await_peers();  // nullopt once every peer is ready
  // The final command goes to the robots and, on cas_run_end, to the
  // emulator; sent again, only to those still waited for.
  void announce(std::uint32_t step, bool final, bool to_robots = true, bool to_emulator = true);
  void open(std::uint32_t k);
  void on_complete(bool completed);
  void on_transmission(const cas_idl::Transmission& w);
  void record(const std::vector<cas_dds::RestartSeen>& restarts, const std::vector<std::string>& notes);
  void mark_lost(const std::vector<cas_dds::StepCoordinator::Loss>& lost);
  // Waits for the open step k's outcomes, watching the peers meanwhile;
  // kExitOk once it is complete.
  int await_step(std::uint32_t k, ResultsWriter& writer, std::unique_lock<std::mutex>& lock);
  int run_steps(ResultsWriter& writer, RunRecorder* recorder, bool after_last_step);
  // The final command out, every goodbye in (or its peer gone), the record
  // of the end in the checkpoint.
  int end_run();
  double seconds_since(Clock::time_point t) const { return std::chrono::duration<double>(Clock::now() - t).count(); }

  const Clock::time_point t0_ = Clock::now();
  const cas_dds::NodeOptions& opt_;
  const Scenario s_;
  const std::uint32_t n_, steps_;
  const bool record_run_;
  const live::Flags live_flags_;
  std::optional<live::Server> live_;
  live::Pacer pacer_;
  BaseStation bs_;
  cas_dds::Checkpointer checkpoints_;
  const std::optional<Checkpoint> restored_;
  BaseStationStart start_;
  BaseStationCheckpoint& node_;
  cas_dds::Participant p_;
  const std::vector<cas_dds::PeerId> watched_;
  cas_dds::Presence presence_;
  const cas_dds::LockstepOptions lockstep_;
  const cas_dds::Clock& clock_ = cas_dds::SteadyClock::instance();
  cas_dds::StepCoordinator coordinator_;
  NodeRunRecord record_;

  std::mutex mutex_;
  std::condition_variable step_done_;
  bool complete_ = false;  // the open step's outcomes all in, not closed yet
  std::exception_ptr callback_error_;
  cas_dds::RateLimitedLog junk_;
  StepIntake intake_;
  std::vector<std::uint32_t> reported_;
  Clock::time_point step_start_ = Clock::now();
  BaseStationLinks links_;  // last: its reader's callback uses the members above
};

}  // namespace cas
