// base_station: coordinates the lockstep, fuses the maps (eq. 9) and writes
// the results, as a Fast DDS node around BaseStation.
//   base_station --scenario FILE --out DIR [--domain N] [--seed N] [--set K=V]...
// It waits until every robot and the channel emulator are ready, then for
// k = 1..steps: announces step k, collects every live robot's outcome (and the
// delivered map of each kept one), closes the step and appends it to
// metrics.csv / trajectories.csv. A robot that dies is noticed (liveliness, or
// the step deadline), marked lost, and its last kept map stays in the fusion.
// With --checkpoint-dir it checkpoints after every step, waits for restarted
// peers instead, and announces the open step again when they are back; with
// --resume it continues from its checkpoint (README, "Faults").
#include <fmt/format.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <exception>
#include <nlohmann/json.hpp>
#include <map>
#include <memory>
#include <mutex>
#include <set>
#include <thread>
#include <utility>

#include "base_station.hpp"
#include "cas_dds/convert.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/node.hpp"
#include "cas_dds/node_main.hpp"
#include "cas_dds/presence.hpp"
#include "cas_dds/trace.hpp"
#include "cas_dds/types.hpp"
#include "channel_emulator.hpp"  // InvalidMessage
#include "cas/checkpoint.hpp"
#include "cas/run_id.hpp"
#include "cas_dds/checkpointer.hpp"
#include "results_writer.hpp"

namespace {

using cas_dds::PeerId;
using State = cas_dds::Presence::State;

// What the base station's checkpoint holds besides BaseStation's own state:
// the lockstep's bookkeeping and where the result files stand.
struct NodeState {
  std::vector<std::uint32_t> reported, lost_ids;  // for the next step command
  cas::ResultsWriter::Position files;
  std::map<std::string, std::vector<std::uint32_t>> restarts;  // node -> open step at each restart
};

std::string encode(const NodeState& n, const cas::BaseStation& bs) {
  cas::ByteWriter w;
  w.put_vector(n.reported);
  w.put_vector(n.lost_ids);
  w.put(n.files.metrics_bytes);
  w.put(n.files.trajectories_bytes);
  const cas::StepStatus& st = n.files.last;
  w.put(st.step);
  w.put(st.error_bound);
  w.put(st.empirical_error);
  w.put(st.robots_connected);
  w.put_vector(st.lost_robots);
  w.put(st.error_probability);
  w.put(st.error_probability_halfwidth);
  w.put<std::uint64_t>(n.restarts.size());
  for (const auto& [node, steps] : n.restarts) {
    w.put_vector(std::vector<char>(node.begin(), node.end()));
    w.put_vector(steps);
  }
  w.put_vector(std::vector<char>());  // room for later fields
  std::string out = w.take();
  out += bs.save_state();
  return out;
}

NodeState decode(const std::string& payload, const std::string& where, cas::BaseStation& bs) {
  cas::ByteReader r(payload, where);
  NodeState n;
  n.reported = r.get_vector<std::uint32_t>();
  n.lost_ids = r.get_vector<std::uint32_t>();
  n.files.metrics_bytes = r.get<std::uint64_t>();
  n.files.trajectories_bytes = r.get<std::uint64_t>();
  cas::StepStatus& st = n.files.last;
  st.step = r.get<std::uint32_t>();
  st.error_bound = r.get<double>();
  st.empirical_error = r.get<double>();
  st.robots_connected = r.get<std::uint32_t>();
  st.lost_robots = r.get_vector<std::uint32_t>();
  st.error_probability = r.get<double>();
  st.error_probability_halfwidth = r.get<double>();
  const auto count = r.get<std::uint64_t>();
  if (count > 64) r.fail("a restart record of " + std::to_string(count) + " nodes");
  for (std::uint64_t i = 0; i < count; ++i) {
    const auto name = r.get_vector<char>();
    n.restarts[std::string(name.begin(), name.end())] = r.get_vector<std::uint32_t>();
  }
  r.get_vector<char>();  // room for later fields
  bs.restore_state(r.rest(), where);
  return n;
}

// The `restarts` record of summary.json: which nodes restarted, and the
// open step when each restart was noticed.
nlohmann::json restarts_json(const std::map<std::string, std::vector<std::uint32_t>>& restarts,
                             std::uint64_t duplicates) {
  nlohmann::json nodes = nlohmann::json::array();
  std::size_t count = 0;
  for (const auto& [node, steps] : restarts) {
    nodes.push_back({{"node", node}, {"count", steps.size()}, {"steps", steps}});
    count += steps.size();
  }
  return {{"count", count}, {"nodes", nodes}, {"duplicate_messages", duplicates}};
}

std::string node_name(const PeerId& p) {
  if (p.role == "robot") return "robot_" + std::to_string(p.id);
  return p.role == "emulator" ? "channel_emulator" : "base_station";
}

// The end of the run: the final command (step steps + 1) must reach every
// live peer, and the run ends once each has said goodbye
// (Presence::finished) or is lost. The final command goes out again every
// second to peers that are there and have not said goodbye (one that was
// not matched yet when it first went out: a volatile command does not reach
// it later), and at once to a restarted peer once it is ready (with
// --checkpoint-dir: one killed before its goodbye comes back and ends too).
// A base station resumed after the final command went out cannot see the
// peers that had already ended: one it has not seen within the grace time
// has ended. A peer that is there but never says goodbye is given up after
// the step timeout. Returns an exit code (kExitOk, or interrupted).
template <class Announce>
int end_run(const cas_dds::NodeOptions& opt, const cas::Scenario& s, const cas_dds::Presence& presence,
            const std::vector<PeerId>& watched, const std::vector<std::uint32_t>& lost_ids, Announce& announce,
            NodeState& node, const cas_dds::Checkpointer& checkpoints, std::chrono::milliseconds step_timeout) {
  using Clock = std::chrono::steady_clock;
  const auto final_step = static_cast<std::uint32_t>(s.steps + 1);
  announce(final_step, true);
  // Test hook point "final": the final command is out, no goodbye awaited.
  checkpoints.crash_point("final");
  const auto grace = cas_dds::seconds_ms(opt.peer_grace_s);
  const auto t_final = Clock::now();
  auto last_announce = t_final;
  std::map<PeerId, std::uint32_t> incarnations;
  for (const auto& w : watched) incarnations[w] = presence.incarnations(w);
  std::set<PeerId> restarted;  // restarted peers that have not had the final command again
  for (;;) {
    if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
    cas_dds::note_progress();
    std::vector<PeerId> waiting;
    bool resend = false;
    for (const auto& w : watched) {
      if (w.role == "robot" && std::find(lost_ids.begin(), lost_ids.end(), w.id) != lost_ids.end()) continue;
      const auto inc = presence.incarnations(w);
      // The first sighting is no restart: a base station resumed after the
      // final command sees its peers anew.
      if (inc > incarnations[w] && incarnations[w] > 0) {
        incarnations[w] = inc;
        if (!opt.resumable()) continue;  // without checkpoints a restart is a loss
        restarted.insert(w);
        node.restarts[node_name(w)].push_back(final_step);
        spdlog::info("{} restarted after the last step: waiting for it to end the run", w.to_string());
      } else if (incarnations[w] == 0) {
        incarnations[w] = inc;
      }
      if (presence.finished(w)) continue;
      const State st = presence.state(w);
      if (st == State::lost) continue;
      if (st == State::unseen && presence.since_start() > grace) continue;
      if (st == State::ready && restarted.erase(w) > 0) resend = true;
      waiting.push_back(w);
    }
    if (waiting.empty()) return cas_dds::kExitOk;
    const auto now = Clock::now();
    if (now - t_final > step_timeout + grace) {
      std::string who;
      for (const auto& w : waiting) who += (who.empty() ? "" : ", ") + w.to_string();
      spdlog::warn("{} did not end the run within {} s of the final command: not waiting any longer", who,
                   std::chrono::duration<double>(step_timeout + grace).count());
      return cas_dds::kExitOk;
    }
    if (resend || now - last_announce > std::chrono::seconds(1)) {
      announce(final_step, true);
      last_announce = now;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
}

int run(const cas_dds::NodeOptions& opt, const std::string& out_dir, double step_timeout_s) {
  const auto t0 = std::chrono::steady_clock::now();
  const cas::Scenario s = opt.load();
  const std::size_t n = s.robots.size();
  cas::BaseStation bs(s);
  // Checkpoints (--checkpoint-dir): the fusion state and the lockstep's
  // bookkeeping after each step; a resumed base station re-opens the step
  // after its checkpoint and continues the result files where it stood.
  cas_dds::Checkpointer checkpoints(opt, "base_station", cas::run_id(s));
  NodeState node;
  const std::optional<cas::Checkpoint> restored = checkpoints.load();
  // The record of a run this node had ended (Checkpointer::is_finished_record):
  // its results are complete or only need writing again; no peer is needed.
  const bool ended_before = restored && cas_dds::Checkpointer::is_finished_record(*restored, s.steps);
  if (restored) {
    node = decode(restored->payload, checkpoints.path().string(), bs);
    if (bs.open_step() != (ended_before ? restored->step : restored->step + 1))
      throw cas::CheckpointError("checkpoint " + checkpoints.path().string() + " refused: it names step " +
                                 std::to_string(restored->step) + " but holds the state after step " +
                                 std::to_string(bs.open_step() - 1));
    node.restarts["base_station"].push_back(bs.open_step());
    if (ended_before) spdlog::info("the run was over when this base station was killed: writing its results again");
  } else if (checkpoints.resuming()) {
    node.restarts["base_station"].push_back(1);  // killed before its first checkpoint
  }
  const int domain = opt.resolved_domain();
  cas_dds::Participant p = opt.participant("base_station", s);
  const PeerId emulator{"emulator", 0};
  std::vector<PeerId> watched{emulator};
  for (std::uint32_t i = 0; i < n; ++i) watched.push_back({"robot", i});
  cas_dds::Presence presence(p, {"base", 0}, watched, opt.presence_options(s));

  cas_dds::Writer<cas_idl::StepCommand> command_writer(p, cas_dds::topics::kStepCommand);
  cas_dds::Writer<cas_idl::StepCommand> end_writer(p, cas_dds::topics::kRunEnd);
  cas_dds::Writer<cas_idl::StepStatus> status_writer(p, cas_dds::topics::kStepStatus);

  // The lockstep's state, shared by the reader's callback and this thread
  // under `mutex`. Each transmission (an outcome, and its map if kept) is
  // applied in the callback, on the Fast DDS thread that received it, and the
  // one that completes the step announces the next at once: no hand-over to
  // this thread on the critical path. This thread then fuses the step
  // (close_step), writes the results and watches for losses and timeouts;
  // transmissions of the next step that arrive before it has closed this
  // one wait in `early`.
  std::mutex mutex;
  std::condition_variable step_done;
  bool started = false;   // the first step announced
  bool complete = false;  // the open step's outcomes are all in; not closed yet
  std::vector<cas::Transmission> early;
  std::exception_ptr callback_error;  // an announcement that failed in the callback
  const std::set<std::uint32_t> lost_before(node.lost_ids.begin(), node.lost_ids.end());
  std::vector<std::uint32_t> live, lost_ids = node.lost_ids;
  for (std::uint32_t i = 0; i < n; ++i)
    if (!lost_before.count(i)) live.push_back(i);
  std::vector<std::uint32_t> reported = node.reported;  // outcomes recorded in the previous step
  std::vector<double> step_seconds;  // command written -> every outcome in
  auto step_start = std::chrono::steady_clock::now();
  cas_dds::RateLimitedLog junk;
  auto last_announce = std::chrono::steady_clock::now();
  auto announce = [&](std::uint32_t step, bool final) {
    cas::StepCommand cmd;
    cmd.step = step;
    cmd.reported_robots = reported;
    cmd.final = final;
    cmd.lost_robots = lost_ids;
    std::sort(cmd.lost_robots.begin(), cmd.lost_robots.end());
    const auto wire = cas_dds::to_wire(cmd);
    if (!command_writer.write(wire) || (final && !end_writer.write(wire)))
      throw std::runtime_error(fmt::format("could not publish the command of step {}", step));
    last_announce = std::chrono::steady_clock::now();
    cas_dds::trace::mark("cmd_tx", step, 0);
  };
  // Under `mutex`: if every live robot's outcome (and kept map) of the open
  // step is in, record the step's time and announce the next one, so the
  // robots work while this one is fused and written.
  auto complete_if_ready = [&] {
    if (complete || !started || !bs.ready_to_close(live)) return;
    complete = true;
    const std::uint32_t k = bs.open_step();
    cas_dds::trace::mark("ready", k, 0);
    reported = bs.reported();
    const auto now = std::chrono::steady_clock::now();
    step_seconds.push_back(std::chrono::duration<double>(now - step_start).count());
    step_start = now;
    if (k < static_cast<std::uint32_t>(s.steps)) announce(k + 1, false);
  };
  auto apply = [&](cas::Transmission t) {
    try {
      bs.on_transmission(std::move(t));
    } catch (const cas::InvalidMessage& e) {
      bs.count_rejected();
      junk.warn(std::string("dropped a malformed message: ") + e.what());
    }
  };
  cas_dds::Reader<cas_idl::Transmission> transmission_reader(
      p, cas_dds::topics::kTransmission, [&](const cas_idl::Transmission& w) {
        cas_dds::trace::mark("out_rx", w.report().step(), w.report().robot());
        cas::Transmission t = cas_dds::from_wire(cas_idl::Transmission(w));  // converted outside the lock
        {
          std::lock_guard<std::mutex> lock(mutex);
          if (!started || complete) {
            // A step's worth is n; far more is a flood (a hostile peer), not the protocol.
            if (early.size() < 16 * n + 256)
              early.push_back(std::move(t));
            else
              bs.count_rejected(), junk.warn("dropped a transmission: too many ahead of the open step");
            return;
          }
          apply(std::move(t));
          try {
            complete_if_ready();
          } catch (...) {
            callback_error = std::current_exception();
          }
          if (!complete && !callback_error) return;
        }
        step_done.notify_one();
      });

  p.enable();
  presence.start();
  // Robots lost before a restart of this node are not waited for again.
  const std::size_t expected = watched.size() - lost_before.size();
  spdlog::info("on domain {}: waiting for {} robots and the channel emulator", domain, n - lost_before.size());
  auto endpoints_missing = [&] {
    std::string out;
    // The robots read the step commands; the emulator only the run's end.
    if (command_writer.matched() < expected - 1)
      out += fmt::format("step commands reach {} of {} robots; ", command_writer.matched(), expected - 1);
    if (end_writer.matched() < 1) out += "the end of the run does not reach the channel emulator; ";
    if (transmission_reader.matched() < 1) out += "no transmissions from the channel emulator; ";
    return out;
  };
  auto all_ready = [&] {
    for (const auto& w : watched)
      if (!(w.role == "robot" && lost_before.count(w.id)) && !presence.ready(w)) return false;
    return true;
  };
  // A base station resumed after the last step only has summary.json left to write.
  const bool finished = bs.open_step() > static_cast<std::uint32_t>(s.steps);
  const bool ready = finished || cas_dds::wait_until(
      [&] {
        presence.throw_if_duplicate();
        return all_ready() && endpoints_missing().empty();
      },
      cas_dds::seconds_ms(opt.discovery_timeout_s));
  if (!ready) {
    if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
    const std::string who = presence.not_ready_description();
    spdlog::error("timed out after {} s waiting for: {}{}", opt.discovery_timeout_s, who.empty() ? "" : who + "; ",
                  endpoints_missing());
    return cas_dds::kExitFailure;
  }
  presence.ensure_unique(cas_dds::kDuplicateWindow);
  presence.set_ready();
  const double discovery_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("all {} robots and the channel emulator ready after {:.2f} s; running {} steps", n, discovery_s, s.steps);

  std::unique_ptr<cas::ResultsWriter> writer_ptr =
      restored ? std::make_unique<cas::ResultsWriter>(out_dir, /*flush_each_step=*/true, node.files)
               : std::make_unique<cas::ResultsWriter>(out_dir, /*flush_each_step=*/true);
  cas::ResultsWriter& writer = *writer_ptr;
  const auto step_timeout = cas_dds::seconds_ms(step_timeout_s);
  const auto run_start = std::chrono::steady_clock::now();
  // Restarts of the peers: each incarnation seen, and the restarted peers
  // whose step command must go out again once they are ready.
  std::map<PeerId, std::uint32_t> incarnations;
  for (const auto& w : watched) incarnations[w] = presence.incarnations(w);
  std::set<PeerId> to_reannounce;
  // Since when steps are announced again every second: the seconds after a
  // restart (of a peer, or of this node), when a command may have missed a
  // reader that was not matched yet, or a map may have died with a peer.
  auto last_rejoin = restored ? std::chrono::steady_clock::now() : std::chrono::steady_clock::time_point{};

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
  auto extra_json = [&](nlohmann::json extra) {
    extra["restarts"] = restarts_json(node.restarts, bs.duplicate_messages());
    if (checkpoints.enabled())
      extra["checkpoints"] = {{"seconds_median", checkpoints.median_save_seconds()},
                              {"seconds_max", checkpoints.max_save_seconds()}};
    return extra.dump();
  };

  const int first = static_cast<int>(bs.open_step());
  std::unique_lock<std::mutex> lock(mutex);
  // Applies what arrived while the step could not take it; may complete it.
  auto apply_early = [&] {
    std::vector<cas::Transmission> queued;
    queued.swap(early);
    for (auto& t : queued) apply(std::move(t));
    complete_if_ready();
  };
  if (first <= s.steps) {
    started = true;
    announce(static_cast<std::uint32_t>(first), false);
    step_start = std::chrono::steady_clock::now();
    apply_early();
  }
  for (int k = first; k <= s.steps; ++k) {
    cas_dds::note_progress();  // steps that close at once never poll interrupted()
    auto deadline = step_start + step_timeout;
    while (!complete) {
      if (callback_error) std::rethrow_exception(callback_error);
      if (cas_dds::interrupted()) return cas_dds::kExitInterrupted;
      presence.throw_if_duplicate();
      step_done.wait_for(lock, std::chrono::milliseconds(50), [&] { return complete || callback_error; });
      if (callback_error) std::rethrow_exception(callback_error);
      if (complete) break;
      const State em = presence.state(emulator);
      if (em == State::lost || (presence.incarnations(emulator) > 1 && !opt.resumable())) {
        const std::string why = em == State::lost
                                    ? fmt::format("no liveliness for more than {} s", opt.peer_grace_s)
                                    : std::string("it restarted, and a restarted emulator cannot rejoin a run "
                                                  "without --checkpoint-dir");
        spdlog::error("the channel emulator was lost at step {} ({})", k, why);
        writer.write_summary(s, bs, elapsed_s(), extra_json(nlohmann::json{{"aborted", "channel emulator lost"}}));
        return cas_dds::kExitFailure;
      }
      std::vector<std::uint32_t> gone, restarted;
      for (auto id : live) {
        const PeerId r{"robot", id};
        if (presence.state(r) == State::lost) gone.push_back(id);
        else if (presence.incarnations(r) > 1 && !opt.resumable()) restarted.push_back(id);
      }
      drop_lost(fmt::format("no liveliness for more than {} s", opt.peer_grace_s), gone);
      drop_lost("it restarted, and a restarted robot cannot rejoin a run without --checkpoint-dir", restarted);
      complete_if_ready();  // the robots still waited for may all be gone
      if (complete) break;
      if (opt.resumable()) {
        // A restarted peer rejoins: once it is ready it gets the open step
        // again (a volatile command does not reach a reader that was not
        // there), and so does everyone, every second the step waits while a
        // peer is away and for 10 s after a restart, in case a map or an
        // outcome died with a peer.
        bool waiting_for_peer = false;
        for (const auto& w : watched) {
          if (w.role == "robot" && std::find(live.begin(), live.end(), w.id) == live.end()) continue;
          const auto inc = presence.incarnations(w);
          if (inc > incarnations[w]) {
            incarnations[w] = inc;
            node.restarts[node_name(w)].push_back(static_cast<std::uint32_t>(k));
            to_reannounce.insert(w);
            spdlog::info("{} restarted at step {}: waiting for it to rejoin", w.to_string(), k);
          }
          if (!presence.ready(w)) waiting_for_peer = true;
        }
        const auto now = std::chrono::steady_clock::now();
        bool again = now - last_announce > std::chrono::seconds(1) &&
                     (waiting_for_peer || now - last_rejoin < std::chrono::seconds(10));
        for (auto it = to_reannounce.begin(); it != to_reannounce.end();)
          if (presence.ready(*it)) {
            spdlog::info("{} rejoined at step {}", it->to_string(), k);
            again = true;
            last_rejoin = now;
            it = to_reannounce.erase(it);
          } else {
            ++it;
          }
        if (again) announce(static_cast<std::uint32_t>(k), false);
        // A peer on its way back is bounded by the grace time, not by the
        // step deadline.
        if (waiting_for_peer) deadline = std::max(deadline, now + step_timeout);
      }
      if (std::chrono::steady_clock::now() > deadline) {
        std::vector<std::uint32_t> late;
        for (auto id : live)
          if (!bs.ready_to_close({id})) late.push_back(id);
        drop_lost(fmt::format("no outcome within the step deadline of {} s", step_timeout_s), late);
        complete_if_ready();
      }
    }
    // Every outcome is in and step k + 1 is announced (complete_if_ready):
    // fuse step k and write it, while the robots work.
    const cas::StepStatus st = bs.close_step();
    cas_dds::trace::mark("closed", static_cast<std::uint32_t>(k), 0);
    writer.write_step(st, bs.last_rows());
    cas_dds::trace::mark("written", static_cast<std::uint32_t>(k), 0);
    // Test hook point "step:K": step K is in the files, not in a checkpoint.
    checkpoints.crash_point("step", static_cast<std::uint32_t>(k));
    if (checkpoints.enabled()) {
      // Before step k + 1 can complete: the peers are never more than one
      // step ahead of the last checkpoint (robots keep their last two maps).
      node.reported = reported;
      node.lost_ids = lost_ids;
      node.files = writer.position();
      checkpoints.save(static_cast<std::uint32_t>(k), encode(node, bs));
    }
    if (k < s.steps) {
      complete = false;
      apply_early();
    }  // after the last step nothing more is applied
    lock.unlock();
    status_writer.write(cas_dds::to_wire(st));
    spdlog::debug("step {}: bound {:.4f}, error {:.4f}, {} connected", k, st.error_bound, st.empirical_error,
                  st.robots_connected);
    lock.lock();
  }
  const double run_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - run_start).count();
  if (!ended_before) {
    // Without the lock: the reader's callback applies nothing more, but takes it.
    lock.unlock();
    const int rc = end_run(opt, s, presence, watched, lost_ids, announce, node, checkpoints, step_timeout);
    lock.lock();
    if (rc != cas_dds::kExitOk) return rc;
    // The record that this run is over (step steps + 1): a base station
    // restarted from here on only writes the results again.
    if (checkpoints.enabled()) checkpoints.save(static_cast<std::uint32_t>(s.steps + 1), encode(node, bs));
    checkpoints.crash_point("finished");
  }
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
  writer.write_summary(s, bs, elapsed_s(), extra_json(extra));
  checkpoints.crash_point("summary");
  if (bs.duplicate_messages() > 0)
    spdlog::info("{} copies of messages already used were ignored (re-announced steps)", bs.duplicate_messages());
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
