#include "cas/checkpoint.hpp"

#include <fstream>
#include <sstream>

#include "cas/atomic_file.hpp"

namespace cas {
namespace {

constexpr std::string_view kMagic = "CASCKPT2";
// Far above any state the scenario ceiling allows; refuses absurd lengths
// before allocating.
constexpr std::uint64_t kMaxBytes = std::uint64_t{8} << 30;

std::uint64_t fnv1a(std::string_view bytes) {
  std::uint64_t h = 14695981039346656037ull;
  for (unsigned char c : bytes) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

void put_string(ByteWriter& w, const std::string& s) {
  // A u32 length, then the raw bytes.
  w.put<std::uint32_t>(static_cast<std::uint32_t>(s.size()));
  for (char c : s) w.put(c);
}

std::string get_string(ByteReader& r, std::size_t max) {
  const auto n = r.get<std::uint32_t>();
  if (n > max) r.fail("a name of " + std::to_string(n) + " bytes (not a checkpoint of this program?)");
  std::string s;
  s.reserve(n);
  for (std::uint32_t i = 0; i < n; ++i) s.push_back(r.get<char>());
  return s;
}

}  // namespace

std::string encode_checkpoint(const Checkpoint& c) {
  ByteWriter w;
  for (char ch : kMagic) w.put(ch);
  put_string(w, c.node);
  put_string(w, c.run_id);
  w.put<std::uint32_t>(c.step);
  w.put<std::uint64_t>(c.payload.size());
  std::string out = w.take();
  out += c.payload;
  ByteWriter tail;
  tail.put<std::uint64_t>(fnv1a(out));
  out += tail.take();
  return out;
}

Checkpoint decode_checkpoint(std::string_view bytes, const std::string& where) {
  ByteReader r(bytes, where);
  if (bytes.size() < kMagic.size() || bytes.substr(0, kMagic.size()) != kMagic)
    r.fail("it does not start with " + std::string(kMagic) + " (not a checkpoint, or of another format version)");
  if (bytes.size() < kMagic.size() + 8) r.fail("it ends early (torn or truncated)");
  const std::string_view body = bytes.substr(0, bytes.size() - 8);
  ByteReader sum(bytes.substr(bytes.size() - 8), where);
  for (std::size_t i = 0; i < kMagic.size(); ++i) r.get<char>();
  Checkpoint c;
  c.node = get_string(r, 256);
  c.run_id = get_string(r, 256);
  c.step = r.get<std::uint32_t>();
  const auto n = r.get<std::uint64_t>();
  const std::size_t at = kMagic.size() + 4 + c.node.size() + 4 + c.run_id.size() + 4 + 8;
  if (n > kMaxBytes || at + n + 8 != bytes.size())
    r.fail("its length does not match its header (torn or truncated: " + std::to_string(bytes.size()) + " bytes)");
  if (fnv1a(body) != sum.get<std::uint64_t>()) r.fail("its checksum does not match (torn or corrupt)");
  c.payload.assign(bytes.substr(at, static_cast<std::size_t>(n)));
  return c;
}

void write_checkpoint(const std::filesystem::path& path, const Checkpoint& c) {
  write_file_atomically(path, encode_checkpoint(c));
}

std::optional<Checkpoint> read_checkpoint(const std::filesystem::path& path, const std::string& node,
                                          const std::string& run_id) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) return std::nullopt;
  const std::string where = path.string();
  if (!std::filesystem::is_regular_file(path, ec))
    throw CheckpointError("checkpoint " + where + " refused: not a regular file");
  std::ifstream in(path, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  if (!in) throw CheckpointError("checkpoint " + where + " refused: cannot read it");
  Checkpoint c = decode_checkpoint(text.str(), where);
  if (c.node != node)
    throw CheckpointError("checkpoint " + where + " refused: it is the checkpoint of " + c.node + ", not of " + node);
  if (c.run_id != run_id)
    throw CheckpointError("checkpoint " + where + " refused: it is of run " + c.run_id + ", not of this run " + run_id +
                          " (another scenario, seed or version)");
  return c;
}

std::vector<std::filesystem::path> remove_checkpoint_temporaries(const std::filesystem::path& path) {
  std::vector<std::filesystem::path> removed;
  std::error_code ec;
  const auto dir = path.has_parent_path() ? path.parent_path() : std::filesystem::path(".");
  const std::string prefix = path.filename().string() + ".tmp.";
  for (const auto& e : std::filesystem::directory_iterator(dir, ec)) {
    const std::string name = e.path().filename().string();
    if (name.rfind(prefix, 0) != 0) continue;
    if (std::filesystem::remove(e.path(), ec)) removed.push_back(e.path());
  }
  return removed;
}

}  // namespace cas
