#include "cas_dds/node.hpp"

#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>

#include <fastdds/dds/log/Log.hpp>

#include <fcntl.h>
#include <sched.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <csignal>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sstream>
#include <thread>

#include "cas/run_id.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/peer.hpp"
#include "cas_dds/trace.hpp"

namespace cas_dds {
namespace {
std::atomic<bool> g_interrupted{false};
std::atomic<bool> g_continued{false};
extern "C" void on_signal(int) { g_interrupted.store(true); }

// The heartbeat file (set once, while parsing) and when it was last renewed.
std::string g_heartbeat;
std::atomic<std::int64_t> g_last_beat_ms{-1000000};

// Renews the file's modification time, creating it if needed; false on failure.
bool touch(const std::string& path) {
  if (::utimensat(AT_FDCWD, path.c_str(), nullptr, 0) == 0) return true;
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_CLOEXEC, 0644);
  if (fd < 0) return false;
  ::close(fd);
  return true;
}

void beat() {
  if (g_heartbeat.empty()) return;
  const std::int64_t now = std::chrono::duration_cast<std::chrono::milliseconds>(
                               std::chrono::steady_clock::now().time_since_epoch())
                               .count();
  std::int64_t last = g_last_beat_ms.load(std::memory_order_relaxed);
  if (now - last < 1000 || !g_last_beat_ms.compare_exchange_strong(last, now)) return;
  touch(g_heartbeat);
}
// When the node's loops last ran (steady-clock ms; 0 = "just now", set by
// the SIGCONT handler so that a long stop is not mistaken for a stall).
std::atomic<std::int64_t> g_last_progress_ms{0};
std::int64_t steady_ms() {
  return std::chrono::duration_cast<std::chrono::milliseconds>(std::chrono::steady_clock::now().time_since_epoch())
      .count();
}
extern "C" void on_continue(int) {
  g_continued.store(true);
  g_last_progress_ms.store(0);
}
}  // namespace

bool use_batch_scheduling() {
  sched_param param{};
  param.sched_priority = 0;
  // Every thread that exists already (this one, the watchdog): threads
  // created later inherit their creator's policy.
  bool ok = true;
  std::error_code ec;
  for (const auto& task : std::filesystem::directory_iterator("/proc/self/task", ec)) {
    const pid_t tid = static_cast<pid_t>(std::atol(task.path().filename().c_str()));
    if (tid > 0 && ::sched_setscheduler(tid, SCHED_BATCH, &param) != 0 && errno != ESRCH) ok = false;
  }
  if (ok && !ec) return true;
  spdlog::warn("could not switch to SCHED_BATCH scheduling ({}); running with the default policy",
               ec ? ec.message() : std::strerror(errno));
  return false;
}

void note_progress() {
  g_last_progress_ms.store(steady_ms(), std::memory_order_relaxed);
  beat();
}

void start_stall_watchdog(double limit_s) {
  if (limit_s <= 0) return;
  note_progress();
  std::thread([limit_ms = static_cast<std::int64_t>(limit_s * 1000.0)] {
    std::int64_t woke = steady_ms();
    for (;;) {
      std::this_thread::sleep_for(std::chrono::milliseconds(250));
      std::int64_t last = g_last_progress_ms.load();
      const std::int64_t now = steady_ms();
      // Continued after a stop (the handler's mark), or this thread itself
      // was not scheduled for a second (stopped before the handler ran, or
      // starved): the other threads get the same chance to run again.
      const bool was_stopped = last == 0 || now - woke > 1000;
      woke = now;
      if (was_stopped) {
        g_last_progress_ms.compare_exchange_strong(last, now);
        continue;
      }
      if (now - last <= limit_ms) continue;
      spdlog::critical("the node's loops have not run for {:.1f} s (a call into the middleware that never "
                       "returned?): exiting (--stall-timeout {} s)",
                       (now - last) / 1000.0, limit_ms / 1000.0);
      spdlog::default_logger()->flush();
      std::_Exit(kExitFailure);
    }
  }).detach();
}

namespace {
std::atomic<std::int64_t> g_teardown_limit_ms{10000};
}  // namespace

void set_teardown_limit(double limit_s) {
  g_teardown_limit_ms.store(static_cast<std::int64_t>(std::max(0.0, limit_s) * 1000.0));
}

int teardown_guarded(int rc) {
  const std::int64_t limit_ms = g_teardown_limit_ms.load();
  if (limit_ms > 0) {
    std::thread([rc, limit_ms] {
      std::this_thread::sleep_for(std::chrono::milliseconds(limit_ms));
      spdlog::warn("the middleware's teardown did not end within {:.1f} s (a Fast DDS deadlock at exit; the "
                   "run's outcome is decided): exiting with status {} (--teardown-timeout)",
                   limit_ms / 1000.0, rc);
      if (auto logger = spdlog::default_logger()) logger->flush();
      std::fflush(nullptr);
      std::_Exit(rc);
    }).detach();
  }
  if (const char* env = std::getenv("CAS_TEST_HANG_IN_TEARDOWN"); env != nullptr && spdlog::default_logger()) {
    std::stringstream list(env);
    std::string name;
    while (std::getline(list, name, ','))
      if (name == spdlog::default_logger()->name()) {
        spdlog::info("CAS_TEST_HANG_IN_TEARDOWN: {} blocks in its teardown", name);
        for (;;) std::this_thread::sleep_for(std::chrono::seconds(1));
      }
  }
  return rc;
}

void NodeOptions::add_to(CLI::App& app) {
  app.add_option("--scenario", scenario_path, "scenario YAML file")->required();
  app.add_option("--domain", domain, "DDS domain id (default: $CAS_DOMAIN, else 0)");
  app.add_option("--seed", seed, "override the scenario seed");
  app.add_option("--set", sets, "override a scenario key: --set channel.xi_db=6")->take_all();
  app.add_option("--profiles", profiles, "Fast DDS XML profiles (default: $FASTRTPS_DEFAULT_PROFILES_FILE, else loopback)");
  app.add_option("--discovery-server", discovery_server,
                 "be a Fast DDS Discovery Server client of HOST[:PORT][,HOST[:PORT]...] (entry i = server "
                 "started with `fastdds discovery -i i`; default: $CAS_DISCOVERY_SERVER, else the profile's "
                 "discovery; '' = the profile's discovery, ignoring $CAS_DISCOVERY_SERVER)");
  app.add_option("--discovery-timeout", discovery_timeout_s, "seconds to wait for the other nodes")
      ->check(CLI::PositiveNumber);
  app.add_option("--heartbeat", heartbeat,
                 "touch FILE about once a second while the node runs, for health checks (default: $CAS_HEARTBEAT)")
      ->envname("CAS_HEARTBEAT")
      ->check([](const std::string& f) {
        return f.empty() || touch(f) ? std::string() : "cannot write the heartbeat file " + f + ": " + std::strerror(errno);
      })
      ->each([](const std::string& f) { g_heartbeat = f; });
  app.add_option("--peer-grace", peer_grace_s,
                 "seconds a peer whose liveliness lapsed may take to come back before it counts as lost")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--stall-timeout", stall_timeout_s,
                 "seconds the node's loops may stay still (a blocked middleware call) before it exits with "
                 "status 1; 0 = never")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--teardown-timeout", teardown_timeout_s,
                 "seconds the middleware's teardown may take once the node's outcome is decided, before the "
                 "process exits with that outcome anyway (a Fast DDS deadlock at exit); 0 = no limit")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--security", security,
                 "DDS-Security: authenticate, encrypt and obey the permissions with this node's files in DIR "
                 "(made by scripts/make_pki.sh; default: $CAS_SECURITY, else none)")
      ->envname("CAS_SECURITY");
  app.add_option("--checkpoint-dir", checkpoint_dir,
                 "write this node's checkpoint to DIR/<node>.ckpt after every step, and let restarted peers rejoin");
  app.add_flag("--resume", resume, "continue the run from this node's checkpoint in --checkpoint-dir");
  app.add_flag("--verbose", verbose, "log every step");
  app.add_flag("--quiet", quiet, "log warnings and errors only");
}

cas::Scenario NodeOptions::load() const {
  std::vector<std::string> overrides = sets;
  if (seed) overrides.push_back("seed=" + std::to_string(*seed));
  return cas::load_scenario(scenario_path, overrides);
}

int NodeOptions::resolved_domain() const { return resolve_domain(domain); }

std::vector<DiscoveryServer> NodeOptions::resolved_discovery_servers() const {
  if (discovery_server) {
    if (discovery_server->empty()) return {};
    return parse_discovery_servers(*discovery_server, "--discovery-server");
  }
  // An empty variable counts as unset, so that a launcher (docker-compose:
  // CAS_DISCOVERY_SERVER=${CAS_DISCOVERY_SERVER:-}) can always pass it.
  const char* env = std::getenv("CAS_DISCOVERY_SERVER");
  if (env == nullptr || *env == '\0') return {};
  return parse_discovery_servers(env, "CAS_DISCOVERY_SERVER");
}

std::string run_partition(const cas::Scenario& s) { return "cas_" + cas::run_id(s); }

Participant NodeOptions::participant(const std::string& name, const cas::Scenario& s) const {
  Participant::Options po;
  po.name = name;
  po.profiles_file = profiles;
  po.discovery_servers = resolved_discovery_servers();
  po.partition = run_partition(s);
  // The base station, the channel emulator and the robots.
  po.expected_participants = static_cast<int>(s.robots.size()) + 2;
  po.start_disabled = true;  // the node enables it once its endpoints exist
  if (!security.empty()) po.security = SecurityFiles::in_folder(security, name, "--security");
  po.fresh_participant_id = resume;  // see Participant::Options
  Participant p(resolved_domain(), po);
  spdlog::info("run {} (partition {}) on domain {}", cas::run_id(s), po.partition, p.domain());
  if (po.security) spdlog::info("DDS-Security: identity {}, files in {}", name, security);
  if (!po.discovery_servers.empty()) {
    std::string list;
    for (const auto& s : po.discovery_servers) list += (list.empty() ? "" : ", ") + s.to_string();
    spdlog::info("discovery: client of discovery server {}; profiles {}", list, p.profiles_file());
  }
  return p;
}

Presence::Options NodeOptions::presence_options(const cas::Scenario& s) const {
  Presence::Options o;
  o.run_id = cas::run_id(s);
  o.grace = seconds_ms(peer_grace_s);
  return o;
}

void RateLimitedLog::warn(const std::string& message) {
  std::lock_guard<std::mutex> lock(mutex_);
  ++total_;
  const auto now = std::chrono::steady_clock::now();
  if (total_ <= burst_) {
    spdlog::warn("{}", message);
    last_ = now;
    return;
  }
  if (now - last_ < period_) {
    ++suppressed_;
    return;
  }
  spdlog::warn("{} ({} similar messages suppressed, {} in all)", message, suppressed_, total_);
  suppressed_ = 0;
  last_ = now;
}


void init_logging(const std::string& role, bool verbose, bool quiet) {
  auto logger = spdlog::stderr_color_mt(role);
  logger->set_pattern("[%H:%M:%S.%e] [%n] %l: %v");
  logger->set_level(verbose ? spdlog::level::debug : quiet ? spdlog::level::warn : spdlog::level::info);
  spdlog::set_default_logger(logger);
}

void install_signal_handlers() {
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  std::signal(SIGCONT, on_continue);
}

int exit_after_run(int rc) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  return rc;
#else
  trace::flush();
  if (auto logger = spdlog::default_logger()) logger->flush();
  eprosima::fastdds::dds::Log::Flush();  // Fast DDS logs from its own thread: the e2e tests read every warning
  std::fflush(nullptr);
  std::_Exit(rc);
#endif
}

bool take_continued() { return g_continued.exchange(false); }

bool interrupted() {
  note_progress();
  return g_interrupted.load();
}

bool wait_until(const std::function<bool()>& ready, std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    if (ready()) return true;
    if (interrupted() || std::chrono::steady_clock::now() >= deadline) return false;
    std::this_thread::sleep_for(kPhasePollPeriod);
  }
}

std::optional<int> await_ready(const Presence& presence, double timeout_s, const std::function<bool()>& ready,
                               const std::function<std::string()>& missing) {
  const bool ok = wait_until(
      [&] {
        presence.throw_if_duplicate();
        return ready();
      },
      seconds_ms(timeout_s));
  if (ok) return std::nullopt;
  if (interrupted()) return kExitInterrupted;
  spdlog::error("timed out after {} s waiting for: {}", timeout_s, missing());
  return kExitFailure;
}

int exit_code_after_losses() {
  if (middleware_losses() == 0) return kExitOk;
  spdlog::error("Fast DDS refused or lost {} sample(s) during the run (see the errors above)", middleware_losses());
  return kExitFailure;
}

}  // namespace cas_dds
