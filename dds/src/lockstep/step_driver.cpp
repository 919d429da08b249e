#include "cas_dds/step_driver.hpp"

#include <fmt/format.h>

#include <algorithm>

namespace cas_dds {

StepDriver::StepDriver(Options options, const Clock& clock, std::uint32_t last_step, bool restored)
    : opt_(options),
      clock_(clock),
      last_step_(last_step),
      highest_announced_(restored && last_step > 0 ? ~0u : 0),
      last_progress_(clock.now()) {}

std::vector<std::uint32_t> StepDriver::receive(std::vector<cas::StepCommand> commands) {
  std::vector<std::uint32_t> again;
  for (auto& cmd : commands) {
    // A re-announced step (a peer restarted, or the base station waited
    // long): its maps go out again; the base station ignores copies.
    if (opt_.resumable && !cmd.final && (highest_announced_ == ~0u || cmd.step <= highest_announced_) &&
        cmd.step <= last_step_ + 1)
      again.push_back(cmd.step);
    if (!cmd.final)
      highest_announced_ = highest_announced_ == ~0u ? cmd.step : std::max(highest_announced_, cmd.step);
    pending_.push_back(std::move(cmd));
  }
  if (!pending_.empty()) last_progress_ = clock_.now();
  return again;
}

StepDriver::Action StepDriver::next(std::chrono::milliseconds assert_gap, bool continued,
                                    const std::function<bool(const cas::StepCommand&)>& reports_in) {
  Action a;
  // Declared lost by the base station (any command may say so): stop
  // before publishing anything stale.
  for (const auto& cmd : pending_)
    if (std::find(cmd.lost_robots.begin(), cmd.lost_robots.end(), opt_.robot) != cmd.lost_robots.end()) {
      a.kind = Action::fail;
      a.message = fmt::format(
          "the base station declared robot {} lost (step {}, this robot at step {}): it was paused or cut off for "
          "longer than the peers' grace time; exiting without publishing",
          opt_.robot, cmd.step, last_step_);
      return a;
    }
  const auto now = clock_.now();
  if (continued || (assert_gap > gap_seen_ && assert_gap > kLivelinessLease)) {
    settle_until_ = now + kPauseSettle;
    a.warning = fmt::format("robot {} was {} ({} ms without asserting liveliness): waiting to hear from the base station",
                            opt_.robot, continued ? "stopped and continued" : "starved", assert_gap.count());
  }
  gap_seen_ = std::max(gap_seen_, assert_gap);
  if (now < settle_until_) return a;
  while (!pending_.empty()) {
    const cas::StepCommand& cmd = pending_.front();
    if (cmd.final) {
      a.kind = Action::finish;
      return a;
    }
    if (cmd.step <= last_step_) {  // a repeat
      pending_.pop_front();
      continue;
    }
    // A robot that has done nothing yet and hears of a later step joined a
    // run in progress: the run already has this robot (another process of
    // the same run id and identity whose Hello has not reached us).
    if (last_step_ == 0 && cmd.step > 1 && !opt_.resume) {
      a.kind = Action::duplicate;
      a.message = fmt::format(
          "duplicate identity: this run is already at step {}, so another process runs as robot {} in it", cmd.step,
          opt_.robot);
      return a;
    }
    if (cmd.step != last_step_ + 1) {
      a.kind = Action::fail;
      a.message = fmt::format("step {} announced after step {}: steps were missed", cmd.step, last_step_);
      return a;
    }
    // The reports of the previous step may trail the command (another topic).
    if (!reports_in(cmd)) {
      if (blocked_since_.time_since_epoch().count() == 0) blocked_since_ = now;
      if (now - blocked_since_ > std::chrono::duration<double>(opt_.step_timeout_s)) {
        a.kind = Action::fail;
        a.message = fmt::format("timed out after {} s waiting for the link reports of step {}", opt_.step_timeout_s,
                                cmd.step - 1);
      }
      return a;
    }
    a.kind = Action::act;
    a.step = cmd.step;
    return a;
  }
  return a;
}

void StepDriver::acted(std::uint32_t step) {
  last_step_ = step;
  if (!pending_.empty() && pending_.front().step == step) pending_.pop_front();
  blocked_since_ = {};
  last_progress_ = clock_.now();
}

std::optional<std::string> StepDriver::watch(const PeerView& base) const {
  if (auto why = peer_gone(base, opt_.resumable, opt_.grace_s))
    return fmt::format("the base station is gone after step {} ({})", last_step_, *why);
  const double silent_s = std::chrono::duration<double>(clock_.now() - last_progress_).count();
  const double allowed_s = last_step_ == 0 ? opt_.discovery_timeout_s : opt_.step_timeout_s;
  if (silent_s > allowed_s)
    return fmt::format("timed out after {} s waiting for step {} from the base station ({})", allowed_s,
                       last_step_ + 1, to_string(base.state));
  return std::nullopt;
}

}  // namespace cas_dds
