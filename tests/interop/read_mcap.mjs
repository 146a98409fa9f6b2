// Reads an OmniKit log with the official TypeScript MCAP libraries, independently of OmniKit's own
// reader, and checks it against an expectation file written by the C++ test:
//   node read_mcap.mjs LOG.mcap EXPECT.json
// EXPECT: {"message_count": N, "topics": {"/imu0": {"count": n, "first_ns": "..", "last_ns": "..",
//          "schema": "sensor_msgs/msg/Imu"}}, "imu_first": {"t_ns": "..", "accel": [x, y, z]},
//          "attachments": ["rig/camchain.yaml"]}
// Prints one line per check; exit code 0 when everything matches.
import { open, readFile } from "node:fs/promises";
import { McapIndexedReader, McapStreamReader } from "@mcap/core";
import { FileHandleReadable } from "@mcap/nodejs";
import { loadDecompressHandlers } from "@mcap/support";
import { parse } from "@foxglove/rosmsg";
import { MessageReader } from "@foxglove/rosmsg2-serialization";

const [logPath, expectPath] = process.argv.slice(2);
if (!logPath || !expectPath) {
  console.error("usage: node read_mcap.mjs LOG.mcap EXPECT.json");
  process.exit(2);
}
const expect = JSON.parse(await readFile(expectPath, "utf8"));
const decompressHandlers = await loadDecompressHandlers();
let failures = 0;
const check = (ok, what) => {
  console.log(`${ok ? "ok  " : "FAIL"} ${what}`);
  if (!ok) failures++;
};

// 1. Streamed, with CRC validation of every chunk.
{
  const reader = new McapStreamReader({ decompressHandlers, validateCrcs: true });
  reader.append(new Uint8Array(await readFile(logPath)));
  const channels = new Map();
  const counts = new Map();
  let messages = 0;
  let footer = false;
  for (let record; (record = reader.nextRecord()); ) {
    if (record.type === "Channel") channels.set(record.id, record.topic);
    if (record.type === "Message") {
      messages++;
      const topic = channels.get(record.channelId);
      counts.set(topic, (counts.get(topic) ?? 0) + 1);
    }
    if (record.type === "Footer") footer = true;
  }
  check(reader.done() && footer, "stream reader reached the footer with every CRC valid");
  check(messages === expect.message_count, `stream reader: ${messages} messages (expected ${expect.message_count})`);
  for (const [topic, e] of Object.entries(expect.topics)) {
    check(counts.get(topic) === e.count, `stream reader: ${topic} ${counts.get(topic)} messages (expected ${e.count})`);
  }
}

// 2. Indexed: summary, statistics, time-ordered messages, timestamps, CDR decoding, attachments.
{
  const handle = await open(logPath, "r");
  const reader = await McapIndexedReader.Initialize({ readable: new FileHandleReadable(handle), decompressHandlers });
  check(reader.statistics?.messageCount === BigInt(expect.message_count),
        `indexed reader: statistics say ${reader.statistics?.messageCount} messages`);
  const byTopic = new Map();
  const decoders = new Map();
  for (const ch of reader.channelsById.values()) {
    const schema = reader.schemasById.get(ch.schemaId);
    byTopic.set(ch.topic, { schema: schema?.name, count: 0, first: undefined, last: undefined });
    if (schema?.encoding === "ros2msg" && ch.messageEncoding === "cdr") {
      decoders.set(ch.id, new MessageReader(parse(new TextDecoder().decode(schema.data), { ros2: true })));
    }
  }
  let previous = -1n;
  let ordered = true;
  let imuFirst;
  const lastDecoded = new Map();
  for await (const m of reader.readMessages({ validateCrcs: true })) {
    const topic = reader.channelsById.get(m.channelId).topic;
    const t = byTopic.get(topic);
    if (m.logTime < previous) ordered = false;
    previous = m.logTime;
    t.count++;
    t.first ??= m.logTime;
    t.last = m.logTime;
    const decoded = decoders.get(m.channelId)?.readMessage(m.data);
    if (topic === "/imu0" && imuFirst === undefined) imuFirst = { logTime: m.logTime, msg: decoded };
    if (decoded) lastDecoded.set(topic, decoded);
    if (decoded?.header) {
      const stamp = BigInt(decoded.header.stamp.sec) * 1000000000n + BigInt(decoded.header.stamp.nanosec);
      if (stamp !== m.logTime) {
        check(false, `${topic}: header stamp ${stamp} differs from log time ${m.logTime}`);
      }
    }
  }
  check(ordered, "indexed reader: messages in log-time order");
  for (const [topic, e] of Object.entries(expect.topics)) {
    const t = byTopic.get(topic);
    check(t !== undefined && t.schema === e.schema, `${topic}: schema ${t?.schema}`);
    check(t?.count === e.count, `${topic}: ${t?.count} messages`);
    check(t?.first === BigInt(e.first_ns) && t?.last === BigInt(e.last_ns), `${topic}: first ${t?.first} last ${t?.last} ns`);
  }
  if (expect.imu_first) {
    const a = imuFirst?.msg?.linear_acceleration;
    const same = a && a.x === expect.imu_first.accel[0] && a.y === expect.imu_first.accel[1] && a.z === expect.imu_first.accel[2];
    check(imuFirst?.logTime === BigInt(expect.imu_first.t_ns) && same,
          `/imu0 first sample decoded through its ros2msg schema: ${JSON.stringify(a)}`);
  }
  if (expect.tf_static) {  // The rig as a frame tree: parent -> child, decoded independently.
    const tf = lastDecoded.get("/tf_static")?.transforms ?? [];
    const got = tf.map((t) => `${t.header.frame_id} -> ${t.child_frame_id}`);
    check(JSON.stringify(got) === JSON.stringify(expect.tf_static), `/tf_static: ${got.join(", ")}`);
    const first = tf[0]?.transform;
    if (expect.tf_static_first) {
      const e = expect.tf_static_first;
      const close = (a, b) => Math.abs(a - b) < 1e-12;
      check(first && close(first.translation.x, e[0]) && close(first.translation.y, e[1]) && close(first.translation.z, e[2]) &&
            close(first.rotation.x, e[3]) && close(first.rotation.y, e[4]) && close(first.rotation.z, e[5]) && close(first.rotation.w, e[6]),
            `/tf_static: first transform ${JSON.stringify(first)}`);
    }
  }
  for (const [topic, n] of Object.entries(expect.last_path_poses ?? {})) {
    const path = lastDecoded.get(topic);
    check(path?.poses?.length === n, `${topic}: the last Path holds ${path?.poses?.length} poses (expected ${n})`);
  }
  const names = [];
  for await (const a of reader.readAttachments({ validateCrcs: true })) names.push(a.name);
  for (const name of expect.attachments ?? []) check(names.includes(name), `attachment ${name}`);
  await handle.close();
}

console.log(failures === 0 ? "interop: all checks passed" : `interop: ${failures} check(s) failed`);
process.exit(failures === 0 ? 0 : 1);
