// robot_agent: one robot as its own process, a thin Fast DDS node around
// RobotAgent.
//   robot_agent --scenario FILE --id I [--domain N] [--seed N] [--set K=V]...
// Protocol (README, "Lockstep protocol"): wait for the channel survey and for
// the base station; announce readiness; on each StepCommand k apply the link
// reports of step k - 1 (its own, and those listed in the command when
// measurements are shared), plan, move, sense and publish the decision map.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <deque>
#include <functional>
#include <mutex>
#include <thread>
#include <optional>
#include <variant>

#include "cas_dds/convert.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/node_main.hpp"
#include "cas_dds/presence.hpp"
#include "cas_dds/types.hpp"
#include "robot_agent.hpp"

namespace {

int run(const cas_dds::NodeOptions& opt, std::uint32_t id, double step_timeout_s) {
  const cas::Scenario s = opt.load();
  cas::RobotAgent agent(s, id);
  const int domain = opt.resolved_domain();
  cas_dds::Participant p = opt.participant("robot_" + std::to_string(id));
  cas_dds::Presence presence(p, "robot", id);
  presence.ensure_unique(std::chrono::milliseconds(500));

  // One inbox for everything. Each callback queues its sample and then pumps
  // the robot on its own (Fast DDS) thread, so a step command is acted on
  // without a hand-over to another thread; the main thread pumps too, for
  // timeouts. `mutex` makes the robot single-threaded.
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
        inbox.push(cas_dds::from_wire(w));
        pump_from_callback();
      });
  // Every robot's reports when measurements are shared, else only its own.
  const std::string report_topic = s.assessment.share_measurements ? std::string(cas_dds::topics::kLinkReport.name)
                                                                   : cas_dds::topics::own_link_report_topic(id);
  cas_dds::Reader<cas_idl::LinkReport> report_reader(
      p, report_topic, cas_dds::topics::kLinkReport.profile,
      [&](const cas_idl::LinkReport& w) {
        inbox.push(cas_dds::from_wire(w));
        pump_from_callback();
      });
  cas_dds::Writer<cas_idl::DecisionMap> map_writer(p, cas_dds::topics::kDecisionMap);

  spdlog::info("robot {} on domain {}: waiting for the channel survey and the base station", id, domain);
  const auto discovery = cas_dds::seconds_ms(opt.discovery_timeout_s);
  std::deque<cas::StepCommand> pending;
  auto dispatch = [&](std::vector<Event> events) {
    for (auto& ev : events) {
      if (auto* sv = std::get_if<cas::ChannelSurvey>(&ev)) {
        if (!agent.has_survey()) agent.on_survey(*sv);
      } else if (auto* c = std::get_if<cas::StepCommand>(&ev)) {
        pending.push_back(std::move(*c));
      } else {
        agent.on_link_report(std::get<cas::LinkReport>(ev));
      }
    }
  };
  const bool have_survey = cas_dds::wait_until(
      [&] {
        presence.throw_if_duplicate();
        std::lock_guard<std::mutex> lock(mutex);
        dispatch(inbox.drain(std::chrono::milliseconds(0)));
        return agent.has_survey();
      },
      discovery);
  if (!have_survey) {
    if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
    spdlog::error("no channel survey within {} s: is channel_emulator running on domain {}?", opt.discovery_timeout_s,
                  domain);
    return cas_dds::kExitFailure;
  }
  const bool matched = cas_dds::wait_until(
      [&] {
        presence.throw_if_duplicate();
        return map_writer.matched() >= 1 && command_reader.matched() >= 1 && report_reader.matched() >= 1;
      },
      discovery);
  if (!matched) {
    if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
    spdlog::error("within {} s: {}{}", opt.discovery_timeout_s,
                  command_reader.matched() ? "" : "no base_station (step commands); ",
                  map_writer.matched() && report_reader.matched() ? "" : "no channel_emulator (maps, reports)");
    return cas_dds::kExitFailure;
  }
  cas_dds::Presence ready(p, "robot_ready", id);

  std::uint32_t last_step = 0;
  const auto step_timeout = cas_dds::seconds_ms(step_timeout_s);
  // Since when the next step waits for its link reports (a zero epoch = not waiting).
  std::chrono::steady_clock::time_point blocked_since{};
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
        if (cmd.step != last_step + 1)
          return fail(fmt::format("step {} announced after step {}: steps were missed", cmd.step, last_step));
        // The reports of the previous step may trail the command (another topic).
        if (!agent.has_reports(cmd.step - 1, cmd.reported_robots)) {
          if (blocked_since.time_since_epoch().count() == 0) blocked_since = std::chrono::steady_clock::now();
          if (std::chrono::steady_clock::now() - blocked_since > step_timeout)
            return fail(fmt::format("no link report for step {} within {} s", cmd.step - 1, step_timeout_s));
          return;
        }
        const cas::DecisionMap m = agent.act(cmd.step);
        if (!map_writer.write(cas_dds::to_wire(m)))
          return fail(fmt::format("could not publish the map of step {}", cmd.step));
        spdlog::debug("step {}: at cell {}, map of {} runs", cmd.step, agent.position(), m.cells.size());
        last_step = cmd.step;
        pending.pop_front();
        blocked_since = {};
      }
    } catch (const std::exception& e) {
      fail(e.what());
    }
  };
  pump_fn = pump;
  pump_enabled.store(true, std::memory_order_release);
  for (;;) {
    pump();
    if (outcome == cas_dds::kExitOk) {
      spdlog::info("robot {}: run finished after step {}", id, last_step);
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
    bool base_lost = false;
    for (const auto& peer : presence.lost()) base_lost |= peer.role == "base";
    if (base_lost) {
      spdlog::error("the base station was lost at step {}", last_step);
      outcome = cas_dds::kExitFailure;
      break;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  // From here on a callback's pump returns at once (outcome is set); taking
  // the lock waits for one in flight.
  pump_enabled.store(false);
  std::lock_guard<std::mutex> lock(mutex);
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
  return cas_dds::node_main(
      app, argc, argv, opt, [&] { return std::string("robot_" + std::to_string(id)); }, [&] { return run(opt, id, step_timeout_s); });
}
