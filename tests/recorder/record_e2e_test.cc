// `omni record` end to end without hardware: fake cameras serving a simulated log (jitter, a
// dropped frame, a late frame, a camera that stops) with their trigger, and a flight controller
// streaming MAVLink HIGHRES_IMU over a pseudo-terminal (the real termios, MAVLink and clock-sync
// path). The recordings are checked with `omni info --json`: every drop accounted for, every
// complete set present, IMU at 500 Hz. Then the failure cases: SIGKILL mid-recording (omni
// recover saves all but the last open chunk), garbage on the serial line, a full disk (a file
// size limit, and the free-space watchdog).
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/statvfs.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "fake_fc.h"
#include "omni/core/options_schema.h"
#include "omni/recorder/recorder.h"
#include "test_data.h"

namespace omni {
namespace {

struct CmdResult {
  int code = 0;
  std::string output;
};

CmdResult Omni(const std::string& args) {
  CmdResult r;
  r.code = testing::RunCommand(std::string(OMNI_BINARY) + " " + args, &r.output);
  return r;
}

// A 6 s simulated flight at 320x200 (the replay loops it), made once per test process.
const std::string& SimLog() {
  static const std::string path = [] {
    const std::string p = testing::MakeTempDir() + "/sim.mcap";
    const CmdResult r = Omni("sim --scenario circle --duration 6 --resolution 320x200 --compression lz4 --out " + p);
    EXPECT_EQ(r.code, 0) << r.output;
    return p;
  }();
  return path;
}

std::string WriteConfig(const std::string& dir, const std::string& port, const std::string& faults, const std::string& extra = "") {
  const std::string path = dir + "/record.yaml";
  std::ofstream f(path);
  f << "camchain: " << std::filesystem::absolute("hw/omninxt/fisheye_cams.yaml").string() << "\n"
    << "imu_calibration: " << std::filesystem::absolute("hw/omninxt/imu.yaml").string() << "\n"
    << "cameras: {source: replay}\n"
    << "trigger: {source: replay, rate_hz: 20}\n"
    << "imu: {port: \"" << port
    << "\", baud: 921600, protocol: mavlink}\n"
    // A generous wait: the fake cameras are threads on a loaded test machine.
    << "sets: {latency_ms: [2.5, 2.5, 2.5, 2.5], max_wait_ms: 300}\n"
    << "replay: {log: " << SimLog() << ", jitter_ms: 0.5, delivery_ms: 8, faults: [" << faults << "]}\n"
    << extra;
  return path;
}

nlohmann::json Info(const std::string& log) {
  const CmdResult r = Omni("info --json " + log);
  EXPECT_EQ(r.code, 0) << r.output;
  return nlohmann::json::parse(r.output.substr(r.output.find('{')));
}

uint64_t Count(const nlohmann::json& info, const std::string& topic) {
  for (const auto& t : info["topics"]) {
    if (t["topic"] == topic) return t["count"].get<uint64_t>();
  }
  return 0;
}
double Rate(const nlohmann::json& info, const std::string& topic) {
  for (const auto& t : info["topics"]) {
    if (t["topic"] == topic) return t["rate_hz"].get<double>();
  }
  return 0;
}
uint64_t Md(const nlohmann::json& info, const std::string& key) { return std::stoull(info["metadata"]["omni_record"][key].get<std::string>()); }
std::string MdText(const nlohmann::json& info, const std::string& key) { return info["metadata"]["omni_record"][key].get<std::string>(); }

TEST(RecordE2E, TenSecondsFromFakeCamerasAndAPtyFlightController) {
  const std::string dir = testing::MakeTempDir();
  testing::FakeFlightController fc({});
  const std::string port = fc.Start();
  ASSERT_FALSE(port.empty());
  // Edge 30: camera 2's frame is dropped; edge 60: camera 1's frame comes 40 ms late (inside the
  // 100 ms wait: the set stays complete).
  const std::string config = WriteConfig(dir, port, "\"drop:2:30\", \"late:1:60:40\"");
  const CmdResult rec = Omni("record --config " + config + " --out " + dir + "/flight.mcap --duration 10");
  fc.Stop();
  ASSERT_EQ(rec.code, 0) << rec.output;
  EXPECT_NE(rec.output.find("] fps "), std::string::npos) << rec.output;  // The status lines.
  const nlohmann::json info = Info(dir + "/flight.mcap");
  ASSERT_TRUE(info["metadata"].contains("omni_record")) << info.dump(2);
  // Every edge became a set and every set was written: the file holds exactly those. (A timer
  // woken late on a loaded machine skips its pulse, counted as missed; the grid starts once the
  // fake cameras have read ahead, 0.1-0.5 s in.)
  const uint64_t edges = Md(info, "trigger_edges");
  EXPECT_GE(edges, 180u);
  EXPECT_LE(edges + Md(info, "missed_triggers"), 200u);
  std::printf("%llu edges, %llu missed\n", static_cast<unsigned long long>(edges), static_cast<unsigned long long>(Md(info, "missed_triggers")));
  EXPECT_EQ(Md(info, "sets"), edges);
  EXPECT_EQ(Md(info, "sets_written"), edges);
  EXPECT_EQ(Md(info, "sets_dropped"), 0u);
  EXPECT_EQ(Md(info, "sets_incomplete"), 1u) << MdText(info, "flagged_sets");
  EXPECT_EQ(Md(info, "sets_ambiguous"), 0u) << MdText(info, "flagged_sets");
  EXPECT_EQ(Md(info, "orphan_frames"), 0u);
  EXPECT_EQ(MdText(info, "frames_dropped"), "0,0,1,0");
  EXPECT_NE(MdText(info, "flagged_sets").find("count=30: cameras 2 missing"), std::string::npos) << MdText(info, "flagged_sets");
  EXPECT_EQ(info["frame_sets"]["complete"].get<uint64_t>(), Md(info, "sets_complete"));
  EXPECT_EQ(info["frame_sets"]["complete"].get<uint64_t>(), edges - 1);
  EXPECT_EQ(info["frame_sets"]["incomplete"].get<uint64_t>(), 1u);
  EXPECT_EQ(info["frame_sets"]["mismatched"].get<uint64_t>(), 0u);
  EXPECT_EQ(Count(info, "/cam2/image_raw"), edges - 1);
  EXPECT_EQ(Count(info, "/cam1/image_raw"), edges);
  // The IMU: 500 Hz, no gap, nothing lost, each sample with its flight-controller stamp.
  EXPECT_NEAR(Rate(info, "/imu0"), 500.0, 1.0);
  EXPECT_EQ(info["imu_gaps"].get<uint64_t>(), 0u);
  EXPECT_EQ(Md(info, "imu_lost"), 0u);
  EXPECT_EQ(Md(info, "imu_crc_errors"), 0u);
  EXPECT_EQ(Count(info, "/imu0"), Md(info, "imu_written"));
  EXPECT_EQ(Count(info, "/imu0/time_reference"), Count(info, "/imu0"));
  EXPECT_GT(fc.timesync_replies(), 50u);
  // The mapped IMU stamps cover the recording (the clock mapping is on the camera clock).
  EXPECT_LT(std::abs(info["start_ns"].get<int64_t>() - info["end_ns"].get<int64_t>() + 10'000'000'000LL), 500'000'000LL);
  EXPECT_TRUE(info["problems"].empty()) << info["problems"].dump();
}

// A port that was free a moment ago.
int FreePort() {
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  bind(s, reinterpret_cast<sockaddr*>(&a), sizeof(a));
  socklen_t n = sizeof(a);
  getsockname(s, reinterpret_cast<sockaddr*>(&a), &n);
  close(s);
  return ntohs(a.sin_port);
}

// `--view` with two reference Foxglove clients subscribed to everything (tests/interop/view_client.mjs,
// @foxglove/ws-protocol): they get the previews, the IMU and the diagnostics, and the recording
// loses nothing for them (the same figures TenSeconds... asserts without a view).
TEST(RecordE2E, AViewWithTwoClientsCostsTheRecordingNothing) {
  std::string out;
  if (testing::RunCommand("node --version", &out) != 0 || !testing::PathExists("tests/interop/node_modules/@foxglove/ws-protocol")) {
    const char* v = std::getenv("OMNI_REQUIRE_INTEROP");
    if (v != nullptr && std::string(v) == "1") FAIL() << "OMNI_REQUIRE_INTEROP=1 but node or tests/interop/node_modules is missing (run scripts/setup)";
    GTEST_SKIP() << "Node.js or tests/interop/node_modules missing (scripts/setup installs them)";
  }
  const std::string dir = testing::MakeTempDir();
  testing::FakeFlightController fc({});
  const std::string port = fc.Start();
  ASSERT_FALSE(port.empty());
  const std::string config = WriteConfig(dir, port, "");
  const std::string view = std::to_string(FreePort());
  const std::string client = "node tests/interop/view_client.mjs ws://127.0.0.1:" + view + " " + dir;
  const int code = testing::RunCommand(std::string(OMNI_BINARY) + " record --config " + config + " --out " + dir + "/flight.mcap --duration 6 --view " + view +
                                           " > " + dir + "/record.txt 2>&1 & " + client + "/c1.json --seconds 60 & " + client + "/c2.json --seconds 60; wait",
                                       &out);
  fc.Stop();
  ASSERT_EQ(code, 0) << out;
  std::ifstream f(dir + "/record.txt");
  const std::string txt((std::istreambuf_iterator<char>(f)), {});
  EXPECT_NE(txt.find("view: "), std::string::npos) << txt;
  const nlohmann::json info = Info(dir + "/flight.mcap");
  const uint64_t edges = Md(info, "trigger_edges");
  EXPECT_GE(edges, 100u);
  EXPECT_EQ(Md(info, "sets_written"), edges);
  EXPECT_EQ(Md(info, "sets_dropped"), 0u);
  EXPECT_EQ(Md(info, "imu_dropped"), 0u);
  EXPECT_EQ(Count(info, "/imu0"), Md(info, "imu_written"));
  EXPECT_GE(Count(info, "/diagnostics"), 3u);  // The status each second, in the recording too.
  for (const char* c : {"/c1.json", "/c2.json"}) {
    std::ifstream j(dir + c);
    const nlohmann::json s = nlohmann::json::parse(j, nullptr, false);
    ASSERT_FALSE(s.is_discarded()) << c << "\n" << txt;
    EXPECT_TRUE(s["mismatches"].empty()) << s["mismatches"].dump();
    EXPECT_TRUE(s["closed"].get<bool>()) << c;
    for (int cam = 0; cam < 4; ++cam) EXPECT_GE(s["topics"]["/cam" + std::to_string(cam) + "/image_raw/compressed"]["count"].get<int>(), 5) << c;
    EXPECT_GE(s["topics"]["/imu0"]["count"].get<int>(), 300) << c;  // 100 Hz for ~5 s.
    EXPECT_GE(s["topics"]["/diagnostics"]["count"].get<int>(), 3) << c;
    EXPECT_EQ(s["topics"]["/tf_static"]["count"], 1) << c;
  }
}

TEST(RecordE2E, SigkillLeavesALogThatRecoverSavesButTheLastChunk) {
  const std::string dir = testing::MakeTempDir();
  testing::FakeFlightController fc({});
  const std::string port = fc.Start();
  const std::string config = WriteConfig(dir, port, "", "writer: {chunk_s: 0.5}\n");
  const std::string out = dir + "/flight.mcap";
  std::string output;
  // Killed 5 s after it started: no summary, no footer.
  const int code = testing::RunCommand(
      "(" + std::string(OMNI_BINARY) + " record --config " + config + " --out " + out + " --duration 60 & pid=$!; sleep 5; kill -9 $pid; wait $pid)", &output);
  fc.Stop();
  EXPECT_EQ(code, 137) << output;
  ASSERT_FALSE(testing::PathExists(out));
  ASSERT_TRUE(testing::PathExists(out + ".partial"));
  const CmdResult rec = Omni("recover " + out + ".partial --out " + dir + "/recovered.mcap");
  // The open chunk was never written (chunks go out whole), so what the file holds is intact:
  // 0; 3 where the kill cut a chunk being written.
  EXPECT_TRUE(rec.code == 0 || rec.code == 3) << rec.output;
  const nlohmann::json info = Info(dir + "/recovered.mcap");
  // ~4.5-4.9 s were recorded (start-up takes 0.1-0.5 s); at most the open 0.5 s chunk is lost.
  const double span = (info["end_ns"].get<int64_t>() - info["start_ns"].get<int64_t>()) * 1e-9;
  EXPECT_GT(span, 3.5) << info.dump(2);
  // The sets trail the IMU by up to their wait (0.3 s here). A loaded machine's timer skips pulses
  // (a finished run counts them as missed_triggers; a killed one leaves no summary to say how
  // many): 3/4 of the rate is a floor that only a broken recording or recovery misses.
  const uint64_t complete = info["frame_sets"]["complete"].get<uint64_t>();
  EXPECT_GE(static_cast<double>(complete), (span - 0.3) * 20 * 0.75) << "span " << span << " s";
  // With 1 MB chunks an image is about a chunk: the kill may cut the last set between its images.
  EXPECT_LE(info["frame_sets"]["incomplete"].get<uint64_t>(), 1u);
  EXPECT_GE(info["imu_samples"].get<uint64_t>(), static_cast<uint64_t>(span * 500 * 0.98));
  EXPECT_EQ(info["imu_gaps"].get<uint64_t>(), 0u);
}

// What `systemctl stop omnikit-live` does (the packaged unit's KillSignal): SIGTERM stops the
// recording cleanly, a complete indexed log under its own name, exit code 0.
TEST(RecordE2E, SigtermClosesTheLogCleanly) {
  const std::string dir = testing::MakeTempDir();
  testing::FakeFlightController fc({});
  const std::string port = fc.Start();
  const std::string config = WriteConfig(dir, port, "", "");
  const std::string out = dir + "/flight.mcap";
  std::string output;
  const int code = testing::RunCommand(
      "(" + std::string(OMNI_BINARY) + " record --config " + config + " --out " + out + " --duration 60 & pid=$!; sleep 3; kill -TERM $pid; wait $pid)",
      &output);
  fc.Stop();
  EXPECT_EQ(code, 0) << output;
  ASSERT_TRUE(testing::PathExists(out)) << output;
  EXPECT_FALSE(testing::PathExists(out + ".partial"));
  const nlohmann::json info = Info(out);
  EXPECT_TRUE(info["problems"].empty()) << info.dump(2);
  // Everything the recorder counted as written is in the file (nothing lost in the stop).
  EXPECT_GT(Md(info, "sets_written"), 0u);
  EXPECT_EQ(info["frame_sets"]["complete"].get<uint64_t>() + info["frame_sets"]["incomplete"].get<uint64_t>(), Md(info, "sets_written"));
  EXPECT_EQ(Count(info, "/imu0"), Md(info, "imu_written"));
}

TEST(RecordE2E, GarbageOnTheSerialLineIsCountedAndSkipped) {
  const std::string dir = testing::MakeTempDir();
  testing::FakeFcOptions o;
  o.garbage_every = 25;  // 20 bad spots a second.
  testing::FakeFlightController fc(o);
  const std::string port = fc.Start();
  const CmdResult rec = Omni("record --config " + WriteConfig(dir, port, "") + " --out " + dir + "/flight.mcap --duration 4");
  fc.Stop();
  ASSERT_EQ(rec.code, 0) << rec.output;
  EXPECT_NE(rec.output.find("bad packets"), std::string::npos) << rec.output;
  const nlohmann::json info = Info(dir + "/flight.mcap");
  // Each truncated frame spends a sequence number: the samples lost are those frames, no more.
  // Every 25th sample is truncated, so between the first and the last sample written one in 25 of
  // (written + lost) is lost, less at most one at the ends: counted against what this run wrote
  // (a loaded machine records less of the 4 s: 65 lost in a run beside a -j2 build, where a fixed
  // floor of 70 failed).
  const uint64_t lost = Md(info, "imu_lost");
  EXPECT_GE(lost * 24 + 25, Md(info, "imu_written")) << lost << " lost";
  EXPECT_GT(lost, 0u);
  EXPECT_LE(lost, fc.truncated_sent());
  EXPECT_GT(Md(info, "imu_crc_errors") + Md(info, "imu_bytes_skipped"), 0u);
  // Every good sample made it: 500 Hz less the 20 lost per second.
  EXPECT_NEAR(Rate(info, "/imu0"), 480.0, 3.0);
  EXPECT_EQ(Md(info, "sets_incomplete"), 0u);
}

TEST(RecordE2E, ACameraThatStopsLeavesFlaggedSetsAndAValidFile) {
  const std::string dir = testing::MakeTempDir();
  testing::FakeFlightController fc({});
  const std::string port = fc.Start();
  const CmdResult rec = Omni("record --config " + WriteConfig(dir, port, "\"stop:3:20\"") + " --out " + dir + "/flight.mcap --duration 4");
  fc.Stop();
  ASSERT_EQ(rec.code, 0) << rec.output;
  EXPECT_NE(rec.output.find("camera 3 silent"), std::string::npos) << rec.output;
  const nlohmann::json info = Info(dir + "/flight.mcap");
  const uint64_t edges = Md(info, "trigger_edges");
  // Camera 3 sent 20 frames; on a loaded machine one may come later than its set's wait (18 of 20
  // beside a -j2 build) and that set is flagged too. Every set without a camera-3 image is
  // flagged; a few more may be (another camera's frame later than the wait: 53 against 51 beside
  // a -j2 build), each explained by a frame that camera lacks in the file.
  const uint64_t cam3 = Count(info, "/cam3/image_raw");
  EXPECT_LE(cam3, 20u);
  EXPECT_GE(cam3, 15u);
  uint64_t others_missing = 0;
  for (int c = 0; c < 3; ++c) others_missing += edges - Count(info, "/cam" + std::to_string(c) + "/image_raw");
  const uint64_t incomplete = Md(info, "sets_incomplete");
  EXPECT_GE(incomplete, edges - cam3);
  EXPECT_LE(incomplete, edges - cam3 + others_missing);
  EXPECT_EQ(info["frame_sets"]["incomplete"].get<uint64_t>(), incomplete);
  EXPECT_LE(others_missing, edges / 10) << "cameras 0-2 lost " << others_missing << " of " << edges << " frames";
}

TEST(RecordE2E, AFileSizeLimitFailsClearlyAndTheDataIsRecoverable) {
  const std::string dir = testing::MakeTempDir();
  testing::FakeFlightController fc({});
  const std::string port = fc.Start();
  const std::string out = dir + "/flight.mcap";
  std::string output;
  // 15 MB (sh counts 512-byte blocks): about 3 s of these frames. The write fails with EFBIG.
  const int code = testing::RunCommand(
      "ulimit -f 30000; " + std::string(OMNI_BINARY) + " record --config " + WriteConfig(dir, port, "") + " --out " + out + " --duration 20", &output);
  fc.Stop();
  EXPECT_EQ(code, 1) << output;
  EXPECT_NE(output.find("File too large"), std::string::npos) << output;
  EXPECT_NE(output.find("omni recover " + out + ".partial"), std::string::npos) << output;
  const CmdResult rec = Omni("recover " + out + ".partial --out " + dir + "/recovered.mcap");
  EXPECT_EQ(rec.code, 3) << rec.output;
  const nlohmann::json info = Info(dir + "/recovered.mcap");
  EXPECT_GT(info["frame_sets"]["complete"].get<uint64_t>(), 40u);
  EXPECT_EQ(info["imu_gaps"].get<uint64_t>(), 0u);
}

// The watchdog against the disk's real free space, which anything else on the machine changes
// (a build beside the tests writes hundreds of MB): the limit is set 120 MB under the free space
// measured just before the start, and a start the recorder refuses (the others took the margin
// first: nothing recorded, exit 1) is tried again with a new measurement. What is asserted is the
// run's own account: stopped early by the watchdog, the file closed and valid, and every set it
// says it wrote in it.
TEST(RecordE2E, TheDiskWatchdogStopsBeforeTheDiskIsFull) {
  const std::string dir = testing::MakeTempDir();
  constexpr uint64_t kMarginMb = 120;
  testing::FakeFlightController fc({});
  const std::string port = fc.Start();
  CmdResult rec;
  for (int attempt = 0; attempt < 3; ++attempt) {
    struct statvfs v {};
    ASSERT_EQ(statvfs(dir.c_str(), &v), 0);
    const uint64_t free_mb = static_cast<uint64_t>(v.f_bavail) * v.f_frsize >> 20;
    const std::string config = WriteConfig(dir, port, "", "writer: {min_free_mb: " + std::to_string(free_mb - kMarginMb) + ", compression: none}\n");
    rec = Omni("record --config " + config + " --out " + dir + "/flight.mcap --duration 60");
    const bool refused_at_start = rec.code == 1 && rec.output.find("below the") != std::string::npos && !std::filesystem::exists(dir + "/flight.mcap");
    if (!refused_at_start) break;
    std::printf("attempt %d: the free space fell below the limit before the start (another writer); measuring again\n", attempt + 1);
  }
  fc.Stop();
  EXPECT_EQ(rec.code, 2) << rec.output;
  EXPECT_NE(rec.output.find("STOPPED EARLY"), std::string::npos) << rec.output;
  EXPECT_NE(rec.output.find("below the"), std::string::npos) << rec.output;
  const nlohmann::json info = Info(dir + "/flight.mcap");  // Closed and valid, with its summary.
  EXPECT_NE(MdText(info, "stopped").find("below the"), std::string::npos);
  EXPECT_EQ(info["frame_sets"]["complete"].get<uint64_t>(), Md(info, "sets_written"));
  EXPECT_GT(Md(info, "sets_written"), 20u);  // It recorded a while (~300 sets with the disk to itself) before the watchdog.
  // (How much it wrote is not asserted: other writers beside it take or free disk space as it runs.)
}

// record.yaml's sections are the components' own options: a file with every field changed from
// its default loads into them (enums by name, MB and ms in the file's units) and dumps back to
// the same text.
TEST(RecordOptions, EveryFieldReadsIntoItsComponentAndDumpsBack) {
  const std::string dir = testing::MakeTempDir();
  std::ofstream(dir + "/r.yaml") << "camchain: rig.yaml\nimu_calibration: \"\"\n"
                                 << "cameras: {source: replay, devices: [/dev/a, /dev/b], width: 640, height: 400, format: YUYV, fps: 30, buffers: 4,"
                                 << " exposure_us: 500, gain: 2, readout_us: 12.5}\n"
                                 << "trigger: {source: replay, chip: gpiochip2, line: 7, active_low: true, rate_hz: 25, pulse_us: 300}\n"
                                 << "imu: {source: replay, port: /dev/ttyS9, baud: 115200, protocol: omnikit, timesync_hz: 2, rate_hz: 400}\n"
                                 << "sets: {latency_ms: [1.25, 2.5], match_window_ms: 3, max_wait_ms: 80}\n"
                                 << "writer: {compression: zstd, chunk_s: 0.5, chunk_mb: 2, max_queue_mb: 64, split_mb: 100, split_s: 30, min_free_mb: 10,"
                                 << " throttle_mb_s: 12.5}\n"
                                 << "replay: {log: f.mcap, jitter_ms: 0.25, delivery_ms: 3, faults: [\"drop:1:5\", \"imu-gap:3:40\"], seed: 9}\n"
                                 << "status_interval_s: 0.5\n";
  Result<recorder::RecordOptions> o = recorder::LoadRecordOptions(dir + "/r.yaml");
  ASSERT_TRUE(o.ok()) << o.status().ToString();
  EXPECT_EQ(o->cameras.source, recorder::CameraSourceKind::kReplay);
  EXPECT_EQ(o->cameras.v4l2.devices, (std::vector<std::string>{"/dev/a", "/dev/b"}));
  EXPECT_EQ(o->cameras.v4l2.readout_us, 12.5);
  EXPECT_EQ(o->trigger.source, recorder::TriggerSourceKind::kReplay);
  EXPECT_EQ(o->trigger.gpio.line, 7);
  EXPECT_EQ(o->imu.protocol, recorder::LinkProtocol::kOmnikit);
  EXPECT_EQ(o->sets.latency_ms, (std::vector<double>{1.25, 2.5}));
  EXPECT_EQ(o->sets.match_window_ns(), 3'000'000);
  EXPECT_EQ(o->writer.log.mcap.compression, formats::Compression::kZstd);
  EXPECT_EQ(o->writer.log.mcap.chunk_duration_ns, 500'000'000);
  EXPECT_EQ(o->writer.flush_interval_s, 0.5);
  EXPECT_EQ(o->writer.log.mcap.chunk_size_bytes, 2u << 20);
  EXPECT_EQ(o->writer.max_queued_bytes, 64u << 20);
  EXPECT_EQ(o->writer.min_free_bytes, 10u << 20);
  EXPECT_EQ(o->writer.throttle_mb_s, 12.5);
  EXPECT_EQ(o->replay.faults.size(), 2u);
  EXPECT_EQ(o->replay.seed, 9u);
  // What the components get from the other sections.
  const recorder::ReplayRigOptions r = o->ReplayOptions();
  EXPECT_EQ(r.rate_hz, 25);
  EXPECT_EQ(r.latency_ms, o->sets.latency_ms);
  o->trigger.source = recorder::TriggerSourceKind::kGpioIn;
  EXPECT_EQ(o->GpioOptions().mode, recorder::GpioTriggerOptions::Mode::kInput);
  o->trigger.source = recorder::TriggerSourceKind::kReplay;
  // Dump -> load -> dump is the same text.
  const std::string dump = DumpOptionsYaml(*o);
  std::ofstream(dir + "/d.yaml") << dump;
  Result<recorder::RecordOptions> back = recorder::LoadRecordOptions(dir + "/d.yaml");
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(DumpOptionsYaml(*back), dump);
  // Bad values name their key.
  std::ofstream(dir + "/b.yaml") << "writer: {compression: bz2}\n";
  EXPECT_NE(recorder::LoadRecordOptions(dir + "/b.yaml").status().message().find("key 'writer.compression': 'bz2' is not lz4, zstd or none"),
            std::string::npos);
  std::ofstream(dir + "/b.yaml") << "writer: {max_queue_mb: -5}\n";
  EXPECT_NE(recorder::LoadRecordOptions(dir + "/b.yaml").status().message().find("max_queue_mb >= 16"), std::string::npos);
  std::ofstream(dir + "/b.yaml") << "imu: {protocol: sbus}\n";
  EXPECT_NE(recorder::LoadRecordOptions(dir + "/b.yaml").status().message().find("'sbus' is not mavlink or omnikit"), std::string::npos);
  std::ofstream(dir + "/b.yaml") << "sets: {match_window_ms: 50, max_wait_ms: 40}\n";
  EXPECT_NE(recorder::LoadRecordOptions(dir + "/b.yaml").status().message().find("0 < match_window_ms < max_wait_ms"), std::string::npos);
  std::ofstream(dir + "/b.yaml") << "cameras: {source: replay}\ntrigger: {source: replay}\nreplay: {log: f.mcap, faults: [\"melt:1:2\"]}\n";
  EXPECT_NE(recorder::LoadRecordOptions(dir + "/b.yaml").status().message().find("melt"), std::string::npos);
}

TEST(RecordE2E, BadConfigsAreRefusedWithTheirKey) {
  const std::string dir = testing::MakeTempDir();
  std::ofstream(dir + "/a.yaml") << "cameras: {source: usb}\n";
  CmdResult r = Omni("record --config " + dir + "/a.yaml --out " + dir + "/f.mcap --duration 1");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("a.yaml:1: key 'cameras.source': 'usb' is not v4l2 or replay"), std::string::npos) << r.output;
  std::ofstream(dir + "/b.yaml") << "trigger: {sorce: gpio-in}\n";
  r = Omni("record --config " + dir + "/b.yaml --out " + dir + "/f.mcap");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("trigger.sorce"), std::string::npos) << r.output;
  std::ofstream(dir + "/c.yaml") << "cameras: {devices: [/dev/omni_no_such_camera]}\ntrigger: {source: gpio-in}\n";
  r = Omni("record --config " + dir + "/c.yaml --out " + dir + "/f.mcap");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("camera 0 (/dev/omni_no_such_camera): cannot open"), std::string::npos) << r.output;
  std::ofstream(dir + "/exists.mcap") << "x";
  r = Omni("record --out " + dir + "/exists.mcap");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("exists already"), std::string::npos) << r.output;
  EXPECT_FALSE(testing::PathExists(dir + "/f.mcap.partial"));
}

TEST(RecordE2E, DevicesListsWhatThereIs) {
  const CmdResult r = Omni("devices");
  EXPECT_EQ(r.code, 0) << r.output;
  for (const char* section : {"V4L2 devices:", "GPIO chips:", "Serial ports:"}) EXPECT_NE(r.output.find(section), std::string::npos) << r.output;
}

}  // namespace
}  // namespace omni
