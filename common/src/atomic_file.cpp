#include "cas/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <set>
#include <stdexcept>
#include <string>

namespace cas {
namespace {

[[noreturn]] void fail(const std::string& what, const std::filesystem::path& p, int err) {
  throw std::runtime_error(what + " " + p.string() + ": " + std::strerror(err));
}

// Closes a descriptor on every path out of a scope.
struct Fd {
  int fd = -1;
  Fd() = default;
  Fd(Fd&& o) noexcept : fd(o.fd) { o.fd = -1; }
  Fd(const Fd&) = delete;
  Fd& operator=(const Fd&) = delete;
  void close() {
    if (fd >= 0) ::close(fd);
    fd = -1;
  }
  ~Fd() { close(); }
};

struct View {
  const std::filesystem::path* path;
  std::string_view text;
};

// One file of a batch on its way: its temporary file, open until synced.
struct Pending {
  std::filesystem::path path, tmp;
  Fd f;
};

std::filesystem::path folder_of(const std::filesystem::path& path) {
  return path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
}

void sync_folder(const std::filesystem::path& dir) {
  Fd d;
  d.fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (d.fd >= 0) ::fsync(d.fd);  // best effort: some file systems refuse a folder fsync
}

// Removes the temporary files not renamed yet (a failed batch).
struct Cleanup {
  std::vector<Pending>& pending;
  std::size_t renamed = 0;
  ~Cleanup() {
    std::error_code ec;
    for (std::size_t i = renamed; i < pending.size(); ++i) {
      pending[i].f.close();
      std::filesystem::remove(pending[i].tmp, ec);
    }
  }
};

void write_batch(const std::vector<View>& files, Durability durability) {
  const bool sync = durability == Durability::kPowerLoss;
  std::error_code ec;
  for (const View& v : files)
    if (std::filesystem::is_directory(*v.path, ec)) fail("cannot write", *v.path, EISDIR);
  std::vector<Pending> pending;
  pending.reserve(files.size());
  Cleanup cleanup{pending};
  for (const View& v : files) {
    // The pid keeps two writers of the same folder (say, two runs) apart.
    Pending p{*v.path, v.path->string() + ".tmp." + std::to_string(::getpid()), Fd{}};
    p.f.fd = ::open(p.tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (p.f.fd < 0) fail("cannot create", p.tmp, errno);
    pending.push_back(std::move(p));
    const int fd = pending.back().f.fd;
    std::size_t done = 0;
    while (done < v.text.size()) {
      const ssize_t n = ::write(fd, v.text.data() + done, v.text.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) fail("error writing", pending.back().tmp, n < 0 ? errno : EIO);
      done += static_cast<std::size_t>(n);
    }
    // Start the write-back now, so that the disk writes every file of the
    // batch while the next one is written and the fsyncs below mostly wait
    // for one journal commit (the call is only a hint: fsync still decides).
    if (sync && files.size() > 1) ::sync_file_range(fd, 0, 0, SYNC_FILE_RANGE_WRITE);
  }
  if (sync)
    for (Pending& p : pending) {
      if (::fsync(p.f.fd) != 0) fail("cannot sync", p.tmp, errno);
      p.f.close();
    }
  // All but the last, then their folders; then the last and its folder.
  std::set<std::filesystem::path> folders;
  for (std::size_t i = 0; i < pending.size(); ++i) {
    Pending& p = pending[i];
    const bool last = i + 1 == pending.size();
    if (last && sync) {
      for (const auto& dir : folders) sync_folder(dir);
      folders.clear();
    }
    p.f.close();
    if (::rename(p.tmp.c_str(), p.path.c_str()) != 0) fail("cannot rename onto", p.path, errno);
    cleanup.renamed = i + 1;
    folders.insert(folder_of(p.path));
  }
  if (sync)
    for (const auto& dir : folders) sync_folder(dir);
}

}  // namespace

void write_file_atomically(const std::filesystem::path& path, std::string_view text, Durability durability) {
  write_batch({View{&path, text}}, durability);
}

void write_files_atomically(const std::vector<FileText>& files, Durability durability) {
  std::vector<View> views;
  views.reserve(files.size());
  for (const FileText& f : files) views.push_back({&f.path, f.text});
  write_batch(views, durability);
}

}  // namespace cas
