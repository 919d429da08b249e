// End-to-end checks of cas_dds over the loopback profiles. Plain executable
// (no test framework, so dds/ stays self-contained); prints PASS/FAIL lines
// and "N passed, N failed", exits non-zero on any failure.
//
//   dds_selftest [--domain N] [--only domain|errors|convert|step|latched|lifetime|presence|big]
//
// Cross-process checks re-execute this binary (`--child ...`) with
// posix_spawn: samples between participants of one process are delivered
// intra-process and would not exercise the transports, and fork() is unsafe
// once Fast DDS threads run.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <iostream>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "cas_dds/convert.hpp"
#include "cas_dds/domain.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/participant.hpp"
#include "cas_dds/presence.hpp"
#include "cas_dds/types.hpp"

extern char** environ;

namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;
using namespace std::chrono_literals;

int g_domain = 0;
std::string shm_snapshot;  // `ls /dev/shm` at the start
int g_passed = 0;
int g_failed = 0;

void check(bool ok, const std::string& name, const std::string& detail = {}) {
  if (ok) {
    ++g_passed;
    std::cout << "PASS " << name << (detail.empty() ? "" : " (" + detail + ")") << std::endl;
  } else {
    ++g_failed;
    std::cout << "FAIL " << name << (detail.empty() ? "" : ": " + detail) << std::endl;
  }
}

template <class F>
bool throws(F f) {
  try {
    f();
  } catch (const std::exception&) {
    return true;
  }
  return false;
}

// Polls `pred` every 5 ms until true or timeout.
bool eventually(const std::function<bool()>& pred, milliseconds timeout) {
  const auto deadline = Clock::now() + timeout;
  while (!pred()) {
    if (Clock::now() > deadline) return false;
    std::this_thread::sleep_for(5ms);
  }
  return true;
}

// ---------------------------------------------------------------- children --
std::atomic<bool> g_stop{false};
extern "C" void on_term(int) { g_stop = true; }

// Lives until SIGTERM (clean exit) or 30 s.
void idle_until_stopped() {
  const auto deadline = Clock::now() + 30s;
  while (!g_stop && Clock::now() < deadline) std::this_thread::sleep_for(10ms);
}

cas_dds::Participant participant(const char* name) {
  cas_dds::Participant::Options o;
  o.name = name;
  return cas_dds::Participant(g_domain, o);
}

int child_presence(const std::string& role, std::uint32_t id) {
  auto p = participant("selftest_presence");
  cas_dds::Presence presence(p, {role, id}, {{"base", 0}}, cas_dds::Presence::Options{});
  try {
    presence.ensure_unique(1500ms);
  } catch (const std::exception& e) {
    std::cerr << "child " << role << " " << id << ": " << e.what() << std::endl;
    return 4;  // the duplicate check expects exactly this code
  }
  idle_until_stopped();
  return presence.duplicate().empty() ? 0 : 4;
}

int child_big(std::size_t floats) {
  auto p = participant("selftest_big");
  cas_dds::Writer<cas_idl::DeliveredMap> w(p, "selftest_big", cas_dds::profiles::kStep);
  if (!w.wait_for_matched(1, 10s)) return 5;
  cas_idl::DeliveredMap m;
  m.robot(7);
  m.step(1);
  m.amplitude(0.5);
  std::vector<float> soft(floats);
  for (std::size_t i = 0; i < floats; ++i) soft[i] = static_cast<float>(i) * 0.25f;
  m.soft(std::move(soft));
  if (!w.write(m)) return 6;
  if (!w.wait_for_acknowledgments(20s)) return 7;
  idle_until_stopped();  // stay matched until the parent has taken the sample
  return 0;
}

int run_child(int argc, char** argv) {
  signal(SIGTERM, on_term);
  const std::string kind = argv[2];
  if (kind == "presence" && argc >= 5) {
    return child_presence(argv[3], static_cast<std::uint32_t>(std::stoul(argv[4])));
  }
  if (kind == "big" && argc >= 4) return child_big(std::stoul(argv[3]));
  std::cerr << "unknown child " << kind << std::endl;
  return 2;
}

// The real path, so children show up as dds_selftest in ps (not "exe").
std::string self_path() {
  char buf[4096];
  const ssize_t n = ::readlink("/proc/self/exe", buf, sizeof buf - 1);
  if (n <= 0) throw std::runtime_error("readlink /proc/self/exe failed");
  return std::string(buf, static_cast<std::size_t>(n));
}

class Child {
 public:
  explicit Child(std::vector<std::string> args) {
    std::vector<std::string> all{self_path(), "--domain", std::to_string(g_domain), "--child"};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (auto& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid_, all[0].c_str(), nullptr, nullptr, argv.data(), environ) != 0) {
      throw std::runtime_error("posix_spawn failed");
    }
  }
  ~Child() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }
  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  void signal(int sig) { ::kill(pid_, sig); }
  // Exit code (128 + signal if killed); nullopt if still running at timeout.
  std::optional<int> wait(milliseconds timeout) {
    const auto deadline = Clock::now() + timeout;
    for (;;) {
      int status = 0;
      const pid_t r = ::waitpid(pid_, &status, WNOHANG);
      if (r == pid_) {
        pid_ = -1;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      if (Clock::now() > deadline) return std::nullopt;
      std::this_thread::sleep_for(10ms);
    }
  }
  int stop() {
    signal(SIGTERM);
    auto rc = wait(10s);
    return rc ? *rc : -1;
  }

 private:
  pid_t pid_ = -1;
};

// ------------------------------------------------------------------ checks --
void test_domain() {
  check(cas_dds::resolve_domain(7) == 7, "resolve_domain: --domain wins");
  setenv("CAS_DOMAIN", "12", 1);
  const bool env_ok = cas_dds::resolve_domain(std::nullopt) == 12;
  setenv("CAS_DOMAIN", "12x", 1);
  const bool bad_env = throws([] { cas_dds::resolve_domain(std::nullopt); });
  unsetenv("CAS_DOMAIN");
  check(env_ok, "resolve_domain: CAS_DOMAIN");
  check(bad_env, "resolve_domain: malformed CAS_DOMAIN throws");
  check(cas_dds::resolve_domain(std::nullopt) == 0, "resolve_domain: default 0");
  check(throws([] { cas_dds::resolve_domain(233); }), "resolve_domain: out of range throws");
}

void test_errors() {
  cas_dds::Participant::Options missing;
  missing.profiles_file = "/nonexistent/profiles.xml";
  check(throws([&] { cas_dds::Participant p(g_domain, missing); }),
        "Participant: missing profile file throws");
  cas_dds::Participant::Options bad_profile;
  bad_profile.participant_profile = "no_such_profile";
  check(throws([&] { cas_dds::Participant p(g_domain, bad_profile); }),
        "Participant: unknown participant profile throws");
  auto p = participant("selftest_errors");
  check(throws([&] { cas_dds::Writer<cas_idl::StepStatus> w(p, "selftest_err", "nope"); }),
        "Writer: unknown profile throws");
  cas_dds::Writer<cas_idl::StepStatus> w(p, "selftest_err", cas_dds::profiles::kStep);
  check(throws([&] { cas_dds::Reader<cas_idl::LinkReport> r(p, "selftest_err", "cas_step"); }),
        "Reader: topic reused with another type throws");
}

void test_convert() {
  cas::StepCommand sc{5, {1, 2, 9}, true, {4, 7}};
  auto sc2 = cas_dds::from_wire(cas_dds::to_wire(sc));
  check(sc2.step == 5 && sc2.reported_robots == sc.reported_robots && sc2.final && sc2.lost_robots == sc.lost_robots,
        "convert: StepCommand round trip");

  cas::DecisionMap dm{3, 8, {4, 5, 6}, {{0, 10}, {20, 3}}, {0xff, 0x01}};
  auto dm2 = cas_dds::from_wire(cas_dds::to_wire(dm));
  check(dm2.robot == 3 && dm2.step == 8 && dm2.poses == dm.poses && dm2.cells == dm.cells &&
            dm2.bits == dm.bits,
        "convert: DecisionMap round trip");
  cas::DecisionMap moved = dm;
  auto wire = cas_dds::to_wire(std::move(moved));
  auto back = cas_dds::from_wire(std::move(wire));
  check(back.bits == dm.bits && back.cells == dm.cells && wire.bits().empty(),
        "convert: DecisionMap moves vectors");

  cas::DeliveredMap del{2, 4, 1.5, {7}, {{3, 2}}, {0.5f, -1.25f}};
  auto del2 = cas_dds::from_wire(cas_dds::to_wire(del));
  check(del2.robot == 2 && del2.step == 4 && del2.amplitude == 1.5 && del2.poses == del.poses &&
            del2.cells == del.cells && del2.soft == del.soft,
        "convert: DeliveredMap round trip");

  cas::LinkReport lr{1, 2, 33, -71.5, true};
  auto lr2 = cas_dds::from_wire(cas_dds::to_wire(lr));
  check(lr2.robot == 1 && lr2.step == 2 && lr2.cell == 33 && lr2.power_db == -71.5 && lr2.kept,
        "convert: LinkReport round trip");

  cas::ChannelSurvey cs{{1, 100}, {-60.0, -80.5}};
  auto cs2 = cas_dds::from_wire(cas_dds::to_wire(cs));
  check(cs2.cells == cs.cells && cs2.power_db == cs.power_db, "convert: ChannelSurvey round trip");

  cas::StepStatus ss{9, 0.1, 0.05, 4, {2}};
  auto ss2 = cas_dds::from_wire(cas_dds::to_wire(ss));
  check(ss2.step == 9 && ss2.error_bound == 0.1 && ss2.empirical_error == 0.05 &&
            ss2.robots_connected == 4 && ss2.lost_robots == ss.lost_robots,
        "convert: StepStatus round trip");
}

void test_step_delivery() {
  auto a = participant("selftest_a");
  auto b = participant("selftest_b");
  std::mutex m;
  std::vector<std::pair<std::uint32_t, std::uint32_t>> got;  // (robot, step)
  cas_dds::Reader<cas_idl::DecisionMap> r(
      b, cas_dds::topics::kDecisionMap, [&](const cas_idl::DecisionMap& s) {
        std::lock_guard<std::mutex> lock(m);
        got.emplace_back(s.robot(), s.step());
      });
  cas_dds::Writer<cas_idl::DecisionMap> w(a, cas_dds::topics::kDecisionMap);
  check(w.wait_for_matched(1, 5s) && r.wait_for_matched(1, 5s), "step: writer/reader match");
  constexpr std::uint32_t kRobots = 4, kSteps = 50;
  bool all_written = true;
  for (std::uint32_t s = 1; s <= kSteps; ++s) {
    for (std::uint32_t rb = 0; rb < kRobots; ++rb) {
      all_written &= w.write(cas_dds::to_wire(cas::DecisionMap{rb, s, {s}, {{0, s}}, {1}}));
    }
  }
  const bool complete = eventually(
      [&] {
        std::lock_guard<std::mutex> lock(m);
        return got.size() >= kRobots * kSteps;
      },
      5s);
  // Keep-all per key: every (robot, step) arrives, and in step order per robot.
  bool ordered = true;
  {
    std::lock_guard<std::mutex> lock(m);
    std::vector<std::uint32_t> last(kRobots, 0);
    for (auto [rb, s] : got) {
      ordered &= rb < kRobots && s == last[rb] + 1;
      if (rb < kRobots) last[rb] = s;
    }
  }
  check(all_written && complete && ordered, "step: keyed keep-all delivers every sample in order",
        std::to_string(got.size()) + " samples");

  // take() path of a Reader without callback.
  cas_dds::Reader<cas_idl::StepStatus> polled(b, cas_dds::topics::kStepStatus);
  cas_dds::Writer<cas_idl::StepStatus> sw(a, cas_dds::topics::kStepStatus);
  sw.wait_for_matched(1, 5s);
  sw.write(cas_dds::to_wire(cas::StepStatus{3, 0.2, 0.1, 4, {}}));
  auto one = polled.take_one(2s);
  check(one && one->step() == 3, "step: take_one without callback");
}

void test_latched_late_joiner() {
  auto a = participant("selftest_survey_pub");
  cas_dds::Writer<cas_idl::ChannelSurvey> w(a, cas_dds::topics::kChannelSurvey);
  w.write(cas_dds::to_wire(cas::ChannelSurvey{{1, 2}, {-60.0, -61.0}}));
  w.write(cas_dds::to_wire(cas::ChannelSurvey{{5, 6, 7}, {-70.0, -71.0, -72.0}}));
  // A reader that appears after the writes gets the latest survey only.
  auto b = participant("selftest_survey_sub");
  cas_dds::Reader<cas_idl::ChannelSurvey> r(b, cas_dds::topics::kChannelSurvey);
  auto s = r.take_one(3s);
  check(s && s->cells().size() == 3 && s->power_db().back() == -72.0,
        "latched: late joiner gets the latest survey");
  check(!r.take_one(200ms), "latched: keep-last 1 replays only the latest");
}

void test_lifetime() {
  std::optional<cas_dds::Participant> p(participant("selftest_lifetime"));
  cas_dds::Writer<cas_idl::LinkReport> w(*p, cas_dds::topics::kLinkReport);
  p.reset();  // the writer keeps the DDS entities alive
  check(w.write(cas_dds::to_wire(cas::LinkReport{1, 1, 1, -50.0, true})),
        "lifetime: writer outlives its Participant object");
}

// Watched robots whose process is alive now (starting or ready).
std::size_t alive_robots(const cas_dds::Presence& p) {
  return p.in_state(cas_dds::Presence::State::starting).size() + p.in_state(cas_dds::Presence::State::ready).size();
}

void test_presence_and_liveliness() {
  auto base = participant("selftest_base");
  std::mutex m;
  std::vector<std::pair<cas_dds::PeerId, Clock::time_point>> lost_at;
  constexpr int kRobots = 6;
  std::vector<cas_dds::PeerId> watched;
  for (std::uint32_t i = 0; i < kRobots; ++i) watched.push_back({"robot", i});
  cas_dds::Presence::Options options;
  options.grace = 1500ms;
  cas_dds::Presence presence(base, {"base", 0}, watched, options, [&](const cas_dds::PeerId& id, bool joined) {
    if (joined) return;
    std::lock_guard<std::mutex> lock(m);
    lost_at.emplace_back(id, Clock::now());
  });

  // More processes than the default maxInitialPeersRange (4): unicast discovery
  // must still connect every pair.
  std::vector<std::unique_ptr<Child>> robots;
  for (int i = 0; i < kRobots; ++i) {
    robots.push_back(std::make_unique<Child>(
        std::vector<std::string>{"presence", "robot", std::to_string(i)}));
  }
  const auto t0 = Clock::now();
  const bool all = eventually([&] { return alive_robots(presence) == kRobots; }, 15s);
  const auto join_ms = std::chrono::duration_cast<milliseconds>(Clock::now() - t0).count();
  check(all, "presence: base sees " + std::to_string(kRobots) + " robot processes",
        std::to_string(join_ms) + " ms; " + std::to_string(alive_robots(presence)) + " seen");

  // Let every robot finish its own ensure_unique() window (1.5 s) first: the
  // newcomer claiming robot 3 must be the one that fails.
  std::this_thread::sleep_for(1600ms);
  Child dup({"presence", "robot", "3"});
  auto dup_rc = dup.wait(10s);
  check(dup_rc && *dup_rc == 4, "presence: duplicate robot id detected by the newcomer",
        dup_rc ? "exit " + std::to_string(*dup_rc) : "still running");
  std::this_thread::sleep_for(300ms);
  check(alive_robots(presence) == kRobots && presence.incarnations({"robot", 3}) == 1,
        "presence: duplicate's exit leaves robot 3 present, as the same incarnation",
        std::to_string(alive_robots(presence)) + " robots");
  // The incumbent robot 3 usually sees the newcomer too (it exits 4 on
  // SIGTERM then), but not always: the newcomer may exit before its Hello
  // reached the incumbent. Only the newcomer's detection is guaranteed (the
  // incumbent's Hello is latched).
  const int r3 = robots[3]->stop();
  check(r3 == 0 || r3 == 4, "presence: incumbent robot exits cleanly",
        r3 == 4 ? "it saw the duplicate too" : "exit " + std::to_string(r3));
  check(eventually([&] { return alive_robots(presence) == kRobots - 1; }, 2s),
        "presence: cleanly exited robot noticed at once");
  check(presence.state({"robot", 3}) == cas_dds::Presence::State::lapsed &&
            eventually([&] { return presence.state({"robot", 3}) == cas_dds::Presence::State::lost; }, 3s),
        "presence: a gone robot counts as lost only after the grace time");

  // SIGSTOP for less than the grace time past the lease: a lapse, then back.
  robots[2]->signal(SIGSTOP);
  const bool lapsed = eventually([&] { return presence.state({"robot", 2}) == cas_dds::Presence::State::lapsed; }, 3s);
  robots[2]->signal(SIGCONT);
  const bool back = eventually([&] { return presence.state({"robot", 2}) == cas_dds::Presence::State::starting; }, 3s);
  check(lapsed && back && presence.incarnations({"robot", 2}) == 1,
        "presence: a paused robot lapses, and comes back within the grace time");

  // SIGKILL: noticed through the writer's liveliness lease (1 s).
  {
    std::lock_guard<std::mutex> lock(m);
    lost_at.clear();
  }
  const auto kill_time = Clock::now();
  robots[1]->signal(SIGKILL);
  robots[1]->wait(5s);
  long lag_ms = -1;
  eventually(
      [&] {
        std::lock_guard<std::mutex> lock(m);
        for (auto& [id, t] : lost_at) {
          if (id.role == "robot" && id.id == 1) {
            lag_ms = static_cast<long>(
                std::chrono::duration_cast<milliseconds>(t - kill_time).count());
            return true;
          }
        }
        return false;
      },
      6s);
  check(lag_ms >= 0 && lag_ms < 2000, "presence: SIGKILLed robot's liveliness lapses within 2 s",
        std::to_string(lag_ms) + " ms after the kill");
  check(alive_robots(presence) == kRobots - 2, "presence: remaining robots still present",
        std::to_string(alive_robots(presence)) + " robots");
  // A restart with the same identity: a new incarnation, alive again.
  robots[1] = std::make_unique<Child>(std::vector<std::string>{"presence", "robot", "1"});
  check(eventually([&] { return presence.incarnations({"robot", 1}) == 2 && alive_robots(presence) == kRobots - 1; }, 10s),
        "presence: a restarted robot is a second incarnation",
        std::to_string(presence.incarnations({"robot", 1})) + " incarnations");
  for (int i : {0, 1, 2, 4, 5}) {
    const int rc = robots[i]->stop();
    if (rc != 0) check(false, "presence: robot " + std::to_string(i) + " exit", std::to_string(rc));
  }
  check(eventually([&] { return alive_robots(presence) == 0; }, 2s),
        "presence: all robots gone after stop");
  check(presence.not_ready_description().find("robot 0 (") == 0, "presence: not-ready description names robots",
        presence.not_ready_description());
}

// Many instances of a keyed topic (one per robot of a large team): none may
// be refused by a QoS resource limit (Fast DDS's default is 10 instances).
void test_many_instances() {
  auto a = participant("selftest_instances_w");
  auto b = participant("selftest_instances_r");
  std::mutex mu;
  std::set<std::uint32_t> robots_seen;
  std::size_t samples = 0;
  cas_dds::Reader<cas_idl::LinkReport> r(b, "selftest_instances", cas_dds::profiles::kStep,
                                         [&](const cas_idl::LinkReport& s) {
                                           std::lock_guard<std::mutex> lock(mu);
                                           robots_seen.insert(s.robot());
                                           ++samples;
                                         });
  cas_dds::Writer<cas_idl::LinkReport> w(a, "selftest_instances", cas_dds::profiles::kStep);
  check(w.wait_for_matched(1, 5s), "instances: writer/reader match");
  constexpr std::uint32_t kInstances = 300, kPerInstance = 20;  // beyond 10 instances, 5000 samples
  // One round of all instances at a time, as a step of a large team would
  // send them (an unpaced burst of thousands is a throughput test, not this).
  std::size_t refused = 0;
  for (std::uint32_t k = 0; k < kPerInstance; ++k) {
    for (std::uint32_t i = 0; i < kInstances; ++i)
      refused += w.write(cas_dds::to_wire(cas::LinkReport{i, k, 0, -50.0, true})) ? 0 : 1;
    w.wait_for_acknowledgments(5s);
  }
  const bool all = eventually(
      [&] {
        std::lock_guard<std::mutex> lock(mu);
        return samples == kInstances * kPerInstance;
      },
      30s);
  std::lock_guard<std::mutex> lock(mu);
  check(all && refused == 0 && robots_seen.size() == kInstances && cas_dds::middleware_losses() == 0,
        "instances: 300 keyed instances x 20 samples, none refused",
        std::to_string(samples) + " samples, " + std::to_string(robots_seen.size()) + " instances, " +
            std::to_string(cas_dds::middleware_losses()) + " losses");
}

void test_big_samples() {
  auto p = participant("selftest_big_sub");
  for (std::size_t floats : {std::size_t{16000}, std::size_t{100000}, std::size_t{400000}}) {
    cas_dds::Reader<cas_idl::DeliveredMap> r(p, "selftest_big", cas_dds::profiles::kStep);
    Child c({"big", std::to_string(floats)});
    auto s = r.take_one(20s);
    bool intact = s && s->soft().size() == floats;
    for (std::size_t i = 0; intact && i < floats; i += 997) {
      intact = s->soft()[i] == static_cast<float>(i) * 0.25f;
    }
    const int rc = c.stop();
    check(intact && rc == 0,
          "big sample across processes: " + std::to_string(floats * 4 / 1000) + " KB",
          "child exit " + std::to_string(rc));
  }
}

}  // namespace

int main(int argc, char** argv) {
  std::optional<int> cli_domain;
  std::string only;  // --only NAME runs one group of checks
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::strcmp(argv[i], "--domain") == 0) cli_domain = std::atoi(argv[i + 1]);
    if (std::strcmp(argv[i], "--only") == 0) only = argv[i + 1];
  }
  try {
    g_domain = cas_dds::resolve_domain(cli_domain);
    if (argc >= 5 && std::strcmp(argv[3], "--child") == 0) {
      // argv: exe --domain N --child KIND ARGS...
      return run_child(argc - 2, argv + 2);
    }
    // What /dev/shm holds now: at the end only files created since, and
    // used by no live process, are removed (other tests may be running).
    shm_snapshot = "/tmp/cas_selftest_shm_" + std::to_string(::getpid());
    if (std::system(("ls /dev/shm > " + shm_snapshot + " 2>/dev/null").c_str()) != 0) shm_snapshot.clear();
    const std::vector<std::pair<std::string, void (*)()>> tests{
        {"domain", test_domain},     {"errors", test_errors},
        {"convert", test_convert},   {"step", test_step_delivery},
        {"latched", test_latched_late_joiner}, {"lifetime", test_lifetime},
        {"presence", test_presence_and_liveliness}, {"instances", test_many_instances},
        {"big", test_big_samples}};
    for (const auto& [name, fn] : tests) {
      if (only.empty() || only == name) fn();
    }
  } catch (const std::exception& e) {
    check(false, "unexpected exception", e.what());
  }
  // The SIGKILLed children leave shared-memory files in /dev/shm (theirs and
  // their peers'); the cleaner removes only files no live process holds.
  if ((only.empty() || only == "presence") && !shm_snapshot.empty()) {
    const std::string cmd = std::string(CAS_DDS_SHM_CLEAN) + " --new-since " + shm_snapshot;
    if (std::system(cmd.c_str()) != 0) {
      std::cout << "note: " << CAS_DDS_SHM_CLEAN << " failed; /dev/shm may hold stale files\n";
    }
    std::remove(shm_snapshot.c_str());
  }
  std::cout << g_passed << " passed, " << g_failed << " failed" << std::endl;
  return g_failed == 0 ? 0 : 1;
}
