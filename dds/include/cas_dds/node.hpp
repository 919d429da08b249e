// What every DDS node of the system shares: the common command line, logging
// with time and role, a thread-safe inbox for samples that arrive on Fast DDS
// threads, signal handling, and waiting with a deadline and a clear message.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <deque>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "cas/config.hpp"
#include "cas_dds/exit_codes.hpp"
#include "cas_dds/participant.hpp"
#include "cas_dds/presence.hpp"

namespace cas_dds {


// How long after its presence started a node listens for a duplicate of its
// identity before it announces itself ready (Presence::ensure_unique; longer
// when finding its own peers took longer). On loopback a peer's Hello
// arrives within tens of milliseconds; a duplicate found later is still
// refused (exit 3) as soon as it is seen.
inline constexpr std::chrono::milliseconds kDuplicateWindow{100};

// How long a node that has ended the run waits for the base station to
// acknowledge its goodbye (Presence::set_finished) before it exits anyway.
inline constexpr std::chrono::milliseconds kGoodbyeTimeout{2000};

// Flags every node takes.
struct NodeOptions {
  std::string scenario_path;
  std::optional<int> domain;
  std::optional<std::uint64_t> seed;
  std::vector<std::string> sets;
  std::string profiles;  // XML profiles file (default: env, then loopback.xml)
  // --discovery-server HOST[:PORT][,...]: be a Discovery Server CLIENT.
  // Unset: $CAS_DISCOVERY_SERVER if set and not empty, else the profile's
  // discovery. Given as "" (--discovery-server ''): the profile's discovery,
  // whatever CAS_DISCOVERY_SERVER says. (Fast DDS itself turns a participant
  // with the profiles' SIMPLE discovery into a client when
  // ROS_DISCOVERY_SERVER is set; an explicit server list here wins over it.)
  std::optional<std::string> discovery_server;
  double discovery_timeout_s = 30.0;
  // --heartbeat FILE (default $CAS_HEARTBEAT; empty: none): a file whose
  // modification time interrupted() renews about once a second, so a health
  // check can tell a node whose loops run from a stuck one.
  std::string heartbeat;
  // --peer-grace: how long a peer whose liveliness lapsed may take to come
  // back before it counts as lost (see presence.hpp for the whole rule).
  double peer_grace_s = 2.0;
  // --stall-timeout: the watchdog's limit (start_stall_watchdog); 0 = off.
  double stall_timeout_s = 120.0;
  // --teardown-timeout: how long the middleware's teardown may take once the
  // node's outcome is decided (teardown_guarded); 0 = no limit.
  double teardown_timeout_s = 10.0;
  // --security DIR (default $CAS_SECURITY; empty: none): DDS-Security with
  // the files of this node's identity in DIR (scripts/make_pki.sh; see
  // security.hpp). The participant name is the identity.
  std::string security;
  // --checkpoint-dir DIR: write this node's checkpoint there after every
  // step (checkpointer.hpp), and let peers that restart rejoin the run
  // instead of counting as lost. Empty: no checkpoints, a restart is a loss.
  std::string checkpoint_dir;
  // --resume: continue the run from this node's checkpoint in
  // --checkpoint-dir (from step 1 if there is none yet).
  bool resume = false;
  bool resumable() const { return !checkpoint_dir.empty(); }
  bool verbose = false, quiet = false;

  void add_to(CLI::App& app);
  // The scenario with --seed / --set applied. Throws cas::ConfigError.
  cas::Scenario load() const;
  // The domain (--domain, else $CAS_DOMAIN, else 0). Throws std::invalid_argument.
  int resolved_domain() const;
  // The Discovery Servers to join (empty: none), from --discovery-server,
  // else $CAS_DISCOVERY_SERVER. Throws std::invalid_argument naming the flag
  // or variable on a bad list (see cas_dds::parse_discovery_servers).
  std::vector<DiscoveryServer> resolved_discovery_servers() const;
  // This node's participant, named `name`, with the chosen profiles and,
  // if any, Discovery Servers (logged at info level) and the DDS-Security
  // identity `name` (--security; bad files throw std::invalid_argument), in the DDS partition
  // of the run of `s` (run_partition), sized for its team. It starts
  // disabled: the node creates its endpoints, then calls enable() and
  // Presence::start().
  Participant participant(const std::string& name, const cas::Scenario& s) const;
  // Presence options for a run of `s`: its run id and --peer-grace.
  Presence::Options presence_options(const cas::Scenario& s) const;
};

// The DDS partition of the run of `s`: "cas_" + cas::run_id(s).
std::string run_partition(const cas::Scenario& s);

// Logs at most `burst` messages, then at most one per `period` with the
// number suppressed since, so that a flood of junk samples cannot grow a log
// without bound. Thread-safe.
class RateLimitedLog {
 public:
  explicit RateLimitedLog(std::size_t burst = 10, std::chrono::milliseconds period = std::chrono::seconds(1))
      : burst_(burst), period_(period) {}
  void warn(const std::string& message);

 private:
  std::mutex mutex_;
  std::size_t burst_;
  std::chrono::milliseconds period_;
  std::uint64_t total_ = 0, suppressed_ = 0;
  std::chrono::steady_clock::time_point last_{};
};

// Sets up the global logger: "[time] [role] level: message" on stderr.
void init_logging(const std::string& role, bool verbose, bool quiet);

// SIGINT / SIGTERM set a flag that the node's loops poll; SIGCONT (the
// process was stopped and continued) sets another. Polling interrupted()
// also renews the --heartbeat file (at most once a second).
void install_signal_handlers();
// Ends the process with `rc` once a node's run is over and its participants
// are deleted: flushes spdlog's, Fast DDS's and stdio's output, then leaves
// without the static destructors, whose DomainParticipantFactory destructor
// sleeps 100 ms (Fast DDS 2.9) at every node's exit (the last node's exit ends
// a distributed run). Under a sanitizer it returns `rc` instead, so that the
// leak check at exit still runs.
int exit_after_run(int rc);
bool interrupted();
// Marks that the node's loops ran (interrupted() does too; call it where a
// long computation runs without polling). Renews the --heartbeat file.
void note_progress();

// Switches every thread of the process, and every thread created from then
// on, to Linux's SCHED_BATCH policy (any user may): its wake-ups then do not preempt
// the thread running on the core, they wait for it to block or for the next
// tick. For a robot, woken with every other robot by one step command: the
// first one woken no longer interrupts the base station's sending of the
// command to the others (measured: the step 5-10 % shorter at 3 robots). Its
// share of the CPU is unchanged. False (and a warning) if refused.
bool use_batch_scheduling();
// A thread that ends the process with kExitFailure, after logging why, once
// nothing has called note_progress() / interrupted() for `limit_s` seconds:
// a call into the middleware that never returns (a deadlock) must not leave
// a node hanging for ever. Time spent stopped (SIGSTOP) does not count.
// limit_s <= 0: no watchdog.
void start_stall_watchdog(double limit_s);
// The node's outcome `rc` is decided and what is left is tearing down its
// DDS entities: returns rc, after starting a thread that ends the process
// with rc (logging a warning) if it is still alive `limit_s` seconds later
// (set_teardown_limit; 0 = no limit). Fast DDS 2.9 can deadlock deleting
// readers, writers or the participant while its own threads remove a peer
// whose lease ended (eProsima/Fast-DDS#6193, #6502: ResourceEvent's timer
// queue against PDP's liveliness check); seen once in 335 nodes' ends, a
// robot whose run had ended well, under load, after its base station was
// killed and restarted. Every result and message is out by then, so the
// outcome stands. Call it in the return statement, before the locals that
// hold the entities are destroyed. Test hook: CAS_TEST_HANG_IN_TEARDOWN=NODE
// (the logger's name, e.g. robot_1; a comma-separated list) blocks that
// node here for ever, as a deadlock would.
int teardown_guarded(int rc);
void set_teardown_limit(double limit_s);
// True once after each SIGCONT: the process was stopped (SIGSTOP, Ctrl-Z)
// for an unknown time, and its peers may have declared it lost meanwhile.
bool take_continued();

// A queue filled by Fast DDS callbacks, drained by the node's thread.
template <class T>
class Inbox {
 public:
  void push(T v) {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      items_.push_back(std::move(v));
    }
    cv_.notify_all();
  }
  // All queued items (possibly none after `timeout`).
  std::vector<T> drain(std::chrono::milliseconds timeout) {
    std::unique_lock<std::mutex> lock(mutex_);
    cv_.wait_for(lock, timeout, [&] { return !items_.empty(); });
    std::vector<T> out(std::make_move_iterator(items_.begin()), std::make_move_iterator(items_.end()));
    items_.clear();
    return out;
  }

 private:
  std::mutex mutex_;
  std::condition_variable cv_;
  std::deque<T> items_;
};

// Polls `ready` every kPhasePollPeriod (2 ms) until it is true (returns true), the deadline
// passes or a signal arrives (returns false).
bool wait_until(const std::function<bool()>& ready, std::chrono::milliseconds timeout);
// A node's start-up wait: wait_until `ready` for `timeout_s`, refusing a
// duplicate identity meanwhile (throws DuplicateIdentity). nullopt once
// ready; else logs "timed out after S s waiting for: <missing()>" and
// returns kExitFailure (kExitInterrupted when interrupted).
std::optional<int> await_ready(const Presence& presence, double timeout_s, const std::function<bool()>& ready,
                               const std::function<std::string()>& missing);

// A node's last check before it exits 0: kExitOk, or, if Fast DDS refused
// or lost any sample during the run (middleware_losses()), an error line
// and kExitFailure.
int exit_code_after_losses();

inline std::chrono::milliseconds seconds_ms(double s) {
  return std::chrono::milliseconds(static_cast<long long>(s * 1000.0));
}

}  // namespace cas_dds
