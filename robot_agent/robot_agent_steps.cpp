#include <spdlog/spdlog.h>

#include <algorithm>

#include "cas_dds/trace.hpp"
#include "robot_agent_node.hpp"

namespace cas {

void RobotNode::act(std::uint32_t step) {
  cas_dds::trace::mark("act0", step, id_);
  const DecisionMap m = agent_.act(step);
  cas_dds::trace::mark("acted", step, id_);
  cas_dds::note_progress();  // a step computed on a callback thread is progress too
  // Saved before the map goes out: a robot restarted from it has done this
  // step, and sends the map again when asked. Encoded only when
  // checkpointing is on: the journal grows with the run.
  if (checkpoints_.enabled()) checkpoints_.save(step, encode_journal(agent_.journal()));
  checkpoints_.crash_point("step", step);  // test hook: step done and checkpointed, its map not sent
  if (opt_.resumable()) recent_.push(m);
  links_.publish(m);
  cas_dds::trace::mark("map_tx", step, id_);
}

void RobotNode::pump() {
  std::lock_guard<std::mutex> lock(mutex_);
  if (outcome_ >= 0 || !driver_) return;
  try {
    intake_.dispatch(inbox_.drain(std::chrono::milliseconds(0)));
    for (auto step : driver_->receive(intake_.take_commands()))
      for (const auto* m : recent_.for_step(step)) {
        links_.publish(*m);
        spdlog::info("robot {}: step {} re-announced: map of step {} published again", id_, step, m->step);
      }
    bool continued = cas_dds::take_continued();
    for (;;) {
      const auto gap = std::max(presence_.longest_assert_gap(), presence_.since_last_assert());
      const auto a = driver_->next(
          gap, continued, [&](const StepCommand& c) { return agent_.has_reports(c.step - 1, c.reported_robots); });
      continued = false;
      if (!a.warning.empty()) spdlog::warn("{}", a.warning);
      if (a.kind == cas_dds::StepDriver::Action::act) {
        act(a.step);
        driver_->acted(a.step);
        continue;
      }
      if (a.kind != cas_dds::StepDriver::Action::idle) failure_ = a.message, outcome_ = a.exit_code();
      return;
    }
  } catch (const std::exception& e) {
    failure_ = e.what();
    outcome_ = cas_dds::kExitFailure;
  }
}

}  // namespace cas
