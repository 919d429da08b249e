// robot_agent: one robot as its own process, a thin Fast DDS node around
// RobotAgent.
//   robot_agent --scenario FILE --id I [--domain N] [--seed N] [--set K=V]...
// The node is an adapter: RobotAgent is the robot (planning, sensing, its
// map), StepDriver (cas_dds/step_driver.hpp) the lockstep's policy (which
// step to act, when to publish maps again, when to give up), and RobotNode
// (robot_agent_node.hpp) moves samples and actions between them and Fast
// DDS. Protocol:
// docs/distributed.md; checkpoints (--checkpoint-dir, --resume): docs/faults.md.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <mutex>
#include <optional>
#include <thread>

#include "cas/run_id.hpp"
#include "cas_dds/node_main.hpp"
#include "cas_dds/trace.hpp"
#include "cas_dds/run_end.hpp"
#include "cas_dds/types.hpp"
#include "robot_agent_node.hpp"

namespace cas {

RobotNode::RobotNode(const cas_dds::NodeOptions& opt, std::uint32_t id, double step_timeout_s)
    : opt_(opt),
      id_(id),
      step_timeout_s_(step_timeout_s),
      s_(opt.load()),
      agent_(s_, id),
      checkpoints_(opt, "robot_" + std::to_string(id), run_id(s_)),
      restored_(checkpoints_.load()),
      ended_before_(restored_ && cas_dds::Checkpointer::is_finished_record(*restored_, s_.steps)),
      journal_(restored_ && !ended_before_ ? decode_journal(restored_->payload, checkpoints_.path().string())
                                           : std::vector<LinkReport>{}),
      domain_(opt.resolved_domain()),
      p_(opt.participant("robot_" + std::to_string(id), s_)),
      presence_(p_, {"robot", id}, {base_, emulator_}, opt.presence_options(s_)),
      intake_(agent_, s_, [this](const std::string& why) { junk_.warn(why); }),
      links_(p_, s_, id, [this](RobotEvent ev, bool pump_now) {
        inbox_.push(std::move(ev));
        if (pump_now && pump_enabled_.load(std::memory_order_acquire)) pump();
      }) {}

int RobotNode::run() {
  cas_dds::trace::mark("up_enabled", 0, id_);  // start-up milestones (CAS_DDS_TRACE)
  p_.enable();
  presence_.start();
  if (ended_before_) {  // restarted after it had ended the run: nothing to do but say goodbye
    cas_dds::say_goodbye_again(presence_, base_);
    spdlog::info("robot {}: the run is over (this robot ended it after step {}): nothing to do", id_, s_.steps);
    return cas_dds::kExitOk;
  }
  spdlog::info("robot {} on domain {}: waiting for the channel survey and the base station", id_, domain_);
  if (auto rc = await_start()) return *rc;
  const std::uint32_t last_step = restored_ ? restored_->step : 0;
  if (restored_ && agent_.has_survey())
    recent_ = replay(agent_, last_step, journal_);
  cas_dds::trace::mark("up_found", 0, id_);
  presence_.ensure_unique(cas_dds::kDuplicateWindow);
  presence_.set_ready();
  cas_dds::trace::mark("up_ready", 0, id_);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    driver_.emplace(cas_dds::StepDriver::Options{id_, opt_.resumable(), opt_.resume, step_timeout_s_,
                                                 opt_.discovery_timeout_s, opt_.peer_grace_s},
                    cas_dds::SteadyClock::instance(), last_step, restored_ && restored_->step > 0);
  }
  pump_enabled_.store(true, std::memory_order_release);
  while (outcome_ < 0) {
    pump();
    if (outcome_ >= 0) break;
    if (cas_dds::interrupted()) {
      outcome_ = cas_dds::kExitInterrupted;
      break;
    }
    presence_.throw_if_duplicate();
    std::optional<std::string> why;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      why = driver_->watch(presence_.view(base_));
    }
    if (why) failure_ = *why, outcome_ = cas_dds::kExitFailure;
    else std::this_thread::sleep_for(cas_dds::kPollPeriod);
  }
  return finish();
}

std::optional<int> RobotNode::await_start() {
  // The final command may come first: a robot restarted after its last step,
  // when the emulator has ended the run and is gone (the base station sends
  // the final command again to peers that have not said goodbye).
  if (auto rc = cas_dds::await_ready(
          presence_, opt_.discovery_timeout_s,
          [&] {
            std::lock_guard<std::mutex> lock(mutex_);
            intake_.dispatch(inbox_.drain(std::chrono::milliseconds(0)));
            return agent_.has_survey() || intake_.run_ended();
          },
          [&] {
            return fmt::format("the channel survey: is channel_emulator running on domain {} with the same scenario "
                               "and seed? (channel_emulator: {})",
                               domain_, cas_dds::to_string(presence_.state(emulator_)));
          }))
    return rc;
  cas_dds::trace::mark("up_survey", 0, id_);
  if (!agent_.has_survey()) return std::nullopt;  // the run ended: the final command waits
  return cas_dds::await_ready(
      presence_, opt_.discovery_timeout_s, [&] { return links_.missing().empty(); }, [&] { return links_.missing(); });
}

int RobotNode::finish() {
  // From here on a callback's pump returns at once (outcome_ is set); taking
  // the lock waits for one in flight.
  pump_enabled_.store(false);
  std::lock_guard<std::mutex> lock(mutex_);
  if (outcome_ == cas_dds::kExitOk) {
    cas_dds::say_goodbye(checkpoints_, presence_, s_.steps, fmt::format("robot {}", id_));
    spdlog::info("robot {}: run finished after step {} ({} decode failures)", id_, driver_->last_step(),
                 cas_dds::decode_failures());
    if (checkpoints_.enabled())
      spdlog::info("robot {}: a checkpoint took {:.2f} ms (median), {:.2f} ms at most", id_,
                   1e3 * checkpoints_.median_save_seconds(), 1e3 * checkpoints_.max_save_seconds());
    return cas_dds::exit_code_after_losses();
  }
  if (outcome_ != cas_dds::kExitInterrupted) spdlog::error("{}", failure_);
  return outcome_;
}

}  // namespace cas

int main(int argc, char** argv) {
  CLI::App app{"robot_agent: one robot of the surveillance team, as a Fast DDS node"};
  cas_dds::NodeOptions opt;
  opt.add_to(app);
  std::uint32_t id = 0;
  double step_timeout_s = 30.0;
  app.add_option("--id", id, "robot index in the scenario's robots list")->required();
  app.add_option("--step-timeout", step_timeout_s, "seconds to wait for a step's link reports")
      ->check(CLI::PositiveNumber);
  std::string scheduling = "batch";
  app.add_option("--scheduling", scheduling,
                 "Linux scheduling policy of this process: batch (SCHED_BATCH: a robot woken by a step command "
                 "does not preempt the base station's sending of it to the others) or normal")
      ->check(CLI::IsMember({"batch", "normal"}))
      ->capture_default_str();
  return cas_dds::node_main(
      app, argc, argv, opt, [&] { return std::string("robot_" + std::to_string(id)); },
      [&] {
        // Before any thread exists: Fast DDS's and Presence's threads inherit it.
        if (scheduling == "batch") cas_dds::use_batch_scheduling();
        // The node (its entities) goes after the guard is armed.
        return cas_dds::teardown_guarded(cas::RobotNode(opt, id, step_timeout_s).run());
      });
}
