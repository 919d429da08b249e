#include "cas_dds/checkpointer.hpp"

#include <fcntl.h>
#include <signal.h>
#include <spdlog/spdlog.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>
#include <sstream>
#include <stdexcept>

namespace cas_dds {
namespace {

// The step of NODE in CAS_TEST_CRASH_IN_CHECKPOINT=NODE:STEP[,NODE:STEP...].
std::optional<std::uint32_t> crash_step_for(const std::string& node) {
  const char* env = std::getenv("CAS_TEST_CRASH_IN_CHECKPOINT");
  if (env == nullptr) return std::nullopt;
  std::stringstream list(env);
  std::string item;
  while (std::getline(list, item, ',')) {
    const auto colon = item.rfind(':');
    if (colon == std::string::npos || item.substr(0, colon) != node) continue;
    try {
      return static_cast<std::uint32_t>(std::stoul(item.substr(colon + 1)));
    } catch (const std::exception&) {
      throw std::invalid_argument("CAS_TEST_CRASH_IN_CHECKPOINT: bad entry '" + item + "' (NODE:STEP)");
    }
  }
  return std::nullopt;
}

// The points of NODE in CAS_TEST_CRASH_AT=NODE:POINT[,NODE:POINT...].
std::vector<std::string> crash_points_for(const std::string& node) {
  std::vector<std::string> out;
  const char* env = std::getenv("CAS_TEST_CRASH_AT");
  if (env == nullptr) return out;
  std::stringstream list(env);
  std::string item;
  while (std::getline(list, item, ',')) {
    const auto colon = item.find(':');
    if (colon == std::string::npos || colon + 1 == item.size())
      throw std::invalid_argument("CAS_TEST_CRASH_AT: bad entry '" + item + "' (NODE:POINT)");
    if (item.substr(0, colon) == node) out.push_back(item.substr(colon + 1));
  }
  return out;
}

// Half of the checkpoint into the temporary file, then die as a kill -9
// would: what a crash in the middle of write_file_atomically leaves.
[[noreturn]] void crash_halfway(const std::filesystem::path& path, const std::string& bytes) {
  const std::string tmp = path.string() + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd >= 0) {
    const auto n = ::write(fd, bytes.data(), bytes.size() / 2);
    (void)n;
    ::fsync(fd);
    ::close(fd);
  }
  std::fprintf(stderr, "CAS_TEST_CRASH_IN_CHECKPOINT: exiting 137 halfway through %s\n", tmp.c_str());
  ::_exit(137);
}

}  // namespace

Checkpointer::Checkpointer(const NodeOptions& opt, std::string node, std::string run_id)
    : node_(std::move(node)), run_id_(std::move(run_id)), resume_(opt.resume) {
  if (!resume_) crash_points_ = crash_points_for(node_);
  if (opt.checkpoint_dir.empty()) {
    if (opt.resume) throw std::invalid_argument("--resume needs --checkpoint-dir (where the checkpoints are)");
    return;
  }
  std::error_code ec;
  std::filesystem::create_directories(opt.checkpoint_dir, ec);
  if (ec || !std::filesystem::is_directory(opt.checkpoint_dir))
    throw std::invalid_argument("--checkpoint-dir " + opt.checkpoint_dir + ": cannot make the folder" +
                                (ec ? ": " + ec.message() : std::string()));
  path_ = std::filesystem::path(opt.checkpoint_dir) / (node_ + ".ckpt");
  if (resume_) return;
  crash_step_ = crash_step_for(node_);
  // A fresh start: what an earlier, unfinished run left is not this run's
  // state (its result files are rewritten), so it must not be resumed from.
  std::filesystem::remove(path_, ec);
  cas::remove_checkpoint_temporaries(path_);
}

std::optional<cas::Checkpoint> Checkpointer::load() {
  if (!enabled() || !resume_) return std::nullopt;
  for (const auto& f : cas::remove_checkpoint_temporaries(path_))
    spdlog::warn("removed {}, the temporary file of a checkpoint write cut short (never used)", f.string());
  auto c = cas::read_checkpoint(path_, node_, run_id_);
  if (c)
    spdlog::info("resuming from checkpoint {} (after step {})", path_.string(), c->step);
  else
    spdlog::info("resuming with no checkpoint yet at {}: starting from step 1", path_.string());
  return c;
}

void Checkpointer::save(std::uint32_t step, std::string payload) {
  if (!enabled()) return;
  const auto t0 = std::chrono::steady_clock::now();
  cas::Checkpoint c{node_, run_id_, step, std::move(payload)};
  if (crash_step_ && *crash_step_ == step) crash_halfway(path_, cas::encode_checkpoint(c));
  cas::write_checkpoint(path_, c);
  save_seconds_.push_back(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
}

void Checkpointer::remove() {
  if (!enabled()) return;
  std::error_code ec;
  std::filesystem::remove(path_, ec);
  cas::remove_checkpoint_temporaries(path_);
}

void Checkpointer::crash_if_named(const std::string& point) const {
  if (std::find(crash_points_.begin(), crash_points_.end(), point) == crash_points_.end()) return;
  std::fprintf(stderr, "CAS_TEST_CRASH_AT: %s killing itself (SIGKILL) at %s\n", node_.c_str(), point.c_str());
  std::fflush(stderr);
  ::kill(::getpid(), SIGKILL);
  ::pause();
}

double Checkpointer::median_save_seconds() const {
  if (save_seconds_.empty()) return 0.0;
  std::vector<double> v = save_seconds_;
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

double Checkpointer::max_save_seconds() const {
  return save_seconds_.empty() ? 0.0 : *std::max_element(save_seconds_.begin(), save_seconds_.end());
}

}  // namespace cas_dds
