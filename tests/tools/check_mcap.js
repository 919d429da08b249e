#!/usr/bin/env node
// Reads a run.mcap with the reference reader (@mcap/core) and checks it:
//   node check_mcap.js FILE [--metrics METRICS_CSV] [--period N] [--robots N]
// - McapIndexedReader over a file readable: the footer, the summary (its CRC),
//   the statistics, schemas, channels and chunk indexes, and every message
//   read through the index with the chunks' CRCs validated;
// - McapStreamReader over the whole file with CRC validation: every record
//   in order, the data section's CRC in Data End checked here too;
// - each message is JSON of its channel's jsonschema (parsed; the grids'
//   data sizes against their strides); the message counts per channel
//   against the statistics and, with --metrics, against metrics.csv: one
//   /metrics message per row with the same numbers, one /robots per step,
//   the whole maps at the steps the recorder's rule gives and the changes in
//   between adding up to them (docs/watching.md).
// Prints {"topic": count, ...} on success; exits 1 with a message otherwise.
// NODE_PATH must reach node_modules/@mcap/core (tests/tools/test_mcap.sh).
"use strict";
const fs = require("fs");
const { McapIndexedReader, McapStreamReader } = require("@mcap/core");

function fail(msg) {
  console.error(`check_mcap: ${msg}`);
  process.exit(1);
}

// CRC-32 (zlib's), independent of the writer's.
const table = new Uint32Array(256).map((_, n) => {
  let c = n;
  for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
  return c >>> 0;
});
function crc32(buf) {
  let c = 0xffffffff;
  for (let i = 0; i < buf.length; i++) c = table[(c ^ buf[i]) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
}

async function main() {
  const args = process.argv.slice(2);
  const file = args[0];
  const opt = (name) => {
    const i = args.indexOf(name);
    return i >= 0 ? args[i + 1] : undefined;
  };
  const buf = fs.readFileSync(file);
  const fd = fs.openSync(file, "r");
  const readable = {
    size: async () => BigInt(buf.length),
    read: async (offset, length) => {
      const out = new Uint8Array(Number(length));
      fs.readSync(fd, out, 0, Number(length), Number(offset));
      return out;
    },
  };
  const reader = await McapIndexedReader.Initialize({ readable });
  const stats = reader.statistics;
  if (!stats) fail("no statistics record");
  if (reader.chunkIndexes.length !== stats.chunkCount) fail("chunk indexes differ from the statistics' chunk count");
  if (reader.footer.summaryCrc === 0) fail("the footer has no summary CRC");
  const topics = new Map();
  for (const [id, ch] of reader.channelsById) {
    const schema = reader.schemasById.get(ch.schemaId);
    if (!schema || schema.encoding !== "jsonschema" || ch.messageEncoding !== "json") fail(`channel ${ch.topic}: not JSON with a jsonschema`);
    const s = JSON.parse(new TextDecoder().decode(schema.data));
    if (s.title !== schema.name) fail(`schema ${schema.name}: its title is ${s.title}`);
    topics.set(id, ch.topic);
  }
  // Every message through the index (chunk CRCs validated).
  const counts = {};
  const byTopic = {};
  let last = -1n;
  for await (const m of reader.readMessages({ validateCrcs: true })) {
    const topic = topics.get(m.channelId);
    if (m.logTime < last) fail("messages out of log-time order");
    last = m.logTime;
    if (m.logTime % 1000000000n !== 0n) fail(`${topic}: log time ${m.logTime} is not a whole step`);
    if (m.publishTime !== m.logTime) fail(`${topic}: publish time differs from log time`);
    const j = JSON.parse(new TextDecoder().decode(m.data));
    counts[topic] = (counts[topic] || 0) + 1;
    (byTopic[topic] = byTopic[topic] || []).push({ t: Number(m.logTime / 1000000000n), j, seq: m.sequence });
    if (j.timestamp && BigInt(j.timestamp.sec) * 1000000000n + BigInt(j.timestamp.nsec) !== m.logTime)
      fail(`${topic}: the message's timestamp is not its log time`);
    if (j.column_count !== undefined) {
      const data = Buffer.from(j.data, "base64");
      if (j.row_stride !== j.column_count * j.cell_stride || data.length % j.row_stride !== 0)
        fail(`${topic}: grid data of ${data.length} bytes does not fit its strides`);
    }
  }
  for (const [id, topic] of topics) {
    const n = Number(stats.channelMessageCounts.get(id) || 0n);
    if (n !== (counts[topic] || 0)) fail(`${topic}: ${counts[topic] || 0} messages read, the statistics say ${n}`);
    (byTopic[topic] || []).forEach((m, i) => {
      if (m.seq !== i) fail(`${topic}: sequence ${m.seq} at message ${i}`);
    });
  }
  if (Number(stats.messageCount) !== Object.values(counts).reduce((a, b) => a + b, 0)) fail("message count differs");
  // Every record in order, with CRCs (the stream reader validates the
  // chunks' and yields the records inside them).
  const stream = new McapStreamReader({ validateCrcs: true });
  stream.append(buf);
  const kinds = {};
  let dataEndCrc;
  for (let r; (r = stream.nextRecord()); ) {
    kinds[r.type] = (kinds[r.type] || 0) + 1;
    if (r.type === "DataEnd") dataEndCrc = r.dataSectionCrc;
  }
  if (!stream.done()) fail("the stream reader did not reach the end magic");
  if (dataEndCrc === undefined) fail("no Data End record");
  if ((kinds.Message || 0) !== Number(stats.messageCount)) fail("the stream reader read another number of messages");
  // The top-level records, walked here: the chunks and the Data End's CRC.
  let chunks = 0, indexes = 0, at = 8;
  for (;;) {
    const op = buf[at];
    const len = Number(buf.readBigUInt64LE(at + 1));
    if (op === 0x06) chunks++;
    if (op === 0x07) indexes++;
    if (op === 0x0f) {
      if (buf.readUInt32LE(at + 9) !== dataEndCrc || dataEndCrc !== crc32(buf.subarray(0, at)))
        fail("the data section's CRC is wrong");
      break;
    }
    at += 9 + len;
    if (at + 9 > buf.length) fail("no Data End record in the data section");
  }
  const summaryStart = Number(reader.footer.summaryStart);
  const footerAt = buf.length - 8 - 29;
  if (reader.footer.summaryCrc !== crc32(buf.subarray(summaryStart, footerAt + 25))) fail("the summary CRC is wrong");
  if (chunks !== stats.chunkCount) fail("chunk records differ from the statistics");
  if (indexes < stats.chunkCount) fail("chunks without message indexes");

  const metricsFile = opt("--metrics");
  if (metricsFile) {
    const lines = fs.readFileSync(metricsFile, "utf8").trim().split("\n");
    const header = lines[0].split(",");
    const rows = lines.slice(1).map((l) => l.split(","));
    const metrics = byTopic["/metrics"] || [];
    if (metrics.length !== rows.length) fail(`${metrics.length} /metrics messages for ${rows.length} rows of metrics.csv`);
    rows.forEach((row, i) => {
      const m = metrics[i].j;
      if (Object.keys(m).join(",") !== header.join(",")) fail(`/metrics ${i}: keys ${Object.keys(m)} are not the columns`);
      header.forEach((col, c) => {
        if (m[col] !== parseFloat(row[c])) fail(`/metrics step ${row[0]}: ${col} = ${m[col]}, metrics.csv has ${row[c]}`);
      });
      if (metrics[i].t !== m.step) fail(`/metrics step ${m.step} logged at ${metrics[i].t} s`);
    });
    if ((counts["/robots"] || 0) !== rows.length) fail("not one /robots message per step");
    // The whole maps at step 1, every PERIOD steps and the last; the changes
    // at every step, which applied to one whole map give the next, bit for bit.
    const period = Number(opt("--period") || 25);
    const steps = rows.length;
    const expected = [];
    for (let k = 1; k <= steps; k++) if (k === 1 || k === steps || k % period === 0) expected.push(k);
    const maps = { "/map/fused": "fused", "/map/error_bound": "error_bound", "/map/error_probability": "error_probability" };
    const changes = byTopic["/map/changes"] || [];
    if (changes.length !== steps || changes.some((m, i) => m.j.step !== i + 1 || m.t !== i + 1))
      fail("not one /map/changes message per step");
    for (const [t, key] of Object.entries(maps)) {
      const got = byTopic[t] || [];
      if (got.map((m) => m.t).join(",") !== expected.join(",")) fail(`${t} at steps ${got.map((m) => m.t)}, expected ${expected}`);
      const width = key === "fused" ? 1 : 4;
      let state = null;
      let next = 0;
      for (const c of changes) {
        if (state) {
          const cells = Buffer.from(c.j.cells, "base64");
          const values = Buffer.from(c.j[key], "base64");
          if (cells.length !== 4 * c.j.count || values.length !== width * c.j.count) fail(`${t}: changes of step ${c.j.step} have the wrong sizes`);
          for (let i = 0; i < c.j.count; i++) values.copy(state, cells.readUInt32LE(4 * i) * width, width * i, width * (i + 1));
        }
        if (next < got.length && got[next].t === c.j.step) {
          const whole = Buffer.from(got[next].j.data, "base64");
          if (state && !whole.equals(state)) fail(`${t}: the changes up to step ${c.j.step} do not give its whole map`);
          state = whole;
          next++;
        }
      }
    }
    const robots = opt("--robots");
    if (robots && byTopic["/robots"].some((m) => m.j.entities.length !== Number(robots)))
      fail(`a /robots message without ${robots} entities`);
  }
  for (const t of ["/channel/power_db", "/channel/connected", "/map/truth", "/base_station"])
    if (counts[t] !== 1) fail(`${t}: ${counts[t] || 0} messages, expected 1`);
  if (!reader.metadataIndexes.some((m) => m.name === "scenario")) fail("no scenario metadata");
  console.log(JSON.stringify(counts));
}

main().catch((e) => fail(e.stack || String(e)));
