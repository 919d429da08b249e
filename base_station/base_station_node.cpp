// base_station: coordinates the lockstep, fuses the maps (eq. 9) and writes
// the results, as a Fast DDS node around BaseStation.
//   base_station --scenario FILE --out DIR [--domain N] [--seed N] [--set K=V]...
// The node is an adapter: BaseStation is the fusion, StepCoordinator and
// RunEnd (cas_dds/coordinator.hpp) are the lockstep's policy (when a robot
// is lost, when a restarted peer has rejoined, when to announce again, when
// the run is over), and this file moves samples and actions between them
// and Fast DDS. Checkpoints (--checkpoint-dir, --resume): docs/faults.md.
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <memory>
#include <mutex>
#include <utility>

#include "base_station.hpp"
#include "cas/checkpoint.hpp"
#include "cas/maps_output.hpp"
#include "cas/run_id.hpp"
#include "cas/validate.hpp"
#include "cas_dds/checkpointer.hpp"
#include "cas_dds/convert.hpp"
#include "cas_dds/coordinator.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/node_main.hpp"
#include "cas_dds/presence.hpp"
#include "cas_dds/run_end.hpp"
#include "cas_dds/trace.hpp"
#include "cas_dds/types.hpp"
#include "node_checkpoint.hpp"
#include "step_intake.hpp"
#include "results_writer.hpp"

namespace {

using cas_dds::PeerId;
using Clock = std::chrono::steady_clock;

int run(const cas_dds::NodeOptions& opt, const std::string& out_dir, double step_timeout_s) {
  const auto t0 = Clock::now();
  const cas::Scenario s = opt.load();
  const auto n = static_cast<std::uint32_t>(s.robots.size());
  const auto steps = static_cast<std::uint32_t>(s.steps);
  cas::BaseStation bs(s);
  cas_dds::Checkpointer checkpoints(opt, "base_station", cas::run_id(s));
  const std::optional<cas::Checkpoint> restored = checkpoints.load();
  cas::BaseStationStart start =
      cas::start_base_station(restored, checkpoints.resuming(), s.steps, checkpoints.path().string(), bs);
  cas::BaseStationCheckpoint& node = start.state;
  const bool ended_before = start.ended;
  if (ended_before) spdlog::info("the run was over when this base station was killed: writing its results again");
  const int domain = opt.resolved_domain();
  cas_dds::Participant p = opt.participant("base_station", s);
  std::vector<PeerId> watched{{"emulator", 0}};
  for (std::uint32_t i = 0; i < n; ++i) watched.push_back({"robot", i});
  cas_dds::Presence presence(p, {"base", 0}, watched, opt.presence_options(s));
  cas_dds::Writer<cas_idl::StepCommand> command_writer(p, cas_dds::topics::kStepCommand);
  cas_dds::Writer<cas_idl::StepCommand> end_writer(p, cas_dds::topics::kRunEnd);
  cas_dds::Writer<cas_idl::StepStatus> status_writer(p, cas_dds::topics::kStepStatus);
  const cas_dds::LockstepOptions lockstep{opt.resumable(), cas_dds::seconds_ms(step_timeout_s),
                                          cas_dds::seconds_ms(opt.peer_grace_s)};
  const cas_dds::Clock& clock = cas_dds::SteadyClock::instance();
  cas_dds::StepCoordinator coordinator(lockstep, clock, n, node.lost_ids, restored.has_value());

  // Shared by the reader's callback and this thread under `mutex`. Each
  // transmission is applied in the callback, on the Fast DDS thread that
  // received it (StepIntake), and the one that completes the step announces
  // the next at once; this thread then fuses the step, writes it and
  // watches the peers.
  std::mutex mutex;
  std::condition_variable step_done;
  bool complete = false;  // the open step's outcomes all in, not closed yet
  std::exception_ptr callback_error;
  cas_dds::RateLimitedLog junk;
  cas::StepIntake intake(bs, n, [&](const std::string& why) { junk.warn(why); });
  std::vector<std::uint32_t> reported = node.reported;
  std::vector<double> step_seconds;  // command written -> every outcome in
  auto step_start = Clock::now();
  // The final command goes to the robots and, on cas_run_end, to the
  // emulator; sent again, only to those still waited for.
  auto announce = [&](std::uint32_t step, bool final, bool to_robots = true, bool to_emulator = true) {
    cas::StepCommand cmd{step, reported, final, coordinator.lost()};
    std::sort(cmd.lost_robots.begin(), cmd.lost_robots.end());
    const auto wire = cas_dds::to_wire(cmd);
    if ((to_robots && !command_writer.write(wire)) || (final && to_emulator && !end_writer.write(wire)))
      throw std::runtime_error(fmt::format("could not publish the command of step {}", step));
    coordinator.announced();
    cas_dds::trace::mark("cmd_tx", step, 0);
  };
  auto open = [&](std::uint32_t k) {
    announce(k, false);
    coordinator.opened(k);
  };
  auto on_complete = [&](bool completed) {  // under `mutex`: every outcome of the open step is in
    if (!completed) return;
    complete = true;
    const std::uint32_t k = bs.open_step();
    cas_dds::trace::mark("ready", k, 0);
    reported = bs.reported();
    const auto now = Clock::now();
    step_seconds.push_back(std::chrono::duration<double>(now - step_start).count());
    step_start = now;
    if (k < steps) open(k + 1);  // the robots work while this one is fused
  };
  cas_dds::Reader<cas_idl::Transmission> transmission_reader(
      p, cas_dds::topics::kTransmission, [&](const cas_idl::Transmission& w) {
        cas_dds::trace::mark("out_rx", w.report().step(), w.report().robot());
        cas::Transmission t = cas_dds::from_wire(cas_idl::Transmission(w));  // converted outside the lock
        std::lock_guard<std::mutex> lock(mutex);
        try {
          on_complete(intake.receive(std::move(t), coordinator.live()));
        } catch (...) {
          callback_error = std::current_exception();
        }
        if (complete || callback_error) step_done.notify_one();
      });

  p.enable();
  presence.start();
  const std::size_t expected = watched.size() - node.lost_ids.size();  // the lost are not waited for again
  spdlog::info("on domain {}: waiting for {} robots and the channel emulator", domain, expected - 1);
  auto endpoints_missing = [&] {
    std::string out;  // the robots read the step commands; the emulator only the run's end
    if (command_writer.matched() < expected - 1)
      out += fmt::format("step commands reach {} of {} robots; ", command_writer.matched(), expected - 1);
    if (end_writer.matched() < 1) out += "the end of the run does not reach the channel emulator; ";
    if (transmission_reader.matched() < 1) out += "no transmissions from the channel emulator; ";
    return out;
  };
  auto all_ready = [&] {
    for (const auto& w : watched)
      if ((w.role != "robot" || coordinator.is_live(w.id)) && !presence.ready(w)) return false;
    return true;
  };
  // A base station resumed after the last step needs no peer to start.
  const bool after_last_step = bs.open_step() > steps;
  if (!after_last_step)
    if (auto rc = cas_dds::await_ready(
            presence, opt.discovery_timeout_s, [&] { return all_ready() && endpoints_missing().empty(); },
            [&] {
              const std::string who = presence.not_ready_description();
              return (who.empty() ? "" : who + "; ") + endpoints_missing();
            }))
      return *rc;
  presence.ensure_unique(cas_dds::kDuplicateWindow);
  presence.set_ready();
  const double discovery_s = std::chrono::duration<double>(Clock::now() - t0).count();
  spdlog::info("all {} robots and the channel emulator ready after {:.2f} s; running {} steps", n, discovery_s, steps);

  cas::ResultsWriter writer = restored ? cas::ResultsWriter(out_dir, /*flush_each_step=*/true, node.files)
                                       : cas::ResultsWriter(out_dir, /*flush_each_step=*/true);
  writer.write_scenario(s);  // provenance: cas_sim --scenario DIR/scenario.yaml repeats the run
  const auto run_start = Clock::now();
  auto elapsed_s = [&] { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  auto extra_json = [&](nlohmann::json extra) {
    extra["restarts"] = cas::restarts_json(node.restarts, bs.duplicate_messages());
    if (checkpoints.enabled())
      extra["checkpoints"] = {{"seconds_median", checkpoints.median_save_seconds()},
                              {"seconds_max", checkpoints.max_save_seconds()}};
    return extra.dump();
  };
  auto record = [&](const std::vector<cas_dds::RestartSeen>& restarts, const std::vector<std::string>& notes) {
    for (const auto& r : restarts) node.restarts[r.node].push_back(r.step);
    for (const auto& line : notes) spdlog::info("{}", line);
  };
  auto mark_lost = [&](const std::vector<cas_dds::StepCoordinator::Loss>& lost) {
    for (const auto& l : lost) {
      bs.mark_lost(l.robot);
      spdlog::warn("robot {} lost at step {} ({}); its last kept map stays in the fusion", l.robot, bs.open_step(),
                   l.why);
    }
    on_complete(intake.check(coordinator.live()));  // the robots still waited for may all be gone
  };

  std::unique_lock<std::mutex> lock(mutex);
  coordinator.start(presence.table());
  if (!after_last_step) {
    open(bs.open_step());
    step_start = Clock::now();
    on_complete(intake.open(coordinator.live()));
  }
  for (std::uint32_t k = bs.open_step(); k <= steps; ++k) {
    cas_dds::note_progress();  // steps that close at once never poll interrupted()
    while (!complete) {
      if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
      presence.throw_if_duplicate();
      step_done.wait_for(lock, std::chrono::milliseconds(50), [&] { return complete || callback_error; });
      if (callback_error) std::rethrow_exception(callback_error);
      if (complete) break;
      const cas_dds::PeerTable peers = presence.table();
      const auto gone = coordinator.losses(peers);
      if (gone.abort) {
        spdlog::error("the channel emulator was lost at step {} ({})", k, *gone.abort);
        writer.write_summary(s, bs, elapsed_s(), extra_json(nlohmann::json{{"aborted", "channel emulator lost"}}));
        return cas_dds::kExitFailure;
      }
      mark_lost(gone.lost);
      if (complete) break;
      std::vector<std::uint32_t> missing;
      for (auto id : coordinator.live())
        if (!bs.ready_to_close({id})) missing.push_back(id);
      const auto wait = coordinator.waiting(peers, missing);
      record(wait.restarts, wait.notes);
      if (wait.announce) announce(k, false);
      mark_lost(wait.lost);
    }
    // Every outcome is in and step k + 1 announced: fuse step k and write it.
    const cas::StepStatus st = bs.close_step();
    writer.write_step(st, bs.last_rows());
    cas_dds::trace::mark("written", k, 0);
    checkpoints.crash_point("step", k);  // test hook: step k in the files, not in a checkpoint
    if (checkpoints.enabled()) {
      // Before step k + 1 can complete: the peers are never more than one
      // step ahead of the last checkpoint (robots keep their last two maps).
      node.reported = reported;
      node.lost_ids = coordinator.lost();
      node.files = writer.position();
      checkpoints.save(k, cas::encode_base_station_checkpoint(node, bs));
    }
    if (k < steps) {
      complete = false;
      on_complete(intake.open(coordinator.live()));
    }
    lock.unlock();
    status_writer.write(cas_dds::to_wire(st));
    lock.lock();
  }
  const double run_s = std::chrono::duration<double>(Clock::now() - run_start).count();
  if (!ended_before) {
    announce(steps + 1, true);
    checkpoints.crash_point("final");  // test hook: the final command out, no goodbye awaited
    cas_dds::RunEnd end(lockstep, clock, watched, coordinator.lost(), steps + 1, presence.table());
    const int rc = cas_dds::await_goodbyes(end, presence, lock, [&](const cas_dds::RunEnd::Actions& a) {
      record(a.restarts, a.notes);
      if (a.gave_up) spdlog::warn("{}", *a.gave_up);
      if (!a.announce || a.done) return;
      bool robots = false, emulator = false;
      for (const auto& w : a.waiting) (w.role == "robot" ? robots : emulator) = true;
      announce(steps + 1, true, robots, emulator);
    });
    if (rc != cas_dds::kExitOk) return rc;
    node.lost_ids = coordinator.lost();
    if (checkpoints.enabled()) checkpoints.save(steps + 1, cas::encode_base_station_checkpoint(node, bs));
    checkpoints.crash_point("finished");  // test hook: the record of the end written, the results not
  }
  std::sort(step_seconds.begin(), step_seconds.end());
  const nlohmann::json extra{{"discovery_seconds", discovery_s},
                             {"steps_per_second", steps / std::max(run_s, 1e-9)},
                             {"step_seconds_median", step_seconds.empty() ? 0.0 : step_seconds[step_seconds.size() / 2]},
                             {"domain", domain},
                             {"decode_failures", cas_dds::decode_failures()},  // see cas_dds::decode_failures
                             {"run_id", cas::run_id(s)}};
  if (cas::maps_by_default(s)) writer.write_maps(s, bs);  // for the figures
  writer.write_summary(s, bs, elapsed_s(), extra_json(extra));
  checkpoints.crash_point("summary");  // test hook: summary.json written
  if (bs.duplicate_messages() > 0)
    spdlog::info("{} copies of messages already used were ignored (re-announced steps)", bs.duplicate_messages());
  spdlog::info("{} steps in {:.3f} s ({:.0f} steps/s); results in {}", steps, run_s, steps / std::max(run_s, 1e-9),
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
