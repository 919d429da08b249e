#include "cas_dds/trace.hpp"

#include <time.h>
#include <unistd.h>

#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <string>
#include <vector>

namespace cas_dds::trace {
namespace {
struct Record {
  const char* event;
  std::uint32_t step, robot;
  std::int64_t ns;
};
struct Log {
  std::string folder;
  std::mutex mutex;
  std::vector<Record> records;
  Log() {
    if (const char* f = std::getenv("CAS_DDS_TRACE"); f && *f) {
      folder = f;
      records.reserve(1 << 16);
    }
  }
  ~Log() { write(); }
  void write() {
    std::lock_guard<std::mutex> lock(mutex);
    if (folder.empty()) return;
    const std::string path = folder + "/" + std::to_string(::getpid()) + ".trace";
    if (std::FILE* out = std::fopen(path.c_str(), "w")) {
      for (const auto& r : records) std::fprintf(out, "%s %u %u %lld\n", r.event, r.step, r.robot, static_cast<long long>(r.ns));
      std::fclose(out);
    }
    folder.clear();
  }
};
Log& log() {
  static Log l;
  return l;
}
}  // namespace

bool enabled() { return !log().folder.empty(); }

void flush() { log().write(); }

void mark(const char* event, std::uint32_t step, std::uint32_t robot) {
  Log& l = log();
  if (l.folder.empty()) return;
  timespec ts;
  ::clock_gettime(CLOCK_MONOTONIC, &ts);
  std::lock_guard<std::mutex> lock(l.mutex);
  if (l.folder.empty()) return;  // flushed meanwhile
  l.records.push_back({event, step, robot, static_cast<std::int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec});
}
}  // namespace cas_dds::trace
