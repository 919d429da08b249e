// base_station: coordinates the lockstep, fuses the maps (eq. 9) and writes
// the results, as a Fast DDS node around BaseStation.
//   base_station --scenario FILE --out DIR [--domain N] [--seed N] [--set K=V]...
// It waits until every robot and the channel emulator are ready, then for
// k = 1..steps: announces step k, collects every live robot's outcome (and the
// delivered map of each kept one), closes the step and appends it to
// metrics.csv / trajectories.csv. A robot that dies is noticed (liveliness, or
// the step deadline), marked lost, and its last kept map stays in the fusion.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <nlohmann/json.hpp>
#include <set>
#include <variant>

#include "base_station.hpp"
#include "cas_dds/convert.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/node_main.hpp"
#include "cas_dds/presence.hpp"
#include "cas_dds/types.hpp"
#include "channel_emulator.hpp"  // InvalidMessage
#include "cas/run_id.hpp"
#include "results_writer.hpp"

namespace {

using cas_dds::PeerId;
using State = cas_dds::Presence::State;

int run(const cas_dds::NodeOptions& opt, const std::string& out_dir, double step_timeout_s) {
  const auto t0 = std::chrono::steady_clock::now();
  const cas::Scenario s = opt.load();
  const std::size_t n = s.robots.size();
  cas::BaseStation bs(s);
  const int domain = opt.resolved_domain();
  cas_dds::Participant p = opt.participant("base_station", s);
  const PeerId emulator{"emulator", 0};
  std::vector<PeerId> watched{emulator};
  for (std::uint32_t i = 0; i < n; ++i) watched.push_back({"robot", i});
  cas_dds::Presence presence(p, {"base", 0}, watched, opt.presence_options(s));

  // One inbox for outcomes and maps, so that any arrival wakes the loop at once.
  using Event = std::variant<cas_idl::LinkReport, cas_idl::DeliveredMap>;
  cas_dds::Inbox<Event> inbox;
  cas_dds::Writer<cas_idl::StepCommand> command_writer(p, cas_dds::topics::kStepCommand);
  cas_dds::Writer<cas_idl::StepStatus> status_writer(p, cas_dds::topics::kStepStatus);
  cas_dds::Reader<cas_idl::LinkReport> outcome_reader(p, cas_dds::topics::kLinkReport,
                                                      [&](const cas_idl::LinkReport& w) { inbox.push(w); });
  cas_dds::Reader<cas_idl::DeliveredMap> delivered_reader(p, cas_dds::topics::kDeliveredMap,
                                                          [&](const cas_idl::DeliveredMap& w) { inbox.push(w); });

  p.enable();
  presence.start();
  spdlog::info("on domain {}: waiting for {} robots and the channel emulator", domain, n);
  auto endpoints_missing = [&] {
    std::string out;
    if (command_writer.matched() < n + 1)
      out += fmt::format("step commands reach {} of {} nodes; ", command_writer.matched(), n + 1);
    if (outcome_reader.matched() < 1) out += "no link reports from the channel emulator; ";
    if (delivered_reader.matched() < 1) out += "no delivered maps from the channel emulator; ";
    return out;
  };
  const bool ready = cas_dds::wait_until(
      [&] {
        presence.throw_if_duplicate();
        return presence.in_state(State::ready).size() == watched.size() && endpoints_missing().empty();
      },
      cas_dds::seconds_ms(opt.discovery_timeout_s));
  if (!ready) {
    if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
    const std::string who = presence.not_ready_description();
    spdlog::error("timed out after {} s waiting for: {}{}", opt.discovery_timeout_s, who.empty() ? "" : who + "; ",
                  endpoints_missing());
    return cas_dds::kExitFailure;
  }
  presence.ensure_unique(std::chrono::milliseconds(250));
  presence.set_ready();
  const double discovery_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("all {} robots and the channel emulator ready after {:.2f} s; running {} steps", n, discovery_s, s.steps);

  cas::ResultsWriter writer(out_dir, /*flush_each_step=*/true);
  std::vector<std::uint32_t> live(n), lost_ids;
  for (std::uint32_t i = 0; i < n; ++i) live[i] = i;
  std::vector<std::uint32_t> reported;  // outcomes recorded in the previous step
  const auto step_timeout = cas_dds::seconds_ms(step_timeout_s);
  const auto run_start = std::chrono::steady_clock::now();
  std::vector<double> step_seconds;  // command written -> step closed
  cas_dds::RateLimitedLog junk;

  auto drop_lost = [&](const std::string& why, const std::vector<std::uint32_t>& ids) {
    for (auto id : ids) {
      auto it = std::find(live.begin(), live.end(), id);
      if (it == live.end()) continue;
      live.erase(it);
      lost_ids.push_back(id);
      bs.mark_lost(id);
      spdlog::warn("robot {} lost at step {} ({}); its last kept map stays in the fusion", id, bs.open_step(), why);
    }
  };
  auto elapsed_s = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(); };

  auto announce = [&](std::uint32_t step, bool final) {
    cas::StepCommand cmd;
    cmd.step = step;
    cmd.reported_robots = reported;
    cmd.final = final;
    cmd.lost_robots = lost_ids;
    std::sort(cmd.lost_robots.begin(), cmd.lost_robots.end());
    if (!command_writer.write(cas_dds::to_wire(cmd)))
      throw std::runtime_error(fmt::format("could not publish the command of step {}", step));
  };
  announce(1, false);
  auto step_start = std::chrono::steady_clock::now();
  for (int k = 1; k <= s.steps; ++k) {
    cas_dds::note_progress();  // steps that close at once never poll interrupted()
    const auto deadline = step_start + step_timeout;
    while (!bs.ready_to_close(live)) {
      if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
      presence.throw_if_duplicate();
      for (auto& ev : inbox.drain(std::chrono::milliseconds(50))) try {
          if (auto* o = std::get_if<cas_idl::LinkReport>(&ev))
            bs.on_outcome(cas_dds::from_wire(*o));
          else
            bs.on_delivered(cas_dds::from_wire(std::move(std::get<cas_idl::DeliveredMap>(ev))));
        } catch (const cas::InvalidMessage& e) {
          bs.count_rejected();
          junk.warn(std::string("dropped a malformed message: ") + e.what());
        }
      if (bs.ready_to_close(live)) break;
      const State em = presence.state(emulator);
      if (em == State::lost || presence.incarnations(emulator) > 1) {
        const std::string why = em == State::lost
                                    ? fmt::format("no liveliness for more than {} s", opt.peer_grace_s)
                                    : std::string("it restarted, and a restarted emulator cannot rejoin a run");
        spdlog::error("the channel emulator was lost at step {} ({})", k, why);
        writer.write_summary(s, bs, elapsed_s(), R"({"aborted": "channel emulator lost"})");
        return cas_dds::kExitFailure;
      }
      std::vector<std::uint32_t> gone, restarted;
      for (auto id : live) {
        const PeerId r{"robot", id};
        if (presence.state(r) == State::lost) gone.push_back(id);
        else if (presence.incarnations(r) > 1) restarted.push_back(id);
      }
      drop_lost(fmt::format("no liveliness for more than {} s", opt.peer_grace_s), gone);
      drop_lost("it restarted, and a restarted robot cannot rejoin a run", restarted);
      if (std::chrono::steady_clock::now() > deadline) {
        std::vector<std::uint32_t> late;
        for (auto id : live)
          if (!bs.ready_to_close({id})) late.push_back(id);
        drop_lost(fmt::format("no outcome within the step deadline of {} s", step_timeout_s), late);
      }
    }
    // Every outcome is in: announce the next step first, so the robots work
    // while this one is fused and written.
    reported = bs.reported();
    const auto now = std::chrono::steady_clock::now();
    step_seconds.push_back(std::chrono::duration<double>(now - step_start).count());
    step_start = now;
    if (k < s.steps) announce(static_cast<std::uint32_t>(k + 1), false);
    const cas::StepStatus st = bs.close_step();
    writer.write_step(st, bs.last_rows());
    status_writer.write(cas_dds::to_wire(st));
    spdlog::debug("step {}: bound {:.4f}, error {:.4f}, {} connected", k, st.error_bound, st.empirical_error,
                  st.robots_connected);
  }
  const double run_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start).count();
  announce(static_cast<std::uint32_t>(s.steps + 1), true);
  nlohmann::json extra;
  extra["discovery_seconds"] = discovery_s;
  extra["steps_per_second"] = s.steps / std::max(run_s, 1e-9);
  std::sort(step_seconds.begin(), step_seconds.end());
  extra["step_seconds_median"] = step_seconds.empty() ? 0.0 : step_seconds[step_seconds.size() / 2];
  extra["domain"] = domain;
  // Payloads that did not decode (dropped before any role logic saw them;
  // see cas_dds::decode_failures for how they are counted).
  extra["decode_failures"] = cas_dds::decode_failures();
  extra["run_id"] = cas::run_id(s);
  if (cas::Grid(s.workspace).size() <= 400000) writer.write_maps(s, bs);  // for the figures
  writer.write_summary(s, bs, elapsed_s(), extra.dump());
  // The final command must reach every live node before this participant
  // goes (a node that misses it would wait for its step timeout).
  if (!command_writer.wait_for_acknowledgments(std::chrono::seconds(2)) && lost_ids.empty())
    spdlog::warn("not every node acknowledged the final command within 2 s");
  spdlog::info("{} steps in {:.3f} s ({:.0f} steps/s); results in {}", s.steps, run_s, s.steps / std::max(run_s, 1e-9),
               out_dir);
  if (cas_dds::middleware_losses() > 0) {
    spdlog::error("Fast DDS refused or lost {} sample(s) during the run (see the errors above)",
                  cas_dds::middleware_losses());
    return cas_dds::kExitFailure;
  }
  return cas_dds::kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"base_station: lockstep coordinator and likelihood-ratio fusion, as a Fast DDS node"};
  cas_dds::NodeOptions opt;
  opt.add_to(app);
  std::string out_dir;
  double step_timeout_s = 5.0;
  app.add_option("--out", out_dir, "results folder")->required();
  app.add_option("--step-timeout", step_timeout_s, "seconds a step may wait for a robot before it counts as lost")
      ->check(CLI::PositiveNumber);
  return cas_dds::node_main(
      app, argc, argv, opt, [&] { return std::string("base_station"); }, [&] { return run(opt, out_dir, step_timeout_s); });
}
