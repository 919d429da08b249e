// A node's checkpoint: what it needs to continue a run after a crash, in one
// file written atomically (cas/atomic_file.hpp: temporary file, fsync,
// rename). The file names the node, the run id and the step it was taken
// after, and ends with a checksum, so a torn file or one of another run or
// node is refused with a message naming the file and the reason instead of
// being half-used.
//
// Layout (host byte order; all integers fixed width):
//   "CASCKPT2"            8 bytes, the magic and the format version
//   u32 n, n bytes        the node ("robot_1", "base_station")
//   u32 n, n bytes        the run id (cas::run_id)
//   u32                   the step the state is from
//   u64 n, n bytes        the payload (the role's own state)
//   u64                   FNV-1a 64 of every byte before it
#pragma once

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

namespace cas {

// A checkpoint that cannot be used (torn, corrupt, another run's or node's).
// An invalid_argument: the nodes exit 2 on it, as on any bad input.
class CheckpointError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

struct Checkpoint {
  std::string node;
  std::string run_id;
  std::uint32_t step = 0;
  std::string payload;
};

std::string encode_checkpoint(const Checkpoint& c);
// Throws CheckpointError naming `where` (the file) and what is wrong.
Checkpoint decode_checkpoint(std::string_view bytes, const std::string& where);

// Writes `c` to `path` atomically (throws std::runtime_error on I/O errors).
void write_checkpoint(const std::filesystem::path& path, const Checkpoint& c);
// The checkpoint at `path`, or nullopt if there is none. Throws
// CheckpointError if it is unreadable, torn, or not of `node` in `run_id`.
std::optional<Checkpoint> read_checkpoint(const std::filesystem::path& path, const std::string& node,
                                          const std::string& run_id);
// The temporary files a writer of `path` killed mid-write left
// (path.tmp.<pid>); they are never read. Returns the ones removed.
std::vector<std::filesystem::path> remove_checkpoint_temporaries(const std::filesystem::path& path);

// Plain little serialiser for payloads: fixed-width values and vectors of
// them, read back in the same order. Doubles travel as their bits, so a
// restored state is bit for bit the saved one.
class ByteWriter {
 public:
  template <class T>
  void put(T v) {
    static_assert(std::is_trivially_copyable_v<T>);
    const auto* p = reinterpret_cast<const char*>(&v);
    out_.append(p, sizeof(T));
  }
  template <class T>
  void put_vector(const std::vector<T>& v) {
    static_assert(std::is_trivially_copyable_v<T>);
    put<std::uint64_t>(v.size());
    out_.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }
  std::string take() { return std::move(out_); }

 private:
  std::string out_;
};

class ByteReader {
 public:
  // `where` names the file for the message of a CheckpointError.
  ByteReader(std::string_view in, std::string where) : in_(in), where_(std::move(where)) {}
  template <class T>
  T get() {
    static_assert(std::is_trivially_copyable_v<T>);
    need(sizeof(T));
    T v;
    std::memcpy(&v, in_.data() + pos_, sizeof(T));
    pos_ += sizeof(T);
    return v;
  }
  template <class T>
  std::vector<T> get_vector() {
    const auto n = get<std::uint64_t>();
    if (n > (in_.size() - pos_) / sizeof(T)) fail("a vector longer than the rest of the file");
    std::vector<T> v(static_cast<std::size_t>(n));
    std::memcpy(v.data(), in_.data() + pos_, v.size() * sizeof(T));
    pos_ += v.size() * sizeof(T);
    return v;
  }
  // Everything not read yet (consumed): a nested payload.
  std::string_view rest() {
    const auto r = in_.substr(pos_);
    pos_ = in_.size();
    return r;
  }
  bool done() const { return pos_ == in_.size(); }
  [[noreturn]] void fail(const std::string& why) const {
    throw CheckpointError("checkpoint " + where_ + " refused: " + why);
  }

 private:
  void need(std::size_t n) const {
    if (in_.size() - pos_ < n) fail("it ends early (torn or truncated)");
  }
  std::string_view in_;
  std::size_t pos_ = 0;
  std::string where_;
};

}  // namespace cas
