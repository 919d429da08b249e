// robot_agent: one robot as its own process, a thin Fast DDS node around
// RobotAgent.
//   robot_agent --scenario FILE --id I [--domain N] [--seed N] [--set K=V]...
// Protocol (README, "Lockstep protocol"): wait for the channel survey and for
// the base station; announce readiness; on each StepCommand k apply the link
// reports of step k - 1 (its own, and those listed in the command when
// measurements are shared), plan, move, sense and publish the decision map.
// With --checkpoint-dir it saves its journal after every step and sends a
// re-announced step's maps again; with --resume it replays its checkpoint
// first (README, "Faults").
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <optional>
#include <variant>

#include "cas/checkpoint.hpp"
#include "cas/run_id.hpp"
#include "cas_dds/checkpointer.hpp"
#include "cas_dds/convert.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/node_main.hpp"
#include "cas_dds/presence.hpp"
#include "cas_dds/trace.hpp"
#include "cas_dds/types.hpp"
#include "cas/validate.hpp"
#include "robot_agent.hpp"

namespace {

using cas_dds::PeerId;
using State = cas_dds::Presence::State;
using Clock = std::chrono::steady_clock;

int run(const cas_dds::NodeOptions& opt, std::uint32_t id, double step_timeout_s, const std::string& scheduling) {
  // Before any thread exists: Fast DDS's and Presence's threads inherit it.
  if (scheduling == "batch") cas_dds::use_batch_scheduling();
  const cas::Scenario s = opt.load();
  cas::RobotAgent agent(s, id);
  // Checkpoints: the reports this robot was given (a journal), written after
  // each step before its map goes out; a resumed robot replays them.
  cas_dds::Checkpointer checkpoints(opt, "robot_" + std::to_string(id), cas::run_id(s));
  const std::optional<cas::Checkpoint> restored = checkpoints.load();
  // Restarted after it had ended the run: nothing to do but say goodbye.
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
  using Event = std::variant<cas::ChannelSurvey, cas::StepCommand, cas::LinkReport>;
  cas_dds::Inbox<Event> inbox;
  // Declared before the readers, so they outlive every callback.
  std::mutex mutex;
  std::atomic<int> outcome{-1};  // -1 while running, else the exit code
  std::function<void()> pump_fn;
  std::atomic<bool> pump_enabled{false};
  auto pump_from_callback = [&] {
    if (pump_enabled.load(std::memory_order_acquire)) pump_fn();
  };
  cas_dds::Reader<cas_idl::ChannelSurvey> survey_reader(
      p, cas_dds::topics::kChannelSurvey, [&](const cas_idl::ChannelSurvey& w) { inbox.push(cas_dds::from_wire(w)); });
  cas_dds::Reader<cas_idl::StepCommand> command_reader(
      p, cas_dds::topics::kStepCommand, [&](const cas_idl::StepCommand& w) {
        cas_dds::trace::mark("cmd_rx", w.step(), id);
        inbox.push(cas_dds::from_wire(w));
        pump_from_callback();
      });
  // Every robot's reports when measurements are shared, else only its own.
  const std::string report_topic = s.assessment.share_measurements ? std::string(cas_dds::topics::kLinkReport.name)
                                                                   : cas_dds::topics::own_link_report_topic(id);
  cas_dds::Reader<cas_idl::LinkReport> report_reader(
      p, report_topic, cas_dds::topics::kLinkReport.profile,
      [&](const cas_idl::LinkReport& w) {
        cas_dds::trace::mark("rep_rx", w.step(), id);
        inbox.push(cas_dds::from_wire(w));
        pump_from_callback();
      });
  cas_dds::Writer<cas_idl::DecisionMap> map_writer(p, cas_dds::topics::decision_map_topic(id),
                                                   cas_dds::topics::kDecisionMap.profile);

  p.enable();
  presence.start();
  if (ended_before) {
    cas_dds::say_goodbye_again(presence, base);
    spdlog::info("robot {}: the run is over (this robot ended it after step {}): nothing to do", id, s.steps);
    return cas_dds::kExitOk;
  }
  spdlog::info("robot {} on domain {}: waiting for the channel survey and the base station", id, domain);
  const auto discovery = cas_dds::seconds_ms(opt.discovery_timeout_s);
  std::deque<cas::StepCommand> pending;
  std::vector<cas::StepCommand> arrived;  // valid commands not yet looked at
  cas_dds::RateLimitedLog junk;
  const cas::MessageBounds bounds = cas::MessageBounds::of(s);
  auto dispatch = [&](std::vector<Event> events) {
    for (auto& ev : events) {
      if (auto* c = std::get_if<cas::StepCommand>(&ev)) {
        try {
          cas::validate(*c, bounds);
          arrived.push_back(std::move(*c));
        } catch (const cas::InvalidMessage& e) {
          junk.warn(std::string("dropped a malformed step command: ") + e.what());
        }
        continue;
      }
      // The role logic validates what it is given: a junk sample is
      // dropped and counted there, and logged here at a bounded rate.
      const bool is_survey = std::holds_alternative<cas::ChannelSurvey>(ev);
      const bool ok = is_survey ? agent.on_survey(std::get<cas::ChannelSurvey>(ev))
                                : agent.on_link_report(std::get<cas::LinkReport>(ev));
      if (!ok)
        junk.warn(fmt::format("dropped a malformed {}: {}", is_survey ? "channel survey" : "link report",
                              agent.last_rejection()));
    }
  };
  // The final command may come first: a robot restarted after it had done
  // its last step, when the emulator has ended the run and is gone (the base
  // station sends the final command again to peers that have not said goodbye).
  auto run_ended = [&] {
    return std::any_of(arrived.begin(), arrived.end(), [](const cas::StepCommand& c) { return c.final; });
  };
  const bool have_survey = cas_dds::wait_until(
      [&] {
        presence.throw_if_duplicate();
        std::lock_guard<std::mutex> lock(mutex);
        dispatch(inbox.drain(std::chrono::milliseconds(0)));
        return agent.has_survey() || run_ended();
      },
      discovery);
  const bool ended_early = have_survey && !agent.has_survey();
  if (!have_survey) {
    if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
    spdlog::error("timed out after {} s waiting for the channel survey: is channel_emulator running on domain {} "
                  "with the same scenario and seed? (channel_emulator: {})",
                  opt.discovery_timeout_s, domain, cas_dds::to_string(presence.state(emulator)));
    return cas_dds::kExitFailure;
  }
  const bool matched = ended_early || cas_dds::wait_until(
      [&] {
        presence.throw_if_duplicate();
        return map_writer.matched() >= 1 && command_reader.matched() >= 1 && report_reader.matched() >= 1;
      },
      discovery);
  if (!matched) {
    if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
    spdlog::error("timed out after {} s waiting for: {}{}", opt.discovery_timeout_s,
                  command_reader.matched() ? "" : "base_station (step commands); ",
                  map_writer.matched() && report_reader.matched() ? "" : "channel_emulator (maps, reports)");
    return cas_dds::kExitFailure;
  }
  std::uint32_t last_step = 0;
  // The maps of the last two steps, for a step re-announced because a peer
  // restarted (a map sent to an emulator that died, or fused by a base
  // station that died before its checkpoint, must go out again).
  std::deque<cas::DecisionMap> recent;
  if (restored && !ended_early) {
    const auto t_replay = Clock::now();
    for (auto& m : agent.replay(restored->step, journal)) recent.push_back(std::move(m));
    last_step = restored->step;
    spdlog::info("robot {}: replayed {} steps from the checkpoint in {:.3f} s", id, last_step,
                 std::chrono::duration<double>(Clock::now() - t_replay).count());
  } else if (restored) {
    last_step = restored->step;  // the run ended before this robot could rejoin it: nothing to replay
  }
  presence.ensure_unique(cas_dds::kDuplicateWindow);
  presence.set_ready();

  const auto step_timeout = cas_dds::seconds_ms(step_timeout_s);
  // Since when the next step waits for its link reports (a zero epoch = not waiting).
  Clock::time_point blocked_since{};
  // When this robot last heard from the base station or finished a step:
  // the base station's silence is bounded by the discovery timeout before
  // step 1 and by the step timeout after.
  Clock::time_point last_progress = Clock::now();
  // A pause (SIGSTOP, or starvation) longer than the liveliness lease: peers
  // may have declared this robot lost, so it acts on nothing until it has
  // heard what the base station decided (see below).
  std::chrono::milliseconds gap_seen{0};
  Clock::time_point settle_until{};
  // The highest step announced to this process so far: a command at or
  // below it is a re-announcement. The first command after a resume counts
  // as one too (what this robot sent before it died may be lost).
  std::uint32_t highest_announced = restored && restored->step > 0 ? ~0u : 0;
  auto republish = [&](std::uint32_t step) {
    for (const auto& m : recent)
      if (m.step + 1 >= step && m.step <= step) {
        if (!map_writer.write(cas_dds::to_wire(m)))
          throw std::runtime_error(fmt::format("could not publish the map of step {} again", m.step));
        spdlog::info("robot {}: step {} re-announced: map of step {} published again", id, step, m.step);
      }
  };
  std::string failure;  // why outcome is a failure (logged once)
  auto fail = [&](std::string why) {
    failure = std::move(why);
    outcome = cas_dds::kExitFailure;
  };
  // Applies the queued events and acts on every step that can run now.
  auto pump = [&] {
    std::lock_guard<std::mutex> lock(mutex);
    if (outcome >= 0) return;
    try {
      dispatch(inbox.drain(std::chrono::milliseconds(0)));
      for (auto& cmd : arrived) {
        // A re-announced step (a peer restarted, or the base station waited
        // long): send its maps again; the base station ignores copies.
        if (opt.resumable() && !cmd.final && (highest_announced == ~0u || cmd.step <= highest_announced) &&
            cmd.step <= last_step + 1)
          republish(cmd.step);
        if (!cmd.final)
          highest_announced = highest_announced == ~0u ? cmd.step : std::max(highest_announced, cmd.step);
        pending.push_back(std::move(cmd));
      }
      arrived.clear();
      if (!pending.empty()) last_progress = Clock::now();
      // Declared lost by the base station (any command may say so): stop
      // before publishing anything stale.
      for (const auto& cmd : pending)
        if (std::find(cmd.lost_robots.begin(), cmd.lost_robots.end(), id) != cmd.lost_robots.end())
          return fail(fmt::format("the base station declared robot {} lost (step {}, this robot at step {}): "
                                  "it was paused or cut off for longer than the peers' grace time; exiting "
                                  "without publishing",
                                  id, cmd.step, last_step));
      // Stopped and continued (SIGCONT), or starved for longer than the 1 s
      // liveliness lease (the asserter thread fell behind): the commands
      // sent meanwhile, which may declare this robot lost, may still be on
      // their way (repaired after a heartbeat, every 100 ms). Wait for them
      // before acting on anything.
      const auto gap = std::max(presence.longest_assert_gap(), presence.since_last_assert());
      const bool continued = cas_dds::take_continued();
      if (continued || (gap > gap_seen && gap > std::chrono::milliseconds(1000))) {
        settle_until = Clock::now() + std::chrono::milliseconds(500);
        spdlog::warn("robot {} was {} ({} ms without asserting liveliness): waiting to hear from the base station",
                     id, continued ? "stopped and continued" : "starved", gap.count());
      }
      gap_seen = std::max(gap_seen, gap);
      if (Clock::now() < settle_until) return;
      while (!pending.empty()) {
        const cas::StepCommand& cmd = pending.front();
        if (cmd.final) {
          outcome = cas_dds::kExitOk;
          return;
        }
        if (cmd.step <= last_step) {  // a repeat
          pending.pop_front();
          continue;
        }
        // A robot that has done nothing yet and hears of a later step joined
        // a run in progress: the run already has this robot (another process
        // of the same run id and identity whose Hello has not reached us).
        if (last_step == 0 && cmd.step > 1 && !opt.resume)
          throw cas_dds::DuplicateIdentity(fmt::format(
              "duplicate identity: this run is already at step {}, so another process runs as robot {} in it", cmd.step,
              id));
        if (cmd.step != last_step + 1)
          return fail(fmt::format("step {} announced after step {}: steps were missed", cmd.step, last_step));
        // The reports of the previous step may trail the command (another topic).
        if (!agent.has_reports(cmd.step - 1, cmd.reported_robots)) {
          if (blocked_since.time_since_epoch().count() == 0) blocked_since = Clock::now();
          if (Clock::now() - blocked_since > step_timeout)
            return fail(fmt::format("timed out after {} s waiting for the link reports of step {}", step_timeout_s,
                                    cmd.step - 1));
          return;
        }
        cas_dds::trace::mark("act0", cmd.step, id);
        const cas::DecisionMap m = agent.act(cmd.step);
        cas_dds::trace::mark("acted", cmd.step, id);
        cas_dds::note_progress();  // a step computed on a callback thread is progress too
        // Saved before the map goes out: a robot restarted from it has
        // done this step, and sends the map again when asked.
        // Encoded only when checkpointing is on: the journal grows with the run.
        if (checkpoints.enabled()) checkpoints.save(cmd.step, cas::encode_journal(agent.journal()));
        // Test hook point "step:K": step K done and checkpointed, its map not sent.
        checkpoints.crash_point("step", cmd.step);
        if (opt.resumable()) {
          recent.push_back(m);
          if (recent.size() > 2) recent.pop_front();
        }
        if (!map_writer.write(cas_dds::to_wire(m)))
          return fail(fmt::format("could not publish the map of step {}", cmd.step));
        cas_dds::trace::mark("map_tx", cmd.step, id);
        spdlog::debug("step {}: at cell {}, map of {} runs", cmd.step, agent.position(), m.cells.size());
        last_step = cmd.step;
        pending.pop_front();
        blocked_since = {};
        last_progress = Clock::now();
      }
    } catch (const cas_dds::DuplicateIdentity& e) {
      fail(e.what());
      outcome = cas_dds::kExitDuplicate;
    } catch (const std::exception& e) {
      fail(e.what());
    }
  };
  pump_fn = pump;
  pump_enabled.store(true, std::memory_order_release);
  for (;;) {
    pump();
    if (outcome == cas_dds::kExitOk) {
      // Test hook point "final": the final command is in, nothing recorded.
      checkpoints.crash_point("final");
      // The record that this robot ended the run, then the goodbye the base
      // station waits for (Presence::set_finished).
      if (checkpoints.enabled()) checkpoints.save(static_cast<std::uint32_t>(s.steps + 1), std::string());
      checkpoints.crash_point("finished");
      if (!presence.set_finished(cas_dds::kGoodbyeTimeout))
        spdlog::warn("robot {}: the base station did not acknowledge this robot's goodbye within {} ms", id,
                     cas_dds::kGoodbyeTimeout.count());
      spdlog::info("robot {}: run finished after step {} ({} decode failures)", id, last_step,
                   cas_dds::decode_failures());
      if (checkpoints.enabled())
        spdlog::info("robot {}: a checkpoint took {:.2f} ms (median), {:.2f} ms at most", id,
                     1e3 * checkpoints.median_save_seconds(), 1e3 * checkpoints.max_save_seconds());
      break;
    }
    if (outcome >= 0) {
      spdlog::error("{}", failure);
      break;
    }
    if (cas_dds::interrupted()) {
      outcome = cas_dds::kExitInterrupted;
      break;
    }
    presence.throw_if_duplicate();
    std::string why;
    {
      std::lock_guard<std::mutex> lock(mutex);
      const State b = presence.state(base);
      const double silent_s = std::chrono::duration<double>(Clock::now() - last_progress).count();
      const double allowed_s = last_step == 0 ? opt.discovery_timeout_s : step_timeout_s;
      if (b == State::lost)
        why = fmt::format("the base station was lost after step {} (no liveliness for more than {} s)", last_step,
                          opt.peer_grace_s);
      else if (presence.incarnations(base) > 1 && !opt.resumable())
        why = fmt::format("the base station restarted after step {}; a restarted base station cannot resume", last_step);
      else if (silent_s > allowed_s)
        why = fmt::format("timed out after {} s waiting for step {} from the base station ({})", allowed_s,
                          last_step + 1, cas_dds::to_string(b));
    }
    if (!why.empty()) {
      spdlog::error("{}", why);
      outcome = cas_dds::kExitFailure;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  // From here on a callback's pump returns at once (outcome is set); taking
  // the lock waits for one in flight.
  pump_enabled.store(false);
  std::lock_guard<std::mutex> lock(mutex);
  if (outcome == cas_dds::kExitOk && cas_dds::middleware_losses() > 0) {
    spdlog::error("Fast DDS refused or lost {} sample(s) during the run", cas_dds::middleware_losses());
    return cas_dds::kExitFailure;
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
