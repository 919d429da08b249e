// Shared helpers for the tests.
#pragma once

#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "cas/config.hpp"

namespace cas::test {

inline std::string source_path(const std::string& rel) { return std::string(CAS_SOURCE_DIR) + "/" + rel; }

inline Scenario paper_scenario() { return load_scenario(source_path("scenarios/paper.yaml")); }

// The programs the command-line tests run (paths from CMake) and their
// scenario.
inline const std::string kSim = CAS_SIM_EXE;
inline const std::string kChannel = CAS_CHANNEL_EXE;
inline const std::string kPaper = source_path("scenarios/paper.yaml");

// Indices of the k points nearest to q, by (squared distance, index): the
// order of cas::PointBuckets::nearest, by brute force, with its own
// arithmetic for the squared distance.
inline std::vector<std::size_t> k_nearest(const std::vector<Point2>& pos, const Point2& q, std::size_t k) {
  std::vector<std::pair<double, std::size_t>> d;
  for (std::size_t i = 0; i < pos.size(); ++i) {
    const double dx = pos[i][0] - q[0], dy = pos[i][1] - q[1];
    d.emplace_back(dx * dx + dy * dy, i);
  }
  std::sort(d.begin(), d.end());
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < std::min(k, d.size()); ++i) out.push_back(d[i].second);
  return out;
}

inline std::string read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// A fresh empty directory under the system temp folder.
inline std::filesystem::path temp_dir(const std::string& name) {
  auto d = std::filesystem::temp_directory_path() / ("cas_test_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::remove_all(d);
  std::filesystem::create_directories(d);
  return d;
}

struct CommandResult {
  int status = -1;
  std::string output;  // stdout and stderr together
};

// Runs a shell command, capturing stdout+stderr; status is the exit code.
inline CommandResult run_command(const std::string& cmd) {
  CommandResult r;
  FILE* p = ::popen((cmd + " 2>&1").c_str(), "r");
  if (!p) return r;
  char buf[4096];
  while (std::fgets(buf, sizeof buf, p)) r.output += buf;
  const int st = ::pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

// The largest resident set (MB) of any child this process has waited for
// (run_command's shell and what it ran): a memory ceiling that, unlike
// `ulimit -v`, also holds under AddressSanitizer, which reserves terabytes of
// address space for its shadow memory.
inline double peak_child_rss_mb() {
  rusage u{};
  ::getrusage(RUSAGE_CHILDREN, &u);
  return static_cast<double>(u.ru_maxrss) / 1024.0;  // ru_maxrss is in KB on Linux
}

// True in a build with AddressSanitizer (which roughly doubles memory use).
constexpr bool kAddressSanitizer =
#if defined(__SANITIZE_ADDRESS__)
    true;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
    true;
#else
    false;
#endif
#else
    false;
#endif

}  // namespace cas::test
