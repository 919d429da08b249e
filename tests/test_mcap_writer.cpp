// cas::mcap::Writer against the MCAP specification (https://mcap.dev/spec),
// read back here by an independent walk of the records; the reference reader
// (@mcap/core) reads the recordings in tests/tools/test_mcap.sh.
#include "cas/mcap_writer.hpp"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using cas::mcap::crc32;
using cas::mcap::Writer;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

std::uint64_t le(const std::string& s, std::size_t at, int bytes) {
  std::uint64_t v = 0;
  for (int i = 0; i < bytes; ++i) v |= std::uint64_t(static_cast<unsigned char>(s.at(at + i))) << (8 * i);
  return v;
}

struct Record {
  std::uint8_t op;
  std::size_t offset;  // of the opcode
  std::string body;
};

// The top-level records between `from` and `to`.
std::vector<Record> records(const std::string& f, std::size_t from, std::size_t to) {
  std::vector<Record> out;
  for (std::size_t at = from; at < to;) {
    const auto n = le(f, at + 1, 8);
    out.push_back({static_cast<std::uint8_t>(f[at]), at, f.substr(at + 9, n)});
    at += 9 + n;
  }
  return out;
}

fs::path temp(const std::string& name) {
  const auto dir = fs::temp_directory_path() / ("cas_mcap_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

// Three chunks (t = 0, 1 s, 2 s) on two channels.
void write_sample(Writer& w, int from_chunk = 0, int to_chunk = 3) {
  const auto schema = w.add_schema("cas.Test", "jsonschema", R"({"type":"object"})");
  const auto a = w.add_channel(schema, "/a", "json");
  const auto b = w.add_channel(schema, "/b", "json", {{"k", "v"}});
  w.add_metadata("scenario", {{"yaml", "seed: 1\n"}});
  for (int c = from_chunk; c < to_chunk; ++c) {
    const std::uint64_t t = c * 1'000'000'000ull;
    w.write(a, t, R"({"x":1})");
    w.write(b, t, R"({"y":2})");
    if (c != 1) w.write(a, t, R"({"x":3})");
    w.close_chunk();
  }
}

// The sample written whole (and finished) at `path`; its bytes.
std::string whole_sample(const fs::path& path) {
  {
    Writer w(path, "", "cas");
    write_sample(w);
    w.finish();
  }
  return slurp(path);
}

}  // namespace

// The check value of CRC-32/ISO-HDLC (zlib's), and its continuation.
TEST(McapCrc, CheckValueAndContinuation) {
  EXPECT_EQ(crc32("123456789"), 0xCBF43926u);
  EXPECT_EQ(crc32("56789", crc32("1234")), 0xCBF43926u);
  EXPECT_EQ(crc32(""), 0u);
}

TEST(McapWriter, LayoutIndexesAndCrcsFollowTheSpec) {
  const std::string f = whole_sample(temp("layout.mcap"));
  const std::string magic("\x89MCAP0\r\n", 8);
  ASSERT_GE(f.size(), 16u + 29u);
  EXPECT_EQ(f.substr(0, 8), magic);
  EXPECT_EQ(f.substr(f.size() - 8), magic);
  // Footer: opcode 0x02, length 20, summary start, summary offset start, CRC.
  const std::size_t footer = f.size() - 8 - 29;
  ASSERT_EQ(f[footer], 0x02);
  EXPECT_EQ(le(f, footer + 1, 8), 20u);
  const auto summary_start = le(f, footer + 9, 8), offsets_start = le(f, footer + 17, 8);
  EXPECT_EQ(le(f, footer + 25, 4), crc32(f.substr(summary_start, footer + 25 - summary_start)));
  // The data section: header first, Data End last with the CRC of all before it.
  const auto data = records(f, 8, summary_start);
  ASSERT_GE(data.size(), 3u);
  EXPECT_EQ(data.front().op, 0x01);
  EXPECT_EQ(data.back().op, 0x0F);
  EXPECT_EQ(le(data.back().body, 0, 4), crc32(f.substr(0, data.back().offset)));
  // Chunks: the records' CRC and size, each followed by its message indexes,
  // whose offsets point at messages of their channel and time.
  std::vector<const Record*> chunks;
  std::map<std::uint16_t, std::uint64_t> counted;
  for (std::size_t i = 0; i < data.size(); ++i) {
    if (data[i].op != 0x06) continue;
    chunks.push_back(&data[i]);
    const std::string& c = data[i].body;
    const auto size = le(c, 16, 8);
    ASSERT_EQ(le(c, 28, 4), 0u);  // compression ""
    const std::string recs = c.substr(40, le(c, 32, 8));
    EXPECT_EQ(recs.size(), size);
    EXPECT_EQ(le(c, 24, 4), crc32(recs));
    for (std::size_t j = i + 1; j < data.size() && data[j].op == 0x07; ++j) {
      const auto ch = static_cast<std::uint16_t>(le(data[j].body, 0, 2));
      const auto n = le(data[j].body, 2, 4) / 16;
      for (std::uint64_t e = 0; e < n; ++e) {
        const auto t = le(data[j].body, 6 + 16 * e, 8), off = le(data[j].body, 14 + 16 * e, 8);
        ASSERT_EQ(recs.at(off), 0x05);
        EXPECT_EQ(le(recs, off + 9, 2), ch);
        EXPECT_EQ(le(recs, off + 9 + 2, 4), counted[ch]);  // sequence: the channel's count before it
        EXPECT_EQ(le(recs, off + 9 + 6, 8), t);
        ++counted[ch];
      }
    }
  }
  EXPECT_EQ(chunks.size(), 3u);
  EXPECT_EQ(counted[0], 5u);
  EXPECT_EQ(counted[1], 3u);
  // The summary: schema, channels, statistics, metadata index, chunk indexes,
  // then one summary offset per group.
  const auto summary = records(f, summary_start, offsets_start);
  std::map<int, int> ops;
  for (const auto& r : summary) ++ops[r.op];
  EXPECT_EQ(ops[0x03], 1);
  EXPECT_EQ(ops[0x04], 2);
  EXPECT_EQ(ops[0x0B], 1);
  EXPECT_EQ(ops[0x0D], 1);
  EXPECT_EQ(ops[0x08], 3);
  for (const auto& r : summary)
    if (r.op == 0x0B) {
      EXPECT_EQ(le(r.body, 0, 8), 8u);    // messages
      EXPECT_EQ(le(r.body, 8, 2), 1u);    // schemas
      EXPECT_EQ(le(r.body, 10, 4), 2u);   // channels
      EXPECT_EQ(le(r.body, 18, 4), 1u);   // metadata
      EXPECT_EQ(le(r.body, 22, 4), 3u);   // chunks
      EXPECT_EQ(le(r.body, 34, 8), 2'000'000'000u);  // last message time
    }
  std::size_t chunk_no = 0;
  for (const auto& r : summary)
    if (r.op == 0x08) {
      const Record& c = *chunks.at(chunk_no++);
      EXPECT_EQ(le(r.body, 16, 8), c.offset);
      EXPECT_EQ(le(r.body, 24, 8), 9 + c.body.size());
    }
  const auto offsets = records(f, offsets_start, footer);
  ASSERT_EQ(offsets.size(), 5u);
  for (const auto& o : offsets) {
    ASSERT_EQ(o.op, 0x0E);
    EXPECT_EQ(static_cast<std::uint8_t>(f.at(le(o.body, 1, 8))), static_cast<std::uint8_t>(o.body[0]));
  }
}

TEST(McapWriter, SameCallsSameBytes) {
  EXPECT_EQ(whole_sample(temp("a.mcap")), whole_sample(temp("b.mcap")));
}

// A writer continued after its second chunk (unfinished, torn, or finished
// and its summary cut) ends with the bytes of one never interrupted.
TEST(McapWriter, ResumeEndsWithTheUninterruptedBytes) {
  const std::string expected = whole_sample(temp("whole.mcap"));
  for (const std::string how : {"unfinished", "torn", "finished"}) {
    const auto p = temp(how + ".mcap");
    {
      Writer w(p, "", "cas");
      write_sample(w);  // three chunks: the third is cut on resume
      if (how == "finished") w.finish();
    }
    if (how == "torn") fs::resize_file(p, fs::file_size(p) - 7);
    Writer w = Writer::resume(p, 1'000'000'000ull);
    EXPECT_EQ(w.message_count(), 5u) << how;
    write_sample(w, 2, 3);  // the schemas and channels are known: nothing written again
    w.finish();
    EXPECT_EQ(slurp(p), expected) << how;
  }
}

TEST(McapWriter, ResumeRefusesWhatItDidNotWrite) {
  const auto p = temp("junk.mcap");
  std::ofstream(p, std::ios::binary) << "not an mcap file";
  EXPECT_THROW(Writer::resume(p, 0), std::runtime_error);
  EXPECT_THROW(Writer::resume(temp("missing.mcap"), 0), std::runtime_error);
}

TEST(McapWriter, UnknownIdsThrow) {
  Writer w(temp("ids.mcap"), "", "cas");
  EXPECT_THROW(w.add_channel(7, "/x", "json"), std::invalid_argument);
  EXPECT_THROW(w.write(3, 0, "{}"), std::invalid_argument);
}
