// Round-trip benchmark of a reliable DecisionMap sample between two processes.
//
//   dds_pingpong --role both [--domain N] [--samples N] [--size BYTES]
//   dds_pingpong --role pong --domain 5 &   dds_pingpong --role ping --domain 5
//
// `ping` writes a sample on cas_bench_ping, `pong` takes it and writes it back
// on cas_bench_pong; ping measures write -> echo taken. Both use the per-step
// profile (cas_step: reliable, keep all), i.e. the QoS of the real per-step
// traffic. `both` forks the pong child before any DDS entity exists (forking
// a process that already runs Fast DDS threads is unsafe). Ping prints one JSON
// object on stdout; diagnostics go to stderr.
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <numeric>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "cas_dds/domain.hpp"
#include "cas_dds/endpoint.hpp"
#include "cas_dds/participant.hpp"
#include "cas_dds/types.hpp"

namespace {

using Clock = std::chrono::steady_clock;
using std::chrono::milliseconds;
using Sample = cas_idl::DecisionMap;

constexpr const char* kPingTopic = "cas_bench_ping";
constexpr const char* kPongTopic = "cas_bench_pong";
constexpr std::uint32_t kStopRobot = 0xFFFFFFFFu;  // robot id of the "stop" sample
constexpr std::uint32_t kProbeStep = 0xFFFFFFFEu;  // step id of handshake probes

struct Args {
  std::string role = "both";
  std::optional<int> domain;
  int samples = 2000;
  int warmup = 200;
  std::size_t size = 2048;  // serialized sample size in bytes (DecisionMap ~2 KB)
  int timeout_ms = 10000;   // discovery / handshake / per-sample limit
  std::string profiles;
};

[[noreturn]] void usage(const std::string& error) {
  std::cerr << "error: " << error << "\n"
            << "usage: dds_pingpong [--role ping|pong|both] [--domain N] [--samples N]\n"
            << "                    [--warmup N] [--size BYTES] [--timeout-ms MS]\n"
            << "                    [--profiles FILE.xml]\n";
  std::exit(2);
}

Args parse(int argc, char** argv) {
  Args a;
  for (int i = 1; i < argc; ++i) {
    const std::string k = argv[i];
    if (k == "--help" || k == "-h") usage("help requested");
    if (i + 1 >= argc) usage("missing value after " + k);
    const std::string v = argv[++i];
    try {
      if (k == "--role") a.role = v;
      else if (k == "--domain") a.domain = std::stoi(v);
      else if (k == "--samples") a.samples = std::stoi(v);
      else if (k == "--warmup") a.warmup = std::stoi(v);
      else if (k == "--size") a.size = static_cast<std::size_t>(std::stoul(v));
      else if (k == "--timeout-ms") a.timeout_ms = std::stoi(v);
      else if (k == "--profiles") a.profiles = v;
      else usage("unknown option " + k);
    } catch (const std::logic_error&) {
      usage("bad value '" + v + "' for " + k);
    }
  }
  if (a.role != "ping" && a.role != "pong" && a.role != "both") usage("bad role " + a.role);
  if (a.samples < 1 || a.warmup < 0) usage("--samples must be >= 1, --warmup >= 0");
  return a;
}

cas_dds::Participant make_participant(const Args& a, const char* name) {
  cas_dds::Participant::Options opts;
  opts.profiles_file = a.profiles;
  opts.name = name;
  return cas_dds::Participant(cas_dds::resolve_domain(a.domain), opts);
}

// A DecisionMap whose serialized size is about `size` bytes, padded in `bits`.
Sample make_sample(std::size_t size) {
  Sample s;
  s.robot(1);
  s.poses({10, 11, 12, 13});
  s.cells({cas_idl::CellRun()});
  const std::size_t base = Sample::getCdrSerializedSize(s) + 4;  // + encapsulation
  s.bits(std::vector<std::uint8_t>(size > base ? size - base : 0, 0x5a));
  return s;
}

// Waits until `self`'s writer and reader both match `peer`'s, for at most
// `limit` each; false, with a message, if they do not.
bool peer_matched(cas_dds::Writer<Sample>& out, cas_dds::Reader<Sample>& in, milliseconds limit, const char* self,
                  const char* peer) {
  if (out.wait_for_matched(1, limit) && in.wait_for_matched(1, limit)) return true;
  std::cerr << self << ": no " << peer << " matched within " << limit.count() << " ms\n";
  return false;
}

int run_pong(const Args& a) {
  auto p = make_participant(a, "cas_bench_pong");
  cas_dds::Reader<Sample> in(p, kPingTopic, cas_dds::profiles::kStep);
  cas_dds::Writer<Sample> out(p, kPongTopic, cas_dds::profiles::kStep);
  const milliseconds limit(a.timeout_ms);
  if (!peer_matched(out, in, limit, "pong", "ping")) return 1;
  // Echo until the stop sample, or until ping is gone (unmatched) and nothing
  // arrives for a while, so a crashed ping never leaves an orphan pong behind.
  auto last_activity = Clock::now();
  for (;;) {
    auto s = in.take_one(milliseconds(100));
    if (!s) {
      if (in.matched() == 0 || Clock::now() - last_activity > limit) {
        std::cerr << "pong: ping went away\n";
        return 1;
      }
      continue;
    }
    last_activity = Clock::now();
    if (s->robot() == kStopRobot) break;
    if (!out.write(*s)) std::cerr << "pong: write timed out\n";
  }
  out.wait_for_acknowledgments(milliseconds(1000));
  return 0;
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  const double pos = q * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(pos);
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (v[hi] - v[lo]) * (pos - static_cast<double>(lo));
}

// Waits for the echo of `step` until `deadline`; older echoes are discarded.
bool await_echo(cas_dds::Reader<Sample>& in, std::uint32_t step, Clock::time_point deadline) {
  for (;;) {
    const auto left = std::chrono::duration_cast<milliseconds>(deadline - Clock::now());
    if (left.count() <= 0) return false;
    auto s = in.take_one(left);
    if (s && s->step() == step) return true;
  }
}

int run_ping(const Args& a) {
  const auto t_start = Clock::now();
  auto p = make_participant(a, "cas_bench_ping");
  cas_dds::Writer<Sample> out(p, kPingTopic, cas_dds::profiles::kStep);
  cas_dds::Reader<Sample> in(p, kPongTopic, cas_dds::profiles::kStep);
  const milliseconds limit(a.timeout_ms);
  if (!peer_matched(out, in, limit, "ping", "pong")) return 1;
  const double match_ms =
      std::chrono::duration<double, std::milli>(Clock::now() - t_start).count();

  // Handshake: matching is asymmetric (pong's writer may not yet know our
  // reader although we know its writer), so probe until one echo comes back.
  Sample s = make_sample(a.size);
  const std::size_t payload = Sample::getCdrSerializedSize(s) + 4;
  const auto handshake_deadline = Clock::now() + limit;
  bool ok = false;
  while (!ok && Clock::now() < handshake_deadline) {
    s.step(kProbeStep);
    out.write(s);
    ok = await_echo(in, kProbeStep, Clock::now() + milliseconds(100));
  }
  if (!ok) {
    std::cerr << "ping: no echo within " << a.timeout_ms << " ms\n";
    return 1;
  }

  std::vector<double> rtt_us;
  rtt_us.reserve(static_cast<std::size_t>(a.samples));
  int lost = 0;
  for (int i = 0; i < a.warmup + a.samples; ++i) {
    s.step(static_cast<std::uint32_t>(i));
    const auto t0 = Clock::now();
    if (!out.write(s) || !await_echo(in, s.step(), t0 + limit)) {
      ++lost;
      continue;
    }
    const auto t1 = Clock::now();
    if (i >= a.warmup) rtt_us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
  }

  s.robot(kStopRobot);
  s.bits({});
  out.write(s);
  out.wait_for_acknowledgments(milliseconds(1000));

  if (rtt_us.empty()) {
    std::cerr << "ping: every sample was lost\n";
    return 1;
  }
  const double mean = std::accumulate(rtt_us.begin(), rtt_us.end(), 0.0) /
                      static_cast<double>(rtt_us.size());
  std::printf(
      "{\"rtt_median_us\": %.1f, \"rtt_p90_us\": %.1f, \"rtt_p99_us\": %.1f, "
      "\"rtt_min_us\": %.1f, \"rtt_mean_us\": %.1f, \"samples\": %zu, \"lost\": %d, "
      "\"payload_bytes\": %zu, \"domain\": %d, \"match_ms\": %.1f}\n",
      percentile(rtt_us, 0.5), percentile(rtt_us, 0.9), percentile(rtt_us, 0.99),
      *std::min_element(rtt_us.begin(), rtt_us.end()), mean, rtt_us.size(), lost, payload,
      p.domain(), match_ms);
  std::fflush(stdout);
  return lost == 0 ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  const Args args = parse(argc, argv);
  try {
    if (args.role == "pong") return run_pong(args);
    if (args.role == "ping") return run_ping(args);

    std::fflush(nullptr);  // nothing buffered may be written twice after fork
    const pid_t child = ::fork();
    if (child < 0) {
      std::perror("fork");
      return 1;
    }
    if (child == 0) {
      int rc = 1;
      try {
        rc = run_pong(args);
      } catch (const std::exception& e) {
        std::cerr << "pong: " << e.what() << "\n";
      }
      std::exit(rc);  // normal exit: DDS entities and /dev/shm segments cleaned up
    }
    const int rc = run_ping(args);
    int status = 0;
    ::waitpid(child, &status, 0);
    const int child_rc = WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
    if (child_rc != 0) std::cerr << "pong exited with " << child_rc << "\n";
    return rc != 0 ? rc : child_rc;
  } catch (const std::exception& e) {
    std::cerr << "dds_pingpong: " << e.what() << "\n";
    return 1;
  }
}
