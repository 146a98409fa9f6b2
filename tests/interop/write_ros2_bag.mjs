// Writes a small ROS 2 bag (rosbag2 layout: a folder with metadata.yaml and an MCAP storage file)
// with the official TypeScript MCAP writer and Foxglove's CDR serializer, independent of OmniKit's
// code, for the bag reader's tests; and the same messages as JSON (CDR bytes in base64) for a
// sqlite3 (.db3) copy that write_ros2_db3.py makes.
//   node write_ros2_bag.mjs OUT_DIR
// Two cameras (cam0 sensor_msgs/msg/Image mono8, cam1 CompressedImage PNG), IMU, PoseStamped, tf.
import { mkdir, open, writeFile } from "node:fs/promises";
import { deflateSync } from "node:zlib";
import { McapWriter } from "@mcap/core";
import { FileHandleWritable } from "@mcap/nodejs";
import { parse } from "@foxglove/rosmsg";
import { MessageWriter } from "@foxglove/rosmsg2-serialization";

const out = process.argv[2];
if (!out) {
  console.error("usage: node write_ros2_bag.mjs OUT_DIR");
  process.exit(2);
}
const W = 64, H = 48, FRAMES = 10;
const T0 = 1700000000n * 1000000000n + 250000000n;

const SEP = "\n" + "=".repeat(80) + "\n";
const dep = (name, def) => SEP + "MSG: " + name + "\n" + def;
const time = "int32 sec\nuint32 nanosec";
const header = "builtin_interfaces/Time stamp\nstring frame_id";
const vec3 = "float64 x\nfloat64 y\nfloat64 z";
const quat = "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1";
const defs = {
  "sensor_msgs/msg/Image": "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data" +
    dep("std_msgs/Header", header) + dep("builtin_interfaces/Time", time),
  "sensor_msgs/msg/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data" + dep("std_msgs/Header", header) + dep("builtin_interfaces/Time", time),
  "sensor_msgs/msg/Imu": "std_msgs/Header header\ngeometry_msgs/Quaternion orientation\nfloat64[9] orientation_covariance\n" +
    "geometry_msgs/Vector3 angular_velocity\nfloat64[9] angular_velocity_covariance\ngeometry_msgs/Vector3 linear_acceleration\n" +
    "float64[9] linear_acceleration_covariance" + dep("std_msgs/Header", header) + dep("builtin_interfaces/Time", time) +
    dep("geometry_msgs/Quaternion", quat) + dep("geometry_msgs/Vector3", vec3),
  "geometry_msgs/msg/PoseStamped": "std_msgs/Header header\ngeometry_msgs/Pose pose" + dep("std_msgs/Header", header) +
    dep("builtin_interfaces/Time", time) + dep("geometry_msgs/Pose", "geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation") +
    dep("geometry_msgs/Point", vec3) + dep("geometry_msgs/Quaternion", quat),
  "tf2_msgs/msg/TFMessage": "geometry_msgs/TransformStamped[] transforms" +
    dep("geometry_msgs/TransformStamped", "std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform") +
    dep("std_msgs/Header", header) + dep("builtin_interfaces/Time", time) +
    dep("geometry_msgs/Transform", "geometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation") +
    dep("geometry_msgs/Vector3", vec3) + dep("geometry_msgs/Quaternion", quat),
};
const writers = Object.fromEntries(Object.entries(defs).map(([t, d]) => [t, new MessageWriter(parse(d, { ros2: true }))]));

// A grayscale 8-bit PNG (no filter, zlib).
const crcTable = Array.from({ length: 256 }, (_, n) => {
  let c = n;
  for (let k = 0; k < 8; k++) c = c & 1 ? 0xedb88320 ^ (c >>> 1) : c >>> 1;
  return c >>> 0;
});
const crc32 = (buf) => {
  let c = 0xffffffff;
  for (const b of buf) c = crcTable[(c ^ b) & 0xff] ^ (c >>> 8);
  return (c ^ 0xffffffff) >>> 0;
};
const chunk = (kind, data) => {
  const len = Buffer.alloc(4), crc = Buffer.alloc(4);
  len.writeUInt32BE(data.length);
  const body = Buffer.concat([Buffer.from(kind, "ascii"), data]);
  crc.writeUInt32BE(crc32(body));
  return Buffer.concat([len, body, crc]);
};
const png = (px) => {
  const raw = Buffer.alloc((W + 1) * H);
  for (let y = 0; y < H; y++) for (let x = 0; x < W; x++) raw[y * (W + 1) + 1 + x] = px[y * W + x];
  const ihdr = Buffer.alloc(13);
  ihdr.writeUInt32BE(W, 0);
  ihdr.writeUInt32BE(H, 4);
  ihdr[8] = 8;
  return Buffer.concat([Buffer.from([0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a]), chunk("IHDR", ihdr), chunk("IDAT", deflateSync(raw)), chunk("IEND", Buffer.alloc(0))]);
};
const pattern = (frame, cam) => {
  const px = new Uint8Array(W * H);
  for (let y = 0; y < H; y++) for (let x = 0; x < W; x++) px[y * W + x] = (x * 3 + y * 5 + frame * 7 + cam * 11) % 256;
  return px;
};
const stamp = (ns) => ({ sec: Number(ns / 1000000000n), nanosec: Number(ns % 1000000000n) });

const msgs = [];  // [topic, type, log time (ns), message]
const manifest = { frames: FRAMES, imu: [], poses: [], counts: {} };
for (let k = 0; k < FRAMES; k++) {
  const t = T0 + BigInt(k) * 50000000n;
  msgs.push(["/cam0/image_raw", "sensor_msgs/msg/Image", t + 3000000n,
    { header: { stamp: stamp(t), frame_id: "cam0" }, height: H, width: W, encoding: "mono8", is_bigendian: 0, step: W, data: pattern(k, 0) }]);
  msgs.push(["/cam1/image_raw/compressed", "sensor_msgs/msg/CompressedImage", t + 4000000n,
    { header: { stamp: stamp(t), frame_id: "cam1" }, format: "png", data: png(pattern(k, 1)) }]);
}
for (let k = 0; k < FRAMES * 10; k++) {
  const t = T0 - 20000000n + BigInt(k) * 5000000n;
  const g = [0.01 * k, -0.02, 0.5], a = [0.1, 0.2 * (k % 3), 9.81];
  msgs.push(["/imu0", "sensor_msgs/msg/Imu", t + 500000n, {
    header: { stamp: stamp(t), frame_id: "imu" }, orientation: { x: 0, y: 0, z: 0, w: 1 }, orientation_covariance: new Float64Array(9),
    angular_velocity: { x: g[0], y: g[1], z: g[2] }, angular_velocity_covariance: new Float64Array(9),
    linear_acceleration: { x: a[0], y: a[1], z: a[2] }, linear_acceleration_covariance: new Float64Array(9) }]);
  manifest.imu.push([t.toString(), ...g, ...a]);
}
for (let k = 0; k < FRAMES * 5; k++) {
  const t = T0 + BigInt(k) * 10000000n;
  const pose = { position: { x: 0.1 * k, y: 1, z: -0.5 }, orientation: { x: 0, y: 0, z: 0, w: 1 } };
  msgs.push(["/mocap/pose", "geometry_msgs/msg/PoseStamped", t + 2000000n, { header: { stamp: stamp(t), frame_id: "world" }, pose }]);
  msgs.push(["/tf", "tf2_msgs/msg/TFMessage", t + 2000000n, { transforms: [
    { header: { stamp: stamp(t), frame_id: "map" }, child_frame_id: "base_link",
      transform: { translation: { x: 0.1 * k, y: 1, z: -0.5 }, rotation: { x: 0, y: 0, z: 0, w: 1 } } }] }]);
  manifest.poses.push([t.toString(), 0.1 * k, 1, -0.5]);
}
msgs.sort((a, b) => (a[2] < b[2] ? -1 : a[2] > b[2] ? 1 : 0));

await mkdir(`${out}/bag_mcap`, { recursive: true });
const handle = await open(`${out}/bag_mcap/bag_mcap_0.mcap`, "w");
const writer = new McapWriter({ writable: new FileHandleWritable(handle), chunkSize: 16384 });
await writer.start({ profile: "ros2", library: "omnikit test (@mcap/core)" });
const channels = {};
for (const [topic, type] of msgs) {
  if (channels[topic] !== undefined) continue;
  const schemaId = await writer.registerSchema({ name: type, encoding: "ros2msg", data: new TextEncoder().encode(defs[type]) });
  channels[topic] = await writer.registerChannel({ topic, schemaId, messageEncoding: "cdr", metadata: new Map() });
}
const seq = {};
const rows = [];
for (const [topic, type, t, m] of msgs) {
  const data = writers[type].writeMessage(m);
  seq[topic] = (seq[topic] ?? 0) + 1;
  manifest.counts[topic] = seq[topic];
  await writer.addMessage({ channelId: channels[topic], sequence: seq[topic], logTime: t, publishTime: t, data });
  rows.push([topic, type, t.toString(), Buffer.from(data).toString("base64")]);
}
await writer.end();
await handle.close();
const topicsYaml = Object.keys(channels).map((topic) => {
  const type = msgs.find((m) => m[0] === topic)[1];
  return `    - topic_metadata:\n        name: ${topic}\n        type: ${type}\n        serialization_format: cdr\n        offered_qos_profiles: ""\n      message_count: ${seq[topic]}`;
}).join("\n");
const meta = (storage, file) => `rosbag2_bagfile_information:
  version: 5
  storage_identifier: ${storage}
  duration:
    nanoseconds: ${msgs[msgs.length - 1][2] - msgs[0][2]}
  starting_time:
    nanoseconds_since_epoch: ${msgs[0][2]}
  message_count: ${msgs.length}
  topics_with_message_count:
${topicsYaml}
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - ${file}
`;
await writeFile(`${out}/bag_mcap/metadata.yaml`, meta("mcap", "bag_mcap_0.mcap"));
await mkdir(`${out}/bag_db3`, { recursive: true });
await writeFile(`${out}/bag_db3/metadata.yaml`, meta("sqlite3", "bag_db3_0.db3"));
await writeFile(`${out}/rows.json`, JSON.stringify({ rows, definitions: defs }));
await writeFile(`${out}/manifest2.json`, JSON.stringify(manifest));
