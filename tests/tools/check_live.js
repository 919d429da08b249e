#!/usr/bin/env node
// A client of the live stream (cas_sim / base_station --live), with the
// Foxglove reference client (@foxglove/ws-protocol's FoxgloveClient over the
// `ws` package), and a comparison of what it received with run.mcap read by
// @mcap/core:
//   node check_live.js listen URL OUT.json [--subprotocol P] [--drop-after N] [--timeout S]
//       subscribes to every advertised channel and writes, when the server
//       closes, {serverInfo, channels, messages: {topic: [[t_ns, base64]]},
//       times: [t_ns...]}; --drop-after N closes the connection after N
//       messages (a client that leaves mid-run)
//   node check_live.js stuck URL             subscribes to everything, then never reads
//   node check_live.js hostile URL           sends malformed messages, then listens as `listen`
//                                            does (OUT.json as the third argument)
//   node check_live.js compare OUT.json run.mcap [--complete]
//       every channel's messages are the recording's from some point on
//       (a late joiner's catch-up: the latched messages), the same bytes and
//       times; the history channels (/metrics, /log) and, with --complete,
//       every channel are whole; the time op reached the last step
// NODE_PATH must reach @foxglove/ws-protocol, ws and @mcap/core (tests/tools/test_live.sh).
"use strict";
const fs = require("fs");

function fail(msg) {
  console.error(`check_live: ${msg}`);
  process.exit(1);
}

function opt(args, name, dflt) {
  const i = args.indexOf(name);
  return i >= 0 ? args[i + 1] : dflt;
}

function connect(url, subprotocol) {
  const { FoxgloveClient } = require("@foxglove/ws-protocol");
  const { WebSocket } = require("ws");
  const ws = new WebSocket(url, [subprotocol || FoxgloveClient.SUPPORTED_SUBPROTOCOL]);
  return { ws, client: new FoxgloveClient({ ws }) };
}

function listen(url, out, args, before) {
  const { ws, client } = connect(url, opt(args, "--subprotocol"));
  const dropAfter = Number(opt(args, "--drop-after", "0"));
  const timeout = Number(opt(args, "--timeout", "120"));
  const got = { serverInfo: null, channels: [], messages: {}, times: [], statuses: [] };
  const topicOfSub = new Map();
  let count = 0;
  const timer = setTimeout(() => fail(`no end of the stream after ${timeout} s`), timeout * 1000);
  const save = () => {
    clearTimeout(timer);
    fs.writeFileSync(out, JSON.stringify(got));
    process.exit(0);
  };
  client.on("error", (e) => fail(`client error: ${e && e.message}`));
  client.on("open", () => before && before(ws));
  client.on("serverInfo", (info) => (got.serverInfo = info));
  client.on("status", (s) => got.statuses.push(s));
  client.on("advertise", (channels) => {
    for (const ch of channels) {
      got.channels.push(ch);
      topicOfSub.set(client.subscribe(ch.id), ch.topic);
    }
  });
  client.on("message", ({ subscriptionId, timestamp, data }) => {
    const topic = topicOfSub.get(subscriptionId);
    if (topic === undefined) fail(`a message for subscription ${subscriptionId}, never made`);
    const bytes = Buffer.from(data.buffer, data.byteOffset, data.byteLength);
    (got.messages[topic] = got.messages[topic] || []).push([timestamp.toString(), bytes.toString("base64")]);
    if (dropAfter && ++count === dropAfter) {
      got.dropped = true;
      ws.terminate();  // gone without a close handshake, mid-run
      save();
    }
  });
  client.on("time", ({ timestamp }) => got.times.push(timestamp.toString()));
  client.on("close", save);
}

function stuck(url) {
  const { ws, client } = connect(url);
  client.on("error", () => {});
  client.on("advertise", (channels) => {
    for (const ch of channels) client.subscribe(ch.id);
    // Never read again: the server's queue for this client only grows.
    setTimeout(() => ws._socket.pause(), 0);
  });
  client.on("close", () => process.exit(0));
  setTimeout(() => process.exit(0), 120000);
}

function hostile(url, out, args) {
  listen(url, out, args, (ws) => {
    ws.send("this is not JSON");
    ws.send(JSON.stringify({ op: "subscribe" }));
    ws.send(JSON.stringify({ op: "subscribe", subscriptions: [{ id: 7, channelId: 99999 }, { id: -1, channelId: 1 }] }));
    ws.send(JSON.stringify({ op: "unsubscribe", subscriptionIds: [12345] }));
    ws.send(JSON.stringify({ op: "setParameters", parameters: [] }));
    ws.send(JSON.stringify([1, 2, 3]));
    ws.send(Buffer.from([0x01, 0, 0, 0, 0, 0xff]));
  });
}

async function compare(outFile, mcapFile, args) {
  const { McapIndexedReader } = require("@mcap/core");
  const got = JSON.parse(fs.readFileSync(outFile, "utf8"));
  const buf = fs.readFileSync(mcapFile);
  const reader = await McapIndexedReader.Initialize({
    readable: { size: async () => BigInt(buf.length), read: async (o, l) => buf.subarray(Number(o), Number(o + l)) },
  });
  const rec = {};
  const topics = new Map();
  for (const [id, ch] of reader.channelsById) topics.set(id, ch);
  for await (const m of reader.readMessages()) {
    const topic = topics.get(m.channelId).topic;
    (rec[topic] = rec[topic] || []).push([m.logTime.toString(), Buffer.from(m.data).toString("base64")]);
  }
  if (!got.serverInfo || !got.serverInfo.capabilities.includes("time")) fail("no serverInfo with the time capability");
  // The advertised channels are the recording's, with their schemas.
  for (const [, ch] of topics) {
    const adv = got.channels.find((c) => c.topic === ch.topic);
    if (!adv) fail(`${ch.topic}: in the recording, not advertised`);
    const schema = reader.schemasById.get(ch.schemaId);
    if (adv.schemaName !== schema.name || adv.schema !== new TextDecoder().decode(schema.data) ||
        adv.encoding !== "json" || adv.schemaEncoding !== "jsonschema")
      fail(`${ch.topic}: advertised as ${adv.schemaName}/${adv.encoding}, recorded as ${schema.name}`);
  }
  const complete = args.includes("--complete");
  const summary = {};
  for (const topic of Object.keys(rec)) {
    const r = rec[topic], g = got.messages[topic] || [];
    if (g.length === 0) fail(`${topic}: nothing received`);
    const from = r.length - g.length;
    if (from < 0) fail(`${topic}: ${g.length} messages received, ${r.length} recorded`);
    g.forEach(([t, d], i) => {
      if (t !== r[from + i][0] || d !== r[from + i][1])
        fail(`${topic}: message ${i} of ${g.length} received is not the recording's message ${from + i} (time ${t})`);
    });
    if ((complete || topic === "/metrics" || topic === "/log") && from !== 0)
      fail(`${topic}: the first ${from} of ${r.length} messages are missing`);
    summary[topic] = g.length;
  }
  const last = rec["/metrics"][rec["/metrics"].length - 1][0];
  if (got.times.length === 0 || got.times[got.times.length - 1] !== last)
    fail(`the time op ended at ${got.times[got.times.length - 1]}, the run's last step is at ${last}`);
  console.log(JSON.stringify(summary));
}

const args = process.argv.slice(2);
const [mode, a, b] = args;
if (mode === "listen") listen(a, b, args);
else if (mode === "stuck") stuck(a);
else if (mode === "hostile") hostile(a, b, args);
else if (mode === "compare") compare(a, b, args).catch((e) => fail(e.stack || String(e)));
else fail("usage: check_live.js listen|stuck|hostile|compare ...");
