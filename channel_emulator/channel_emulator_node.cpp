// channel_emulator: owns the true channel field, as a Fast DDS node around
// ChannelEmulator.
//   channel_emulator --scenario FILE [--domain N] [--seed N] [--set K=V]...
// Publishes the a-priori survey (latched, so late robots get it), then for
// every decision map: drops it if the SNR at the robot's cell is below
// threshold, else corrupts every bit (eq. 2) and forwards it to the base
// station; reports every outcome to the robots and the base station. Malformed
// maps are dropped and counted.
#include <spdlog/spdlog.h>

#include <memory>
#include <mutex>

#include "cas_dds/convert.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/node_main.hpp"
#include "cas_dds/presence.hpp"
#include "cas_dds/types.hpp"
#include "channel_emulator.hpp"

namespace {

int run(const cas_dds::NodeOptions& opt) {
  const cas::Scenario s = opt.load();
  const std::size_t n = s.robots.size();
  spdlog::info("generating the channel field ({} x {} cells)", cas::Grid(s.workspace).nx(), cas::Grid(s.workspace).ny());
  const cas::ChannelEmulator em(s);
  if (em.field().shadowing_stats().clipped_fraction > 0)
    spdlog::warn("circulant embedding clipped {:.3g} of the eigenvalue mass", em.field().shadowing_stats().clipped_fraction);

  const int domain = opt.resolved_domain();
  cas_dds::Participant p = opt.participant("channel_emulator");
  cas_dds::Presence presence(p, "emulator", 0);
  presence.ensure_unique(std::chrono::milliseconds(500));

  cas_dds::Inbox<bool> finals;
  cas_dds::Writer<cas_idl::ChannelSurvey> survey_writer(p, cas_dds::topics::kChannelSurvey);
  cas_dds::Writer<cas_idl::DeliveredMap> delivered_writer(p, cas_dds::topics::kDeliveredMap);
  // Reports go to the base station (and to every robot when they share
  // measurements) on the common topic, and to each robot on its own topic.
  const bool shared = s.assessment.share_measurements;
  cas_dds::Writer<cas_idl::LinkReport> report_writer(p, cas_dds::topics::kLinkReport);
  std::vector<std::unique_ptr<cas_dds::Writer<cas_idl::LinkReport>>> own_writers;
  if (!shared)
    for (std::uint32_t i = 0; i < n; ++i)
      own_writers.push_back(std::make_unique<cas_dds::Writer<cas_idl::LinkReport>>(
          p, cas_dds::topics::own_link_report_topic(i), cas_dds::topics::kLinkReport.profile));
  // Each map is handled in the reader's callback, on the Fast DDS thread
  // that received it: the channel's verdict goes out without a hand-over to
  // another thread (one wake-up less per step on the critical path). The
  // mutex serialises callbacks that might come from several receive threads.
  std::mutex handling;
  std::uint64_t rejected = 0, forwarded = 0, dropped = 0;
  auto handle = [&](const cas_idl::DecisionMap& w) {
    std::lock_guard<std::mutex> lock(handling);
    try {
      const auto out = em.transmit(cas_dds::from_wire(w));
      if (out.delivered) {
        delivered_writer.write(cas_dds::to_wire(*out.delivered));
        ++forwarded;
      } else {
        ++dropped;
      }
      const auto wire_report = cas_dds::to_wire(out.report);
      if (!shared) own_writers[out.report.robot]->write(wire_report);
      report_writer.write(wire_report);
    } catch (const cas::InvalidMessage& e) {
      ++rejected;
      spdlog::warn("dropped a malformed decision map (robot {}, step {}): {}", w.robot(), w.step(), e.what());
    }
  };
  cas_dds::Reader<cas_idl::DecisionMap> map_reader(p, cas_dds::topics::kDecisionMap, handle);
  cas_dds::Reader<cas_idl::StepCommand> command_reader(p, cas_dds::topics::kStepCommand, [&](const cas_idl::StepCommand& w) {
    if (w.final()) finals.push(true);
  });
  survey_writer.write(cas_dds::to_wire(em.survey()));

  spdlog::info("on domain {}: waiting for {} robots and the base station", domain, n);
  const bool matched = cas_dds::wait_until(
      [&] {
        presence.throw_if_duplicate();
        if (map_reader.matched() < n || delivered_writer.matched() < 1 || command_reader.matched() < 1) return false;
        if (shared) return report_writer.matched() >= n + 1;
        for (const auto& w : own_writers)
          if (w->matched() < 1) return false;
        return report_writer.matched() >= 1;
      },
      cas_dds::seconds_ms(opt.discovery_timeout_s));
  if (!matched) {
    if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
    spdlog::error("within {} s only {} of {} robots and {} base station appeared", opt.discovery_timeout_s,
                  map_reader.matched(), n, delivered_writer.matched());
    return cas_dds::kExitFailure;
  }
  cas_dds::Presence ready(p, "emulator_ready", 0);

  for (;;) {
    if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
    if (!finals.drain(std::chrono::milliseconds(50)).empty()) break;
    presence.throw_if_duplicate();
    for (const auto& peer : presence.lost())
      if (peer.role == "base") {
        spdlog::error("the base station was lost");
        return cas_dds::kExitFailure;
      }
  }
  std::lock_guard<std::mutex> lock(handling);
  spdlog::info("run finished: {} maps forwarded, {} dropped by the channel, {} malformed", forwarded, dropped, rejected);
  delivered_writer.wait_for_acknowledgments(std::chrono::seconds(2));
  report_writer.wait_for_acknowledgments(std::chrono::seconds(2));
  for (auto& w : own_writers) w->wait_for_acknowledgments(std::chrono::seconds(2));
  return cas_dds::kExitOk;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"channel_emulator: the radio channel between the robots and the base station, as a Fast DDS node"};
  cas_dds::NodeOptions opt;
  opt.add_to(app);
  return cas_dds::node_main(
      app, argc, argv, opt, [&] { return std::string("channel_emulator"); }, [&] { return run(opt); });
}
