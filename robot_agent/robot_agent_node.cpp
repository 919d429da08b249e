// robot_agent: one robot as its own process, a thin Fast DDS node around
// RobotAgent.
//   robot_agent --scenario FILE --id I [--domain N] [--seed N] [--set K=V]...
// The node is an adapter: RobotAgent is the robot (planning, sensing, its
// map), StepDriver (cas_dds/step_driver.hpp) the lockstep's policy (which
// step to act, when to publish maps again, when to give up), and this file
// moves samples and actions between them and Fast DDS. Protocol:
// docs/distributed.md; checkpoints (--checkpoint-dir, --resume): docs/faults.md.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <functional>
#include <mutex>
#include <optional>
#include <thread>

#include "cas/checkpoint.hpp"
#include "cas/run_id.hpp"
#include "cas_dds/checkpointer.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/node_main.hpp"
#include "cas_dds/presence.hpp"
#include "cas_dds/run_end.hpp"
#include "cas_dds/step_driver.hpp"
#include "cas_dds/trace.hpp"
#include "cas_dds/types.hpp"
#include "node_links.hpp"

namespace {

using cas_dds::PeerId;

int run(const cas_dds::NodeOptions& opt, std::uint32_t id, double step_timeout_s, const std::string& scheduling) {
  // Before any thread exists: Fast DDS's and Presence's threads inherit it.
  if (scheduling == "batch") cas_dds::use_batch_scheduling();
  const cas::Scenario s = opt.load();
  cas::RobotAgent agent(s, id);
  // Checkpoints: the reports this robot was given (a journal), written after
  // each step before its map goes out; a resumed robot replays them.
  cas_dds::Checkpointer checkpoints(opt, "robot_" + std::to_string(id), cas::run_id(s));
  const std::optional<cas::Checkpoint> restored = checkpoints.load();
  const bool ended_before = restored && cas_dds::Checkpointer::is_finished_record(*restored, s.steps);
  const std::vector<cas::LinkReport> journal = restored && !ended_before
                                                   ? cas::decode_journal(restored->payload, checkpoints.path().string())
                                                   : std::vector<cas::LinkReport>{};
  const int domain = opt.resolved_domain();
  cas_dds::Participant p = opt.participant("robot_" + std::to_string(id), s);
  const PeerId base{"base", 0}, emulator{"emulator", 0};
  cas_dds::Presence presence(p, {"robot", id}, {base, emulator}, opt.presence_options(s));

  // One inbox for everything. Each callback queues its sample and then pumps
  // the robot on its own (Fast DDS) thread, so a step command is acted on
  // without a hand-over to another thread; the main thread pumps too, for
  // timeouts. `mutex` makes the robot single-threaded. Liveliness does not
  // depend on this: Presence asserts it from a thread of its own.
  cas_dds::Inbox<cas::RobotEvent> inbox;
  std::mutex mutex;  // declared before the readers, so it outlives every callback
  std::atomic<int> outcome{-1};  // -1 while running, else the exit code
  std::function<void()> pump_fn;
  std::atomic<bool> pump_enabled{false};
  cas::RobotLinks links(p, s, id, [&](cas::RobotEvent ev, bool pump) {
    inbox.push(std::move(ev));
    if (pump && pump_enabled.load(std::memory_order_acquire)) pump_fn();
  });
  p.enable();
  presence.start();
  if (ended_before) {  // restarted after it had ended the run: nothing to do but say goodbye
    cas_dds::say_goodbye_again(presence, base);
    spdlog::info("robot {}: the run is over (this robot ended it after step {}): nothing to do", id, s.steps);
    return cas_dds::kExitOk;
  }
  spdlog::info("robot {} on domain {}: waiting for the channel survey and the base station", id, domain);
  cas_dds::RateLimitedLog junk;
  cas::RobotIntake intake(agent, s, [&](const std::string& why) { junk.warn(why); });
  // The final command may come first: a robot restarted after its last step,
  // when the emulator has ended the run and is gone (the base station sends
  // the final command again to peers that have not said goodbye).
  if (auto rc = cas_dds::await_ready(
          presence, opt.discovery_timeout_s,
      [&] {
        std::lock_guard<std::mutex> lock(mutex);
        intake.dispatch(inbox.drain(std::chrono::milliseconds(0)));
        return agent.has_survey() || intake.run_ended();
      },
      [&] {
        return fmt::format("the channel survey: is channel_emulator running on domain {} with the same scenario "
                           "and seed? (channel_emulator: {})",
                           domain, cas_dds::to_string(presence.state(emulator)));
      }))
    return *rc;
  const bool ended_early = !agent.has_survey();
  if (!ended_early)
    if (auto rc = cas_dds::await_ready(
            presence, opt.discovery_timeout_s,
            [&] { return links.missing().empty(); }, [&] { return links.missing(); }))
      return *rc;
  const std::uint32_t last_step = restored ? restored->step : 0;
  // With checkpoints: the last maps, for a step announced again.
  cas::RecentMaps recent = restored && !ended_early ? cas::replay(agent, last_step, journal) : cas::RecentMaps{};
  presence.ensure_unique(cas_dds::kDuplicateWindow);
  presence.set_ready();

  cas_dds::StepDriver driver({id, opt.resumable(), opt.resume, step_timeout_s, opt.discovery_timeout_s, opt.peer_grace_s},
                             cas_dds::SteadyClock::instance(), last_step, restored && restored->step > 0);
  std::string failure;  // why outcome is a failure (logged once)
  auto act = [&](std::uint32_t step) {
    cas_dds::trace::mark("act0", step, id);
    const cas::DecisionMap m = agent.act(step);
    cas_dds::trace::mark("acted", step, id);
    cas_dds::note_progress();  // a step computed on a callback thread is progress too
    // Saved before the map goes out: a robot restarted from it has done this
    // step, and sends the map again when asked. Encoded only when
    // checkpointing is on: the journal grows with the run.
    if (checkpoints.enabled()) checkpoints.save(step, cas::encode_journal(agent.journal()));
    checkpoints.crash_point("step", step);  // test hook: step done and checkpointed, its map not sent
    if (opt.resumable()) recent.push(m);
    links.publish(m);
    cas_dds::trace::mark("map_tx", step, id);
  };
  auto pump = [&] {  // applies what arrived and acts every step that can run now
    std::lock_guard<std::mutex> lock(mutex);
    if (outcome >= 0) return;
    try {
      intake.dispatch(inbox.drain(std::chrono::milliseconds(0)));
      for (auto step : driver.receive(intake.take_commands()))
        for (const auto* m : recent.for_step(step)) {
          links.publish(*m);
          spdlog::info("robot {}: step {} re-announced: map of step {} published again", id, step, m->step);
        }
      bool continued = cas_dds::take_continued();
      for (;;) {
        const auto gap = std::max(presence.longest_assert_gap(), presence.since_last_assert());
        const auto a = driver.next(gap, continued,
                                   [&](const cas::StepCommand& c) { return agent.has_reports(c.step - 1, c.reported_robots); });
        continued = false;
        if (!a.warning.empty()) spdlog::warn("{}", a.warning);
        if (a.kind == cas_dds::StepDriver::Action::act) {
          act(a.step);
          driver.acted(a.step);
          continue;
        }
        if (a.kind != cas_dds::StepDriver::Action::idle) failure = a.message, outcome = a.exit_code();
        return;
      }
    } catch (const std::exception& e) {
      failure = e.what();
      outcome = cas_dds::kExitFailure;
    }
  };
  pump_fn = pump;
  pump_enabled.store(true, std::memory_order_release);
  while (outcome < 0) {
    pump();
    if (outcome >= 0) break;
    if (cas_dds::interrupted()) {
      outcome = cas_dds::kExitInterrupted;
      break;
    }
    presence.throw_if_duplicate();
    std::optional<std::string> why;
    {
      std::lock_guard<std::mutex> lock(mutex);
      why = driver.watch(presence.view(base));
    }
    if (why) failure = *why, outcome = cas_dds::kExitFailure;
    else std::this_thread::sleep_for(cas_dds::kPollPeriod);
  }
  // From here on a callback's pump returns at once (outcome is set); taking
  // the lock waits for one in flight.
  pump_enabled.store(false);
  std::lock_guard<std::mutex> lock(mutex);
  if (outcome == cas_dds::kExitOk) {
    cas_dds::say_goodbye(checkpoints, presence, s.steps, fmt::format("robot {}", id));
    spdlog::info("robot {}: run finished after step {} ({} decode failures)", id, driver.last_step(),
                 cas_dds::decode_failures());
    if (checkpoints.enabled())
      spdlog::info("robot {}: a checkpoint took {:.2f} ms (median), {:.2f} ms at most", id,
                   1e3 * checkpoints.median_save_seconds(), 1e3 * checkpoints.max_save_seconds());
    return cas_dds::exit_code_after_losses();
  } else if (outcome != cas_dds::kExitInterrupted) {
    spdlog::error("{}", failure);
  }
  return outcome;
}

}  // namespace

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
      [&] { return run(opt, id, step_timeout_s, scheduling); });
}
