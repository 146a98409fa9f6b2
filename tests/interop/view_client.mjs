// A Foxglove WebSocket client made of the reference libraries (@foxglove/ws-protocol over `ws`),
// independent of OmniKit: connects with a subprotocol, lists the channels, subscribes, decodes
// every CDR payload with @foxglove/rosmsg2-serialization, and with --log compares each received
// message byte for byte with the log (read by @mcap/core). Writes what it saw as JSON.
//
//   node view_client.mjs URL OUT.json [--subprotocol foxglove.websocket.v1] [--topics all|/imu0,/tf_static]
//        [--log LOG.mcap] [--bad] [--slow N] [--seconds S] [--seek-after N]
// --seek-after N: after N messages, the playback controls: a rate out of range, a read-only
// parameter, then a seek to the start (its reply and the timeline going back are recorded).
import { readFile, writeFile, open } from "node:fs/promises";
import wsProtocol from "@foxglove/ws-protocol";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";
import { McapIndexedReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers } from "@mcap/support";
import WebSocket from "ws";

const { FoxgloveClient } = wsProtocol;
const [url, outPath, ...rest] = process.argv.slice(2);
const opt = { subprotocol: FoxgloveClient.SUPPORTED_SUBPROTOCOL, topics: "all", seconds: 60, slow: 0, bad: false, log: "" };
for (let i = 0; i < rest.length; i++) {
  const k = rest[i].replace(/^--/, "");
  if (k === "bad") opt.bad = true;
  else opt[k] = rest[++i];
}

// The log's messages by topic and log time (the reference the stream must equal).
const logMessages = new Map();
if (opt.log) {
  const handle = await open(opt.log, "r");
  const reader = await McapIndexedReader.Initialize({ readable: new FileHandleReadable(handle), decompressHandlers: await loadDecompressHandlers() });
  for await (const m of reader.readMessages()) {
    const topic = reader.channelsById.get(m.channelId).topic;
    logMessages.set(`${topic}@${m.logTime}`, m.data);
  }
  await handle.close();
}

function connect(subprotocol) {
  return new Promise((resolve, reject) => {
    const deadline = Date.now() + 20000;
    const attempt = () => {
      const ws = new WebSocket(url, [subprotocol]);
      ws.once("open", () => resolve(ws));
      ws.once("error", (e) => (Date.now() < deadline ? setTimeout(attempt, 100) : reject(e)));
    };
    attempt();
  });
}

const seen = { seek_ack: false, went_back: false, seek_errors: [], subprotocol: "", serverInfo: null, channels: {}, topics: {}, statuses: [], mismatches: [], compared: 0, bad_sent: 0, closed: false };

// Clients that subscribe to everything and never read (their socket paused).
const slow = [];
for (let i = 0; i < Number(opt.slow); i++) {
  const ws = await connect(opt.subprotocol);
  ws.on("message", (data, isBinary) => {
    if (isBinary) return;
    const m = JSON.parse(data.toString());
    if (m.op !== "advertise") return;
    ws.send(JSON.stringify({ op: "subscribe", subscriptions: m.channels.map((c) => ({ id: c.id, channelId: c.id })) }));
    setTimeout(() => ws._socket.pause(), 50);
  });
  slow.push(ws);
}

// The client's handlers must be on the socket before its first message: a fresh socket, the
// server known to be up (the probe above, or a slow client's connection).
(await connect(opt.subprotocol)).close();
const ws = new WebSocket(url, [opt.subprotocol]);
const client = new FoxgloveClient({ ws });
ws.on("open", () => (seen.subprotocol = ws.protocol));
const wanted = opt.topics === "all" ? null : new Set(opt.topics.split(","));
const subs = new Map();  // subscription id -> {topic, reader}
client.on("serverInfo", (info) => {
  seen.serverInfo = info;
  if (!opt.bad) return;
  const bad = [
    "not json", '{"op":"subscribe"}', '{"op":"subscribe","subscriptions":[{"id":900,"channelId":99999}]}',
    '{"op":"advertise","channels":[{"id":1,"topic":"/x","encoding":"cdr","schemaName":"a"}]}', '{"op":"setParameters","parameters":[{"name":"nope","value":1}]}',
    "[".repeat(5000), '{"op":42}', '{"op":"subscribe","subscriptions":[{"id":-1,"channelId":1.5}]}',
  ];
  for (const b of bad) ws.send(b);
  ws.send(new Uint8Array([0x01, 0, 0, 0, 0, 1, 2, 3]));  // Client message data: no clientPublish.
  ws.send(new Uint8Array([0x7f]));
  ws.send(new Uint8Array([0x02, 1, 0, 0, 0, 2, 0, 0, 0, 255, 255, 255, 255]));  // Service call, encoding beyond the message.
  seen.bad_sent = bad.length + 3;
});
client.on("status", (s) => seen.statuses.push(s));
client.on("parameterValues", (p) => {
  if (p.id === "seek") seen.seek_ack = p.parameters.some((x) => x.name === "playback.seek_s" && x.value === 0);
});
let total = 0, lastT = 0n, sought = false;
client.on("advertise", (channels) => {
  for (const c of channels) {
    seen.channels[c.topic] = { schemaName: c.schemaName, encoding: c.encoding, schemaEncoding: c.schemaEncoding };
    if (wanted && !wanted.has(c.topic)) continue;
    const reader = new MessageReader(parse(c.schema, { ros2: true }));
    const id = client.subscribe(c.id);
    subs.set(id, { topic: c.topic, reader });
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  const s = subs.get(subscriptionId);
  if (!s) return;
  const t = (seen.topics[s.topic] ??= { count: 0, decoded: 0, first_ns: null, last_ns: null, sample: null });
  t.count++;
  total++;
  if (sought && timestamp < lastT) seen.went_back = true;
  lastT = timestamp > lastT || !sought ? timestamp : lastT;
  if (opt["seek-after"] && total === Number(opt["seek-after"]) && !sought) {
    sought = true;
    client.setParameters([{ name: "playback.rate", value: 1000 }], "bad-rate");
    client.setParameters([{ name: "log", value: "/etc/passwd" }], "read-only");
    client.setParameters([{ name: "playback.seek_s", value: 0 }], "seek");
  }
  t.first_ns ??= timestamp.toString();
  t.last_ns = timestamp.toString();
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  try {
    const msg = s.reader.readMessage(bytes);
    t.decoded++;
    if (t.sample === null) {
      t.sample = JSON.parse(JSON.stringify(msg, (k, v) => (ArrayBuffer.isView(v) ? { bytes: v.length } : typeof v === "bigint" ? v.toString() : v)));
    }
  } catch (e) {
    seen.mismatches.push(`${s.topic}: does not decode: ${e}`);
  }
  if (opt.log) {
    const ref = logMessages.get(`${s.topic}@${timestamp}`);
    seen.compared++;
    if (!ref) seen.mismatches.push(`${s.topic}@${timestamp}: not in the log`);
    else if (Buffer.compare(Buffer.from(ref), Buffer.from(bytes)) !== 0) seen.mismatches.push(`${s.topic}@${timestamp}: bytes differ from the log's`);
  }
});

// A second client on the other subprotocol name: it must be accepted and told the same channels.
const other = opt.subprotocol === "foxglove.websocket.v1" ? "foxglove.sdk.v1" : "foxglove.websocket.v1";
const ws2 = new WebSocket(url, [other]);
seen.other_server_info = await new Promise((resolve) => {
  ws2.on("message", (data, isBinary) => {
    if (!isBinary && JSON.parse(data.toString()).op === "serverInfo") resolve(true);
  });
  ws2.on("error", () => resolve(false));
  setTimeout(() => resolve(false), 5000);
});
seen.other_subprotocol = ws2.protocol;
ws2.close();

await new Promise((resolve) => {
  ws.on("close", () => { seen.closed = true; resolve(); });
  setTimeout(resolve, Number(opt.seconds) * 1000);
});
for (const s of slow) s.terminate();
await writeFile(outPath, JSON.stringify(seen, null, 1));
console.log(`view client: ${Object.keys(seen.channels).length} channels, ${seen.compared} compared, ${seen.mismatches.length} mismatches, ` +
            `${seen.statuses.length} statuses, closed by the server: ${seen.closed}`);
process.exit(0);
