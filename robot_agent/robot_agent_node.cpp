// robot_agent: one robot as its own process, a thin Fast DDS node around
// RobotAgent.
//   robot_agent --scenario FILE --id I [--domain N] [--seed N] [--set K=V]...
// Protocol (README, "Lockstep protocol"): wait for the channel survey and for
// the base station; announce readiness; on each StepCommand k apply the link
// reports of step k - 1 (its own, and those listed in the command when
// measurements are shared), plan, move, sense and publish the decision map.
#include <spdlog/spdlog.h>

#include <deque>
#include <optional>
#include <variant>

#include "cas_dds/convert.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/node.hpp"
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

  // One inbox for everything, so that any arrival wakes the loop at once.
  using Event = std::variant<cas::ChannelSurvey, cas::StepCommand, cas::LinkReport>;
  cas_dds::Inbox<Event> inbox;
  cas_dds::Reader<cas_idl::ChannelSurvey> survey_reader(
      p, cas_dds::topics::kChannelSurvey, [&](const cas_idl::ChannelSurvey& w) { inbox.push(cas_dds::from_wire(w)); });
  cas_dds::Reader<cas_idl::StepCommand> command_reader(
      p, cas_dds::topics::kStepCommand, [&](const cas_idl::StepCommand& w) { inbox.push(cas_dds::from_wire(w)); });
  cas_dds::Reader<cas_idl::LinkReport> report_reader(
      p, cas_dds::topics::kLinkReport, [&](const cas_idl::LinkReport& w) { inbox.push(cas_dds::from_wire(w)); });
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
  for (;;) {
    if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
    for (const auto& peer : presence.lost())
      if (peer.role == "base") {
        spdlog::error("the base station was lost at step {}", last_step);
        return cas_dds::kExitFailure;
      }
    dispatch(inbox.drain(std::chrono::milliseconds(50)));
    presence.throw_if_duplicate();
    while (!pending.empty()) {
      const cas::StepCommand& cmd = pending.front();
      if (cmd.final) {
        spdlog::info("robot {}: run finished after step {}", id, last_step);
        return cas_dds::kExitOk;
      }
      if (cmd.step <= last_step) {  // a repeat
        pending.pop_front();
        continue;
      }
      if (cmd.step != last_step + 1) {
        spdlog::error("step {} announced after step {}: steps were missed", cmd.step, last_step);
        return cas_dds::kExitFailure;
      }
      // The reports of the previous step may trail the command (another topic).
      if (!agent.has_reports(cmd.step - 1, cmd.reported_robots)) {
        if (blocked_since.time_since_epoch().count() == 0) blocked_since = std::chrono::steady_clock::now();
        if (std::chrono::steady_clock::now() - blocked_since > step_timeout) {
          spdlog::error("no link report for step {} within {} s", cmd.step - 1, step_timeout_s);
          return cas_dds::kExitFailure;
        }
        break;
      }
      const cas::DecisionMap m = agent.act(cmd.step);
      if (!map_writer.write(cas_dds::to_wire(m))) {
        spdlog::error("could not publish the map of step {}", cmd.step);
        return cas_dds::kExitFailure;
      }
      spdlog::debug("step {}: at cell {}, map of {} runs", cmd.step, agent.position(), m.cells.size());
      last_step = cmd.step;
      pending.pop_front();
      blocked_since = {};
    }
  }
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
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : cas_dds::kExitBadInput;
  }
  cas_dds::init_logging("robot_" + std::to_string(id), opt.verbose, opt.quiet);
  cas_dds::install_signal_handlers();
  try {
    return run(opt, id, step_timeout_s);
  } catch (const cas::ConfigError& e) {
    spdlog::error("{}", e.what());
    return cas_dds::kExitBadInput;
  } catch (const std::invalid_argument& e) {
    spdlog::error("{}", e.what());
    return cas_dds::kExitBadInput;
  } catch (const cas_dds::DuplicateIdentity& e) {
    spdlog::error("{}", e.what());
    return cas_dds::kExitDuplicate;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return cas_dds::kExitFailure;
  }
}
