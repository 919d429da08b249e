// An MCAP file writer (https://mcap.dev/spec, format version 0), written from
// the specification: the magic, a Header, Schema, Channel and Metadata
// records, the messages in uncompressed Chunks each followed by its Message
// Index records, a Data End with the data section's CRC32, and a summary
// section (the schemas and channels again, Statistics, a Metadata Index, a
// Chunk Index per chunk, a Summary Offset per group) closed by the Footer
// (with the summary's CRC32) and the magic, so that readers can seek.
// Middleware-free; the reference reader (@mcap/core) reads what it writes
// (tests/tools/check_mcap.js).
//
// Determinism: the bytes depend only on the calls made (no clock, no
// address, no map in hash order), so two processes making the same calls
// write the same file. A chunk is closed only when asked (close_chunk), so
// the caller chooses what a chunk holds (here: one step of a run).
#pragma once

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace cas::mcap {

// The CRC32 MCAP uses (zlib's: reflected, polynomial 0xEDB88320), of
// `bytes` continued from `crc` (0 to start).
std::uint32_t crc32(std::string_view bytes, std::uint32_t crc = 0);

class Writer {
 public:
  // Starts `path` (truncated): the magic and the Header. Throws
  // std::runtime_error if it cannot be written. `streamed`: every closed
  // chunk goes to the file (what resume() continues); otherwise the bytes
  // stay in memory and the file is written by finish() alone, so that a
  // process that fsyncs other files meanwhile does not wait for this one's
  // data too (ext4's ordered journal writes it out with theirs).
  Writer(const std::filesystem::path& path, std::string_view profile, std::string_view library, bool streamed = true);
  // Continues the data section of a file an earlier Writer wrote, finished
  // or not: keeps its records up to the last whole chunk whose messages all
  // have log times <= `until_log_time` (with its message indexes), cuts the
  // rest (a torn tail, later chunks, the Data End and summary), and appends
  // from there. The schemas, channels, metadata and chunks kept are known
  // again, so the finished file is the one an uninterrupted Writer makes.
  // Throws std::runtime_error if the file is missing or is not one this
  // writer could have written (no magic and Header).
  static Writer resume(const std::filesystem::path& path, std::uint64_t until_log_time);

  Writer(Writer&&) = default;
  Writer& operator=(Writer&&) = default;
  ~Writer() = default;  // an unfinished file is left as it is (resume continues it)

  // Registers a schema (`encoding` e.g. "jsonschema") and returns its id
  // (1, 2, ...); the same schema again returns the same id, writing nothing.
  std::uint16_t add_schema(std::string_view name, std::string_view encoding, std::string_view data);
  // The same for a channel of `schema_id` on `topic`.
  std::uint16_t add_channel(std::uint16_t schema_id, std::string_view topic, std::string_view message_encoding,
                            const std::map<std::string, std::string>& metadata = {});
  // A Metadata record (name and key-value pairs); once per name (a second
  // with a name already written is ignored: a resumed file has it).
  void add_metadata(std::string_view name, const std::map<std::string, std::string>& values);
  // A message into the open chunk (publish time = log time, in ns). Its
  // sequence number is the channel's count of messages before it. Throws
  // std::invalid_argument for an unknown channel.
  void write(std::uint16_t channel, std::uint64_t log_time_ns, std::string_view data);
  // Writes the open chunk (if it holds a message) and its message indexes.
  void close_chunk();
  // Pushes what is written to the operating system (a killed process then
  // leaves it in the file).
  void flush();
  // Closes the chunk, writes the Data End, the summary, the footer and the
  // magic, and closes the file. Throws std::runtime_error on a write error.
  void finish();

  std::uint64_t bytes_written() const { return offset_; }
  std::uint64_t message_count() const { return message_count_; }
  // The latest log time written (0 before any message).
  std::uint64_t end_time() const { return end_time_; }

 private:
  Writer() = default;
  struct Schema {
    std::uint16_t id;
    std::string name, encoding, data;
  };
  struct Channel {
    std::uint16_t id, schema_id;
    std::string topic, encoding;
    std::map<std::string, std::string> metadata;
  };
  struct ChunkIndex {
    std::uint64_t start_time, end_time, offset, length;
    std::map<std::uint16_t, std::uint64_t> index_offsets;
    std::uint64_t index_length, records_size;
  };
  struct MetadataIndex {
    std::uint64_t offset, length;
    std::string name;
  };
  void emit(std::string_view bytes);            // to the file (or held_)
  void put(std::string_view bytes);             // emit, CRC'd into the data section's
  void put_record(std::uint8_t op, std::string_view body);
  static std::string schema_body(const Schema& s);
  static std::string channel_body(const Channel& c);

  std::filesystem::path path_;
  std::ofstream out_;
  bool streamed_ = true;
  std::string held_;  // not streamed: the file so far
  std::uint64_t offset_ = 0;
  std::uint32_t data_crc_ = 0;
  std::vector<Schema> schemas_;
  std::vector<Channel> channels_;
  std::vector<MetadataIndex> metadata_;
  std::vector<ChunkIndex> chunks_;
  std::map<std::uint16_t, std::uint64_t> counts_;  // channel -> messages
  std::uint64_t message_count_ = 0, start_time_ = 0, end_time_ = 0;
  // The open chunk: its records, their times, each channel's (time, offset).
  std::string chunk_;
  std::uint64_t chunk_start_ = 0, chunk_end_ = 0;
  std::map<std::uint16_t, std::vector<std::pair<std::uint64_t, std::uint64_t>>> chunk_index_;
  bool finished_ = false;
};

}  // namespace cas::mcap
