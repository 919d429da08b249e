#include "cas/atomic_file.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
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
  ~Fd() {
    if (fd >= 0) ::close(fd);
  }
};

}  // namespace

void write_file_atomically(const std::filesystem::path& path, std::string_view text, Durability durability) {
  const bool sync = durability == Durability::kPowerLoss;
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) fail("cannot write", path, EISDIR);
  const std::filesystem::path dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  // The pid keeps two writers of the same folder (say, two runs) apart.
  const std::filesystem::path tmp = path.string() + ".tmp." + std::to_string(::getpid());
  {
    Fd f;
    f.fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
    if (f.fd < 0) fail("cannot create", tmp, errno);
    std::size_t done = 0;
    while (done < text.size()) {
      const ssize_t n = ::write(f.fd, text.data() + done, text.size() - done);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) {
        const int err = n < 0 ? errno : EIO;
        std::filesystem::remove(tmp, ec);
        fail("error writing", tmp, err);
      }
      done += static_cast<std::size_t>(n);
    }
    if (sync && ::fsync(f.fd) != 0) {
      const int err = errno;
      std::filesystem::remove(tmp, ec);
      fail("cannot sync", tmp, err);
    }
  }
  if (::rename(tmp.c_str(), path.c_str()) != 0) {
    const int err = errno;
    std::filesystem::remove(tmp, ec);
    fail("cannot rename onto", path, err);
  }
  if (!sync) return;
  Fd d;
  d.fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (d.fd >= 0) ::fsync(d.fd);  // best effort: some file systems refuse a folder fsync
}

}  // namespace cas
