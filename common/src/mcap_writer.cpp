#include "cas/mcap_writer.hpp"

#include <zlib.h>

#include <algorithm>
#include <cstring>
#include <optional>
#include <stdexcept>

namespace cas::mcap {

namespace {

// The spec's opcodes (https://mcap.dev/spec#opcodes).
enum Op : std::uint8_t {
  kHeader = 0x01,
  kFooter = 0x02,
  kSchema = 0x03,
  kChannel = 0x04,
  kMessage = 0x05,
  kChunk = 0x06,
  kMessageIndex = 0x07,
  kChunkIndex = 0x08,
  kStatistics = 0x0B,
  kMetadata = 0x0C,
  kMetadataIndex = 0x0D,
  kSummaryOffset = 0x0E,
  kDataEnd = 0x0F,
};
constexpr std::string_view kMagic{"\x89MCAP0\r\n", 8};

// Little-endian fields, strings and maps with a uint32 length prefix.
struct Bytes {
  std::string s;
  template <typename T>
  Bytes& num(T v) {
    for (std::size_t i = 0; i < sizeof(T); ++i) s.push_back(static_cast<char>((static_cast<std::uint64_t>(v) >> (8 * i)) & 0xff));
    return *this;
  }
  Bytes& str(std::string_view v) {
    num(static_cast<std::uint32_t>(v.size()));
    s.append(v);
    return *this;
  }
  Bytes& string_map(const std::map<std::string, std::string>& m) {
    Bytes inner;
    for (const auto& [k, v] : m) inner.str(k).str(v);
    return str(inner.s);
  }
};

std::string record(std::uint8_t op, std::string_view body) {
  Bytes b;
  b.num(op).num(static_cast<std::uint64_t>(body.size()));
  b.s.append(body);
  return std::move(b.s);
}

// Reads the fields back (resume), each bounds-checked: nullopt past the end.
struct Reader {
  std::string_view s;
  std::size_t at = 0;
  bool ok = true;
  template <typename T>
  T num() {
    if (s.size() - at < sizeof(T) || at > s.size()) {
      ok = false;
      return 0;
    }
    std::uint64_t v = 0;
    for (std::size_t i = 0; i < sizeof(T); ++i) v |= static_cast<std::uint64_t>(static_cast<unsigned char>(s[at + i])) << (8 * i);
    at += sizeof(T);
    return static_cast<T>(v);
  }
  std::string str() {
    const auto n = num<std::uint32_t>();
    if (!ok || s.size() - at < n) {
      ok = false;
      return {};
    }
    std::string out(s.substr(at, n));
    at += n;
    return out;
  }
  std::map<std::string, std::string> string_map() {
    const std::string bytes = str();
    Reader inner{bytes};
    std::map<std::string, std::string> m;
    while (ok && inner.ok && inner.at < inner.s.size()) {
      auto k = inner.str();
      m[k] = inner.str();
    }
    ok = ok && inner.ok;
    return m;
  }
};

}  // namespace

std::uint32_t crc32(std::string_view bytes, std::uint32_t crc) {
  // zlib takes uInt lengths: in pieces for very large inputs.
  while (!bytes.empty()) {
    const std::size_t n = std::min<std::size_t>(bytes.size(), 1u << 30);
    crc = static_cast<std::uint32_t>(::crc32(crc, reinterpret_cast<const Bytef*>(bytes.data()), static_cast<uInt>(n)));
    bytes.remove_prefix(n);
  }
  return crc;
}

Writer::Writer(const std::filesystem::path& path, std::string_view profile, std::string_view library, bool streamed)
    : path_(path), streamed_(streamed) {
  out_.open(path_, std::ios::binary | std::ios::trunc);  // created now: a folder that cannot hold it fails early
  if (!out_) throw std::runtime_error("cannot write " + path_.string());
  put(kMagic);
  put_record(kHeader, Bytes{}.str(profile).str(library).s);
}

void Writer::emit(std::string_view bytes) {
  if (streamed_)
    out_.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  else
    held_.append(bytes);
}

void Writer::put(std::string_view bytes) {
  emit(bytes);
  data_crc_ = crc32(bytes, data_crc_);
  offset_ += bytes.size();
}

void Writer::put_record(std::uint8_t op, std::string_view body) { put(record(op, body)); }

std::string Writer::schema_body(const Schema& s) { return Bytes{}.num(s.id).str(s.name).str(s.encoding).str(s.data).s; }

std::string Writer::channel_body(const Channel& c) {
  return Bytes{}.num(c.id).num(c.schema_id).str(c.topic).str(c.encoding).string_map(c.metadata).s;
}

std::uint16_t Writer::add_schema(std::string_view name, std::string_view encoding, std::string_view data) {
  for (const auto& s : schemas_)
    if (s.name == name && s.encoding == encoding && s.data == data) return s.id;
  if (schemas_.size() >= 0xfffe) throw std::invalid_argument("mcap: too many schemas");
  Schema s{static_cast<std::uint16_t>(schemas_.size() + 1), std::string(name), std::string(encoding), std::string(data)};
  put_record(kSchema, schema_body(s));
  schemas_.push_back(std::move(s));
  return schemas_.back().id;
}

std::uint16_t Writer::add_channel(std::uint16_t schema_id, std::string_view topic, std::string_view message_encoding,
                                  const std::map<std::string, std::string>& metadata) {
  for (const auto& c : channels_)
    if (c.schema_id == schema_id && c.topic == topic && c.encoding == message_encoding && c.metadata == metadata)
      return c.id;
  if (schema_id == 0 || schema_id > schemas_.size()) throw std::invalid_argument("mcap: unknown schema id");
  if (channels_.size() >= 0xffff) throw std::invalid_argument("mcap: too many channels");
  // Channel ids from 0, in the order they were added.
  Channel c{static_cast<std::uint16_t>(channels_.size()), schema_id, std::string(topic), std::string(message_encoding),
            metadata};
  put_record(kChannel, channel_body(c));
  channels_.push_back(std::move(c));
  return channels_.back().id;
}

void Writer::add_metadata(std::string_view name, const std::map<std::string, std::string>& values) {
  for (const auto& m : metadata_)
    if (m.name == name) return;
  close_chunk();  // a top-level record: after the messages before it
  const std::string rec = record(kMetadata, Bytes{}.str(name).string_map(values).s);
  metadata_.push_back({offset_, rec.size(), std::string(name)});
  put(rec);
}

void Writer::write(std::uint16_t channel, std::uint64_t log_time_ns, std::string_view data) {
  if (channel >= channels_.size()) throw std::invalid_argument("mcap: unknown channel id");
  auto& count = counts_[channel];
  if (chunk_.empty()) chunk_start_ = chunk_end_ = log_time_ns;
  chunk_start_ = std::min(chunk_start_, log_time_ns);
  chunk_end_ = std::max(chunk_end_, log_time_ns);
  chunk_index_[channel].push_back({log_time_ns, chunk_.size()});
  Bytes b;
  b.num(kMessage).num(static_cast<std::uint64_t>(2 + 4 + 8 + 8 + data.size()));
  b.num(channel).num(static_cast<std::uint32_t>(count)).num(log_time_ns).num(log_time_ns);
  chunk_ += b.s;
  chunk_.append(data);
  if (message_count_ == 0) start_time_ = end_time_ = log_time_ns;
  start_time_ = std::min(start_time_, log_time_ns);
  end_time_ = std::max(end_time_, log_time_ns);
  ++count;
  ++message_count_;
}

void Writer::close_chunk() {
  if (chunk_.empty()) return;
  ChunkIndex ix{chunk_start_, chunk_end_, offset_, 0, {}, 0, chunk_.size()};
  Bytes head;  // the chunk record up to its records
  const std::uint64_t body_size = 8 + 8 + 8 + 4 + 4 + 8 + chunk_.size();
  const std::uint32_t records_crc = crc32(chunk_);
  head.num(kChunk).num(body_size).num(chunk_start_).num(chunk_end_).num(static_cast<std::uint64_t>(chunk_.size()));
  head.num(records_crc).str("").num(static_cast<std::uint64_t>(chunk_.size()));
  emit(head.s);
  emit(chunk_);
  // The records are CRC'd once: the data section's CRC continues by
  // combination (zlib's crc32_combine: O(log n), a few hundred operations).
  data_crc_ = static_cast<std::uint32_t>(
      ::crc32_combine(crc32(head.s, data_crc_), records_crc, static_cast<z_off_t>(chunk_.size())));
  offset_ += head.s.size() + chunk_.size();
  ix.length = offset_ - ix.offset;
  const std::uint64_t index_start = offset_;
  for (const auto& [channel, entries] : chunk_index_) {
    Bytes b, list;
    for (const auto& [t, off] : entries) list.num(t).num(off);
    b.num(channel).str(list.s);
    ix.index_offsets[channel] = offset_;
    put_record(kMessageIndex, b.s);
  }
  ix.index_length = offset_ - index_start;
  chunks_.push_back(std::move(ix));
  chunk_.clear();
  chunk_index_.clear();
}

void Writer::flush() {
  out_.flush();
  if (!out_) throw std::runtime_error("error writing " + path_.string());
}

void Writer::finish() {
  if (finished_) return;
  close_chunk();
  put_record(kDataEnd, Bytes{}.num(data_crc_).s);
  // The summary section: each group's records, then where each group is.
  const std::uint64_t summary_start = offset_;
  std::string summary;
  std::vector<std::tuple<std::uint8_t, std::uint64_t, std::uint64_t>> groups;
  auto group = [&](std::uint8_t op, const std::vector<std::string>& bodies) {
    if (bodies.empty()) return;
    const std::uint64_t start = summary_start + summary.size();
    for (const auto& b : bodies) summary += record(op, b);
    groups.emplace_back(op, start, summary_start + summary.size() - start);
  };
  std::vector<std::string> bodies;
  for (const auto& s : schemas_) bodies.push_back(schema_body(s));
  group(kSchema, bodies);
  bodies.clear();
  for (const auto& c : channels_) bodies.push_back(channel_body(c));
  group(kChannel, bodies);
  Bytes stats, counts;
  for (const auto& [channel, n] : counts_) counts.num(channel).num(n);
  stats.num(message_count_).num(static_cast<std::uint16_t>(schemas_.size()));
  stats.num(static_cast<std::uint32_t>(channels_.size())).num(std::uint32_t{0});
  stats.num(static_cast<std::uint32_t>(metadata_.size())).num(static_cast<std::uint32_t>(chunks_.size()));
  stats.num(start_time_).num(end_time_).str(counts.s);
  group(kStatistics, {stats.s});
  bodies.clear();
  for (const auto& m : metadata_) bodies.push_back(Bytes{}.num(m.offset).num(m.length).str(m.name).s);
  group(kMetadataIndex, bodies);
  bodies.clear();
  for (const auto& c : chunks_) {
    Bytes b, offsets;
    for (const auto& [channel, off] : c.index_offsets) offsets.num(channel).num(off);
    b.num(c.start_time).num(c.end_time).num(c.offset).num(c.length).str(offsets.s).num(c.index_length);
    b.str("").num(c.records_size).num(c.records_size);
    bodies.push_back(b.s);
  }
  group(kChunkIndex, bodies);
  const std::uint64_t offsets_start = summary_start + summary.size();
  for (const auto& [op, start, length] : groups) summary += record(kSummaryOffset, Bytes{}.num(op).num(start).num(length).s);
  Bytes footer;
  footer.num(kFooter).num(std::uint64_t{8 + 8 + 4}).num(summary_start).num(offsets_start);
  const std::uint32_t summary_crc = crc32(footer.s, crc32(summary));
  footer.num(summary_crc);
  put(summary);
  put(footer.s);
  put(kMagic);
  if (!streamed_) out_.write(held_.data(), static_cast<std::streamsize>(held_.size()));
  out_.close();
  if (!out_) throw std::runtime_error("error writing " + path_.string());
  finished_ = true;
}

Writer Writer::resume(const std::filesystem::path& path, std::uint64_t until_log_time) {
  std::string file;
  {
    std::ifstream in(path, std::ios::binary);
    if (!in) throw std::runtime_error("cannot resume " + path.string() + ": it is missing");
    file.assign(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
  }
  Writer w;
  w.path_ = path;
  if (file.compare(0, kMagic.size(), kMagic) != 0 || file.size() < kMagic.size() + 9 ||
      static_cast<std::uint8_t>(file[kMagic.size()]) != kHeader)
    throw std::runtime_error("cannot resume " + path.string() + ": not an MCAP file this program wrote");
  // Walk the data section's records; `keep` is where the kept part ends.
  std::size_t at = kMagic.size(), keep = at;
  std::optional<ChunkIndex> pending;  // a chunk whose message indexes are being read
  std::map<std::uint16_t, std::uint64_t> pending_counts;
  std::size_t pending_channels = 0;
  auto accept_pending = [&] {
    for (const auto& [ch, n] : pending_counts) w.counts_[ch] += n, w.message_count_ += n;
    if (w.chunks_.empty()) w.start_time_ = pending->start_time, w.end_time_ = pending->end_time;
    w.start_time_ = std::min(w.start_time_, pending->start_time);
    w.end_time_ = std::max(w.end_time_, pending->end_time);
    w.chunks_.push_back(*pending);
    pending.reset();
    pending_counts.clear();
  };
  while (file.size() - at >= 9) {
    const auto op = static_cast<std::uint8_t>(file[at]);
    Reader len{std::string_view(file).substr(at + 1, 8)};
    const std::uint64_t n = len.num<std::uint64_t>();
    if (n > file.size() - at - 9) break;  // torn
    const std::string_view body = std::string_view(file).substr(at + 9, n);
    Reader r{body};
    if (op == kMessageIndex && pending) {
      const auto ch = r.num<std::uint16_t>();
      const auto list = r.str();
      if (!r.ok) break;
      pending->index_offsets[ch] = at;
      pending->index_length += 9 + n;
      pending_counts[ch] = list.size() / 16;
      at += 9 + n;
      if (pending->index_offsets.size() == pending_channels) {
        accept_pending();
        keep = at;
      }
      continue;
    }
    if (pending) break;  // a chunk without all its message indexes: torn
    if (op == kDataEnd) break;
    if (op == kHeader) {
      // nothing to keep but the bytes
    } else if (op == kSchema) {
      Schema s;
      s.id = r.num<std::uint16_t>();
      s.name = r.str(), s.encoding = r.str(), s.data = r.str();
      if (!r.ok || s.id != w.schemas_.size() + 1) break;
      w.schemas_.push_back(std::move(s));
    } else if (op == kChannel) {
      Channel c;
      c.id = r.num<std::uint16_t>();
      c.schema_id = r.num<std::uint16_t>();
      c.topic = r.str(), c.encoding = r.str();
      c.metadata = r.string_map();
      if (!r.ok || c.id != w.channels_.size()) break;
      w.channels_.push_back(std::move(c));
    } else if (op == kMetadata) {
      const auto name = r.str();
      if (!r.ok) break;
      w.metadata_.push_back({at, 9 + n, name});
    } else if (op == kChunk) {
      ChunkIndex ix{};
      ix.start_time = r.num<std::uint64_t>();
      ix.end_time = r.num<std::uint64_t>();
      ix.records_size = r.num<std::uint64_t>();
      r.num<std::uint32_t>();
      r.str();
      const auto records_len = r.num<std::uint64_t>();
      if (!r.ok || records_len != ix.records_size || ix.end_time > until_log_time) break;
      // Which channels the chunk holds: that many message indexes follow.
      std::map<std::uint16_t, int> held;
      Reader recs{body.substr(r.at, records_len)};
      while (recs.ok && recs.at < recs.s.size()) {
        const auto rop = recs.num<std::uint8_t>();
        const auto rlen = recs.num<std::uint64_t>();
        if (!recs.ok || rlen > recs.s.size() - recs.at) {
          recs.ok = false;
          break;
        }
        if (rop == kMessage) {
          Reader m{recs.s.substr(recs.at, rlen)};
          held[m.num<std::uint16_t>()] = 1;
        }
        recs.at += rlen;
      }
      if (!recs.ok) break;
      ix.offset = at;
      ix.length = 9 + n;
      pending = ix;
      pending_channels = held.size();
      at += 9 + n;
      if (pending_channels == 0) {
        accept_pending();
        keep = at;
      }
      continue;
    } else {
      break;  // nothing else is written in the data section
    }
    at += 9 + n;
    keep = at;
  }
  file.resize(keep);
  std::error_code ec;
  std::filesystem::resize_file(path, keep, ec);
  if (ec) throw std::runtime_error("cannot cut back " + path.string() + ": " + ec.message());
  w.out_.open(path, std::ios::binary | std::ios::app);
  if (!w.out_) throw std::runtime_error("cannot append to " + path.string());
  w.offset_ = keep;
  w.data_crc_ = crc32(file);
  return w;
}

}  // namespace cas::mcap
