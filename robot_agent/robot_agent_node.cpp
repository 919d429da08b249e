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
#include <variant>

#include "cas/checkpoint.hpp"
#include "cas/run_id.hpp"
#include "cas/validate.hpp"
#include "cas_dds/checkpointer.hpp"
#include "cas_dds/convert.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/node_main.hpp"
#include "cas_dds/presence.hpp"
#include "cas_dds/run_end.hpp"
#include "cas_dds/step_driver.hpp"
#include "cas_dds/trace.hpp"
#include "cas_dds/types.hpp"
#include "recent_maps.hpp"
#include "robot_agent.hpp"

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
  using Event = std::variant<cas::ChannelSurvey, cas::StepCommand, cas::LinkReport>;
  cas_dds::Inbox<Event> inbox;
  std::mutex mutex;  // declared before the readers, so it outlives every callback
  std::atomic<int> outcome{-1};  // -1 while running, else the exit code
  std::function<void()> pump_fn;
  std::atomic<bool> pump_enabled{false};
  auto pump_from_callback = [&] {
    if (pump_enabled.load(std::memory_order_acquire)) pump_fn();
  };
  cas_dds::Reader<cas_idl::ChannelSurvey> survey_reader(
      p, cas_dds::topics::kChannelSurvey, [&](const cas_idl::ChannelSurvey& w) { inbox.push(cas_dds::from_wire(w)); });
  cas_dds::Reader<cas_idl::StepCommand> command_reader(p, cas_dds::topics::kStepCommand, [&](const cas_idl::StepCommand& w) {
    cas_dds::trace::mark("cmd_rx", w.step(), id);
    inbox.push(cas_dds::from_wire(w));
    pump_from_callback();
  });
  // Every robot's reports when measurements are shared, else only its own.
  const std::string report_topic = s.assessment.share_measurements ? std::string(cas_dds::topics::kLinkReport.name)
                                                                   : cas_dds::topics::own_link_report_topic(id);
  cas_dds::Reader<cas_idl::LinkReport> report_reader(p, report_topic, cas_dds::topics::kLinkReport.profile,
                                                     [&](const cas_idl::LinkReport& w) {
                                                       cas_dds::trace::mark("rep_rx", w.step(), id);
                                                       inbox.push(cas_dds::from_wire(w));
                                                       pump_from_callback();
                                                     });
  cas_dds::Writer<cas_idl::DecisionMap> map_writer(p, cas_dds::topics::decision_map_topic(id),
                                                   cas_dds::topics::kDecisionMap.profile);
  p.enable();
  presence.start();
  if (ended_before) {  // restarted after it had ended the run: nothing to do but say goodbye
    cas_dds::say_goodbye_again(presence, base);
    spdlog::info("robot {}: the run is over (this robot ended it after step {}): nothing to do", id, s.steps);
    return cas_dds::kExitOk;
  }
  spdlog::info("robot {} on domain {}: waiting for the channel survey and the base station", id, domain);
  std::vector<cas::StepCommand> arrived;  // valid commands not handed to the driver yet
  cas_dds::RateLimitedLog junk;
  const cas::MessageBounds bounds = cas::MessageBounds::of(s);
  auto dispatch = [&](std::vector<Event> events) {  // the role logic validates what it is given
    for (auto& ev : events) {
      if (auto* c = std::get_if<cas::StepCommand>(&ev)) {
        try {
          cas::validate(*c, bounds);
          arrived.push_back(std::move(*c));
        } catch (const cas::InvalidMessage& e) {
          junk.warn(std::string("dropped a malformed step command: ") + e.what());
        }
      } else if (auto* v = std::get_if<cas::ChannelSurvey>(&ev); v && !agent.on_survey(*v)) {
        junk.warn("dropped a malformed channel survey: " + agent.last_rejection());
      } else if (auto* r = std::get_if<cas::LinkReport>(&ev); r && !agent.on_link_report(*r)) {
        junk.warn("dropped a malformed link report: " + agent.last_rejection());
      }
    }
  };
  // The final command may come first: a robot restarted after its last step,
  // when the emulator has ended the run and is gone (the base station sends
  // the final command again to peers that have not said goodbye).
  auto run_ended = [&] {
    return std::any_of(arrived.begin(), arrived.end(), [](const cas::StepCommand& c) { return c.final; });
  };
  if (auto rc = cas_dds::await_ready(
          presence, opt.discovery_timeout_s,
      [&] {
        std::lock_guard<std::mutex> lock(mutex);
        dispatch(inbox.drain(std::chrono::milliseconds(0)));
        return agent.has_survey() || run_ended();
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
            [&] { return map_writer.matched() >= 1 && command_reader.matched() >= 1 && report_reader.matched() >= 1; },
            [&] {
              return std::string(command_reader.matched() ? "" : "base_station (step commands); ") +
                     (map_writer.matched() && report_reader.matched() ? "" : "channel_emulator (maps, reports)");
            }))
      return *rc;
  cas::RecentMaps recent;  // with checkpoints: for a step announced again
  const std::uint32_t last_step = restored ? restored->step : 0;
  if (restored && !ended_early) {
    const auto t_replay = std::chrono::steady_clock::now();
    for (auto& m : agent.replay(restored->step, journal)) recent.push(std::move(m));
    spdlog::info("robot {}: replayed {} steps from the checkpoint in {:.3f} s", id, last_step,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t_replay).count());
  }
  presence.ensure_unique(cas_dds::kDuplicateWindow);
  presence.set_ready();

  cas_dds::StepDriver driver({id, opt.resumable(), opt.resume, step_timeout_s, opt.discovery_timeout_s, opt.peer_grace_s},
                             cas_dds::SteadyClock::instance(), last_step, restored && restored->step > 0);
  std::string failure;  // why outcome is a failure (logged once)
  auto publish = [&](const cas::DecisionMap& m) {
    if (!map_writer.write(cas_dds::to_wire(m)))
      throw std::runtime_error(fmt::format("could not publish the map of step {}", m.step));
  };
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
    publish(m);
    cas_dds::trace::mark("map_tx", step, id);
  };
  auto pump = [&] {  // applies what arrived and acts every step that can run now
    std::lock_guard<std::mutex> lock(mutex);
    if (outcome >= 0) return;
    try {
      dispatch(inbox.drain(std::chrono::milliseconds(0)));
      for (auto step : driver.receive(std::move(arrived)))
        for (const auto* m : recent.for_step(step)) {
          publish(*m);
          spdlog::info("robot {}: step {} re-announced: map of step {} published again", id, step, m->step);
        }
      arrived.clear();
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
        if (a.kind == cas_dds::StepDriver::Action::finish) outcome = cas_dds::kExitOk;
        if (a.kind == cas_dds::StepDriver::Action::fail) failure = a.message, outcome = cas_dds::kExitFailure;
        if (a.kind == cas_dds::StepDriver::Action::duplicate) failure = a.message, outcome = cas_dds::kExitDuplicate;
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
    if (cas_dds::middleware_losses() > 0) {
      spdlog::error("Fast DDS refused or lost {} sample(s) during the run", cas_dds::middleware_losses());
      return cas_dds::kExitFailure;
    }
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
