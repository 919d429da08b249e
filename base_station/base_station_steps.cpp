#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>

#include "cas_dds/convert.hpp"
#include "cas_dds/trace.hpp"
#include "base_station_node.hpp"

namespace cas {

void BaseStationNode::announce(std::uint32_t step, bool final, bool to_robots, bool to_emulator) {
  StepCommand cmd{step, reported_, final, coordinator_.lost()};
  std::sort(cmd.lost_robots.begin(), cmd.lost_robots.end());
  links_.announce(cmd, to_robots, to_emulator);
  coordinator_.announced();
  cas_dds::trace::mark("cmd_tx", step, 0);
}

void BaseStationNode::open(std::uint32_t k) {
  announce(k, false);
  coordinator_.opened(k);
}

void BaseStationNode::on_complete(bool completed) {  // under `mutex_`: every outcome of the open step is in
  if (!completed) return;
  complete_ = true;
  const std::uint32_t k = bs_.open_step();
  cas_dds::trace::mark("ready", k, 0);
  reported_ = bs_.reported();
  const auto now = Clock::now();
  record_.step_seconds.push_back(std::chrono::duration<double>(now - step_start_).count());
  step_start_ = now;
  if (k < steps_) open(k + 1);  // the robots work while this one is fused
}

void BaseStationNode::on_transmission(const cas_idl::Transmission& w) {  // a Fast DDS thread
  cas_dds::trace::mark("out_rx", w.report().step(), w.report().robot());
  Transmission t = cas_dds::from_wire(cas_idl::Transmission(w));  // converted outside the lock
  std::lock_guard<std::mutex> lock(mutex_);
  try {
    on_complete(intake_.receive(std::move(t), coordinator_.live()));
  } catch (...) {
    callback_error_ = std::current_exception();
  }
  if (complete_ || callback_error_) step_done_.notify_one();
}

void BaseStationNode::record(const std::vector<cas_dds::RestartSeen>& restarts, const std::vector<std::string>& notes) {
  for (const auto& r : restarts) node_.restarts[r.node].push_back(r.step);
  for (const auto& line : notes) spdlog::info("{}", line);
}

void BaseStationNode::mark_lost(const std::vector<cas_dds::StepCoordinator::Loss>& lost) {
  for (const auto& l : lost) {
    bs_.mark_lost(l.robot);
    spdlog::warn("robot {} lost at step {} ({}); its last kept map stays in the fusion", l.robot, bs_.open_step(),
                 l.why);
  }
  on_complete(intake_.check(coordinator_.live()));  // the robots still waited for may all be gone
}

int BaseStationNode::await_step(std::uint32_t k, ResultsWriter& writer, std::unique_lock<std::mutex>& lock) {
  while (!complete_) {
    if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
    presence_.throw_if_duplicate();
    step_done_.wait_for(lock, std::chrono::milliseconds(50), [&] { return complete_ || callback_error_; });
    if (callback_error_) std::rethrow_exception(callback_error_);
    if (complete_) break;
    const cas_dds::PeerTable peers = presence_.table();
    const auto gone = coordinator_.losses(peers);
    if (gone.abort) {
      spdlog::error("the channel emulator was lost at step {} ({})", k, *gone.abort);
      writer.write_summary(s_, bs_, seconds_since(t0_),
                           node_summary_extra(s_, bs_, checkpoints_, node_.restarts, record_, false,
                                                   R"({"aborted": "channel emulator lost"})"));
      return cas_dds::kExitFailure;
    }
    mark_lost(gone.lost);
    if (complete_) break;
    std::vector<std::uint32_t> missing;
    for (auto id : coordinator_.live())
      if (!bs_.ready_to_close({id})) missing.push_back(id);
    const auto wait = coordinator_.waiting(peers, missing);
    record(wait.restarts, wait.notes);
    if (wait.announce) announce(k, false);
    mark_lost(wait.lost);
  }
  return cas_dds::kExitOk;
}

int BaseStationNode::run_steps(ResultsWriter& writer, RunRecorder* recorder, bool after_last_step) {
  std::unique_lock<std::mutex> lock(mutex_);
  coordinator_.start(presence_.table());
  if (!after_last_step) {
    open(bs_.open_step());
    step_start_ = Clock::now();
    on_complete(intake_.open(coordinator_.live()));
  }
  for (std::uint32_t k = bs_.open_step(); k <= steps_; ++k) {
    cas_dds::note_progress();  // steps that close at once never poll interrupted()
    if (const int rc = await_step(k, writer, lock); rc != cas_dds::kExitOk) return rc;
    // Every outcome is in and step k + 1 announced: fuse step k and write it.
    const StepStatus st = bs_.close_step();
    writer.write_step(st, bs_.last_rows());
    if (recorder) recorder->record_step(st, bs_, /*flush=*/true);  // before the checkpoint that follows
    cas_dds::trace::mark("written", k, 0);
    checkpoints_.crash_point("step", k);  // test hook: step k in the files, not in a checkpoint
    if (checkpoints_.enabled()) {
      // Before step k + 1 can complete: the peers are never more than one
      // step ahead of the last checkpoint (robots keep their last two maps).
      node_.reported = reported_;
      node_.lost_ids = coordinator_.lost();
      node_.files = writer.position();
      checkpoints_.save(k, encode_base_station_checkpoint(node_, bs_));
    }
    if (k < steps_) {
      complete_ = false;
      on_complete(intake_.open(coordinator_.live()));
    }
    lock.unlock();
    links_.publish(st);
    pacer_.wait(k);  // --pace: the next step closes no sooner than its time
    lock.lock();
  }
  return cas_dds::kExitOk;
}

}  // namespace cas
