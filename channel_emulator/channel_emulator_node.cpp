// channel_emulator: owns the true channel field, as a Fast DDS node around
// ChannelEmulator.
//   channel_emulator --scenario FILE [--domain N] [--seed N] [--set K=V]...
// Publishes the a-priori survey (latched, so late robots get it), then for
// every decision map: drops it if the SNR at the robot's cell is below
// threshold, else corrupts every bit (eq. 2); sends the base station the
// outcome with the map after the channel, if kept, in one sample, and reports
// the outcome to the robot. Malformed maps are dropped and counted. Ends on
// the base station's final command (cas_run_end).
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <atomic>
#include <memory>
#include <mutex>
#include <optional>

#include "cas/run_id.hpp"
#include "cas_dds/checkpointer.hpp"
#include "cas_dds/convert.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/node_main.hpp"
#include "cas_dds/presence.hpp"
#include "cas_dds/run_end.hpp"
#include "cas_dds/trace.hpp"
#include "cas_dds/types.hpp"
#include "cas/validate.hpp"
#include "channel_emulator.hpp"
#include "emulator_links.hpp"

namespace {

using cas_dds::PeerId;

int run(const cas_dds::NodeOptions& opt) {
  const cas::Scenario s = opt.load();
  // Stateless by construction: every outcome is a pure function of the map
  // and of draws keyed by (seed, purpose, robot, step), so a restarted
  // emulator needs no checkpoint; --resume only checks the flags.
  // With --checkpoint-dir its one checkpoint is the record that it ended the
  // run (Checkpointer::is_finished_record), so that a restart after the end
  // knows the run is over.
  cas_dds::Checkpointer checkpoints(opt, "channel_emulator", cas::run_id(s));
  const std::optional<cas::Checkpoint> restored = checkpoints.load();
  const bool ended_before = restored && cas_dds::Checkpointer::is_finished_record(*restored, s.steps);
  if (checkpoints.resuming() && !ended_before)
    spdlog::info("resuming: the emulator is stateless, nothing to restore");
  // The channel field is generated once the participant is enabled, so that
  // discovery runs meanwhile; no map can arrive before the survey is out
  // (robots wait for it), and `handle` refuses one that would.
  std::optional<cas::ChannelEmulator> emulator_state;

  const int domain = opt.resolved_domain();
  cas_dds::Participant p = opt.participant("channel_emulator", s);
  const PeerId base{"base", 0};
  cas_dds::Presence presence(p, {"emulator", 0}, {base}, opt.presence_options(s));

  // Set by a well-formed final command; a restarted emulator may get it
  // before it is ready (the run ended meanwhile: the base station sends it
  // again to peers that have not said goodbye).
  std::atomic<bool> run_ended{false};
  cas_dds::Inbox<bool> finals;  // the same, to wake the main loop at once
  // Each map is handled in the reader's callback, on the Fast DDS thread
  // that received it: the channel's verdict goes out without a hand-over to
  // another thread (one wake-up less per step on the critical path). The
  // mutex serialises callbacks that might come from several receive threads.
  std::mutex handling;
  std::uint64_t rejected = 0, forwarded = 0, dropped = 0;
  cas_dds::RateLimitedLog junk;
  const cas::MessageBounds bounds = cas::MessageBounds::of(s);
  std::unique_ptr<cas::EmulatorLinks> links;  // set before any callback can run (the participant is disabled)
  // Robot i's maps arrive on robot i's own topic: a map there that claims
  // another robot is refused, whatever else it holds.
  auto handle = [&](std::uint32_t topic_robot, const cas_idl::DecisionMap& w) {
    cas_dds::trace::mark("map_rx", w.step(), topic_robot);
    std::lock_guard<std::mutex> lock(handling);
    // Test hook point "step:K": robot 0's map of step K in, not forwarded.
    if (topic_robot == 0) checkpoints.crash_point("step", w.step());
    try {
      if (w.robot() != topic_robot)
        throw cas::InvalidMessage("a map of robot " + std::to_string(w.robot()) + " on the topic of robot " +
                                  std::to_string(topic_robot));
      if (!emulator_state) throw cas::InvalidMessage("a map before the channel survey was published");
      auto out = emulator_state->transmit(cas_dds::from_wire(w));
      ++(out.delivered ? forwarded : dropped);
      links->send(std::move(out));
    } catch (const cas::InvalidMessage& e) {
      ++rejected;
      junk.warn(fmt::format("dropped a malformed decision map (robot {}, step {}): {}", w.robot(), w.step(), e.what()));
    }
  };
  // Only a well-formed final command (step = steps + 1) ends the emulator.
  links = std::make_unique<cas::EmulatorLinks>(p, s, handle, [&](const cas_idl::StepCommand& w) {
    if (!w.final()) return;
    try {
      cas::validate(cas_dds::from_wire(w), bounds);
      run_ended.store(true);
      finals.push(true);
    } catch (const cas::InvalidMessage& e) {
      junk.warn(std::string("dropped a malformed step command: ") + e.what());
    }
  });
  cas_dds::trace::mark("up_enabled", 0, 100);  // start-up milestones (CAS_DDS_TRACE)
  p.enable();
  presence.start();
  if (ended_before) {
    cas_dds::say_goodbye_again(presence, base);
    spdlog::info("the run is over (this emulator ended it): nothing to do");
    return cas_dds::teardown_guarded(cas_dds::kExitOk);
  }
  spdlog::info("generating the channel field ({} x {} cells)", cas::Grid(s.workspace).nx(), cas::Grid(s.workspace).ny());
  {
    std::lock_guard<std::mutex> lock(handling);  // in place: the field refers to the grid
    emulator_state.emplace(s);
  }
  if (emulator_state->field().shadowing_stats().clipped_fraction > 0)
    spdlog::warn("circulant embedding clipped {:.3g} of the eigenvalue mass",
                 emulator_state->field().shadowing_stats().clipped_fraction);
  links->publish_survey(emulator_state->survey());
  spdlog::info("on domain {}: waiting for {} robots and the base station", domain, s.robots.size());
  auto missing = [&] { return links->missing(); };
  if (auto rc = cas_dds::await_ready(
          presence, opt.discovery_timeout_s, [&] { return run_ended.load() || missing().empty(); }, missing))
    return cas_dds::teardown_guarded(*rc);
  cas_dds::trace::mark("up_found", 0, 100);
  presence.ensure_unique(cas_dds::kDuplicateWindow);
  presence.set_ready();
  cas_dds::trace::mark("up_ready", 0, 100);

  for (;;) {
    if (cas_dds::interrupted()) return cas_dds::teardown_guarded(cas_dds::kExitInterrupted);
    if (run_ended.load() || !finals.drain(std::chrono::milliseconds(50)).empty()) break;
    presence.throw_if_duplicate();
    if (const auto why = cas_dds::peer_gone(presence.view(base), opt.resumable(), opt.peer_grace_s)) {
      spdlog::error("the base station is gone ({})", *why);
      return cas_dds::teardown_guarded(cas_dds::kExitFailure);
    }
  }
  // Every outcome is at the base station (it closed the last step): the
  // goodbye first, then what the writers still owe their readers.
  cas_dds::say_goodbye(checkpoints, presence, s.steps, "channel_emulator");
  std::lock_guard<std::mutex> lock(handling);
  spdlog::info("run finished: {} maps forwarded, {} dropped by the channel, {} malformed, {} decode failures",
               forwarded, dropped, rejected, cas_dds::decode_failures());
  links->flush();
  return cas_dds::teardown_guarded(cas_dds::exit_code_after_losses());  // the entities go after the guard is armed
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"channel_emulator: the radio channel between the robots and the base station, as a Fast DDS node"};
  cas_dds::NodeOptions opt;
  opt.add_to(app);
  return cas_dds::node_main(
      app, argc, argv, opt, [&] { return std::string("channel_emulator"); }, [&] { return run(opt); });
}
