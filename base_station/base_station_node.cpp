// base_station: coordinates the lockstep, fuses the maps (eq. 9) and writes
// the results, as a Fast DDS node around BaseStation.
//   base_station --scenario FILE --out DIR [--domain N] [--seed N] [--set K=V]...
// The node is an adapter: BaseStation is the fusion, StepCoordinator and
// RunEnd (cas_dds/coordinator.hpp) are the lockstep's policy (when a robot
// is lost, when a restarted peer has rejoined, when to announce again, when
// the run is over), and this file moves samples and actions between them
// and Fast DDS. Checkpoints (--checkpoint-dir, --resume): docs/faults.md.
#include <spdlog/spdlog.h>

#include "cas/maps_output.hpp"
#include "cas/run_id.hpp"
#include "cas_dds/node_main.hpp"
#include "cas_dds/trace.hpp"
#include "cas_dds/run_end.hpp"
#include "live_flags.hpp"
#include "base_station_node.hpp"

namespace cas {

BaseStationNode::BaseStationNode(const cas_dds::NodeOptions& opt, double step_timeout_s, bool record,
                                 const live::Flags& live)
    : opt_(opt),
      s_(opt.load()),
      n_(static_cast<std::uint32_t>(s_.robots.size())),
      steps_(static_cast<std::uint32_t>(s_.steps)),
      record_run_(record),
      live_flags_(live),
      pacer_(live.steps_per_second()),
      bs_(s_),
      checkpoints_(opt, "base_station", run_id(s_)),
      restored_(checkpoints_.load()),
      start_(start_base_station(restored_, checkpoints_.resuming(), s_.steps, checkpoints_.path().string(), bs_)),
      node_(start_.state),
      p_(opt.participant("base_station", s_)),
      watched_(watched(n_)),
      presence_(p_, {"base", 0}, watched_, opt.presence_options(s_)),
      lockstep_{opt.resumable(), cas_dds::seconds_ms(step_timeout_s), cas_dds::seconds_ms(opt.peer_grace_s)},
      coordinator_(lockstep_, clock_, n_, node_.lost_ids, restored_.has_value()),
      intake_(bs_, n_, [this](const std::string& why) { junk_.warn(why); }),
      reported_(node_.reported),
      links_(p_, [this](const cas_idl::Transmission& w) { on_transmission(w); }) {
  record_.domain = opt.resolved_domain();
}

int BaseStationNode::run(const std::string& out_dir) {
  if (start_.ended) spdlog::info("the run was over when this base station was killed: writing its results again");
  cas_dds::trace::mark("up_enabled", 0, 200);  // start-up milestones (CAS_DDS_TRACE)
  if (!live_flags_.live.empty()) live_.emplace(live_flags_.options("base_station " + s_.name));
  p_.enable();
  presence_.start();
  // A base station resumed after the last step needs no peer to start.
  const bool after_last_step = bs_.open_step() > steps_;
  if (!after_last_step)
    if (auto rc = await_peers()) return *rc;
  cas_dds::trace::mark("up_found", 0, 200);
  presence_.ensure_unique(cas_dds::kDuplicateWindow);
  presence_.set_ready();
  cas_dds::trace::mark("up_ready", 0, 200);
  record_.discovery_s = seconds_since(t0_);
  spdlog::info("all {} robots and the channel emulator ready after {:.2f} s; running {} steps", n_,
               record_.discovery_s, steps_);
  ResultsWriter writer = restored_ ? ResultsWriter(out_dir, /*flush_each_step=*/true, node_.files)
                                   : ResultsWriter(out_dir, /*flush_each_step=*/true);
  // The true channel (the emulator's, from the same scenario and seed): for
  // the recording's static channels and field.csv, as cas_sim writes them.
  std::optional<ChannelField> field;
  auto the_field = [&]() -> const ChannelField& {
    if (!field) field.emplace(s_, Grid(s_.workspace));
    return *field;
  };
  std::optional<RunRecorder> recorder;
  try {
    // Provenance (cas_sim --scenario DIR/scenario.yaml repeats the run),
    // synced while the steps run: its fsyncs took 8-70 ms before step 1.
    writer.write_in_background([path = writer.dir() / "scenario.yaml", yaml = writer.provenance(s_)] {
      return std::vector<FileText>{{path, yaml}};
    });
    // A restarted base station continues the recording after its
    // checkpoint's step, as it continues the CSV files.
    // The live stream gets the recording's messages (without --no-record's
    // file; a restarted base station without a recording streams from a
    // recorder of its own).
    RecordingSink* sink = live_ ? &*live_ : nullptr;
    if (record_run_ && restored_)
      recorder.emplace(out_dir, s_, bs_, node_.files.last.step, sink, sink ? &the_field() : nullptr);
    else if (record_run_ || sink)
      recorder.emplace(out_dir, s_, the_field(), bs_, /*streamed=*/true, sink, record_run_);
    if (live_ && live_flags_.wait) {
      spdlog::info("live: waiting for a viewer to subscribe at {}", live_->url());
      if (!live_->wait_for_subscriber(-1, [] { return cas_dds::interrupted(); })) return cas_dds::kExitInterrupted;
    }
    const auto run_start = Clock::now();
    if (const int rc = run_steps(writer, recorder ? &*recorder : nullptr, after_last_step); rc != cas_dds::kExitOk)
      return rc;
    record_.run_s = seconds_since(run_start);
  } catch (const cas_dds::DuplicateIdentity&) {
    // Found after the files were opened: a fresh run leaves nothing, so
    // the twin's results are the only ones.
    if (!restored_) {
      writer.discard();
      if (recorder) recorder->discard();
    }
    throw;
  }
  if (!start_.ended)
    if (const int rc = end_run(); rc != cas_dds::kExitOk) return rc;
  if (recorder) recorder->finish();
  if (live_) live_->stop("run finished: " + std::to_string(steps_) + " steps");
  if (maps_by_default(s_)) writer.write_field(s_, the_field());
  return finish_results(writer, s_, bs_, checkpoints_, node_.restarts, record_, seconds_since(t0_));
}

std::vector<cas_dds::PeerId> BaseStationNode::watched(std::uint32_t n) {
  std::vector<cas_dds::PeerId> w{{"emulator", 0}};
  for (std::uint32_t i = 0; i < n; ++i) w.push_back({"robot", i});
  return w;
}

std::optional<int> BaseStationNode::await_peers() {
  const std::size_t expected = watched_.size() - node_.lost_ids.size();  // the lost are not waited for again
  spdlog::info("on domain {}: waiting for {} robots and the channel emulator", record_.domain, expected - 1);
  auto all_ready = [&] {
    for (const auto& w : watched_)
      if ((w.role != "robot" || coordinator_.is_live(w.id)) && !presence_.ready(w)) return false;
    return true;
  };
  return cas_dds::await_ready(
      presence_, opt_.discovery_timeout_s, [&] { return all_ready() && links_.missing(expected - 1).empty(); },
      [&] {
        const std::string who = presence_.not_ready_description();
        return (who.empty() ? "" : who + "; ") + links_.missing(expected - 1);
      });
}

int BaseStationNode::end_run() {
  std::unique_lock<std::mutex> lock(mutex_);
  announce(steps_ + 1, true);
  checkpoints_.crash_point("final");  // test hook: the final command out, no goodbye awaited
  cas_dds::RunEnd end(lockstep_, clock_, watched_, coordinator_.lost(), steps_ + 1, presence_.table());
  const int rc = cas_dds::await_goodbyes(end, presence_, lock, [&](const cas_dds::RunEnd::Actions& a) {
    record(a.restarts, a.notes);
    if (a.gave_up) spdlog::warn("{}", *a.gave_up);
    if (!a.announce || a.done) return;
    bool robots = false, emulator = false;
    for (const auto& w : a.waiting) (w.role == "robot" ? robots : emulator) = true;
    announce(steps_ + 1, true, robots, emulator);
  });
  if (rc != cas_dds::kExitOk) return rc;
  node_.lost_ids = coordinator_.lost();
  if (checkpoints_.enabled()) checkpoints_.save(steps_ + 1, encode_base_station_checkpoint(node_, bs_));
  checkpoints_.crash_point("finished");  // test hook: the record of the end written, the results not
  return cas_dds::kExitOk;
}

}  // namespace cas

int main(int argc, char** argv) {
  CLI::App app{"base_station: lockstep coordinator and likelihood-ratio fusion, as a Fast DDS node"};
  cas_dds::NodeOptions opt;
  opt.add_to(app);
  std::string out_dir;
  double step_timeout_s = 5.0;
  bool no_record = false;
  cas::live::Flags live;
  app.add_option("--out", out_dir, "results folder")->required();
  app.add_flag("--no-record", no_record, "do not write run.mcap (the run's MCAP recording)");
  cas::live::add_flags(app, live);
  app.add_option("--step-timeout", step_timeout_s, "seconds a step may wait for a robot before it counts as lost")
      ->check(CLI::PositiveNumber);
  return cas_dds::node_main(
      app, argc, argv, opt, [&] { return std::string("base_station"); },
      [&] {
        if (!live.live.empty()) live.options("");  // a bad address fails before the node starts (exit 2)
        // The node (its entities) goes after the guard is armed.
        return cas_dds::teardown_guarded(cas::BaseStationNode(opt, step_timeout_s, !no_record, live).run(out_dir));
      });
}
