// The live mode on a simulated flight: in lockstep it reproduces `omni vio` exactly (the same
// kernel, the same order); a MAVLink receiver on loopback decodes its ODOMETRY stream and checks
// it against the trajectory; replayed in real time, VIO takes every frame set while depth drops
// what it cannot keep up with; from the recorder's (fake) sources it records and keeps going
// through a camera stall, an IMU gap and a slow disk. (Latencies are printed, never asserted:
// the machines are shared.)
#include <arpa/inet.h>
#include <gtest/gtest.h>

#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>
#include <algorithm>
#include <array>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <thread>

#include "ate.h"
#include "omni/formats/log_tools.h"
#include "omni/formats/pointcloud_io.h"
#include "omni/formats/trajectory_io.h"
#include "omni/live/live.h"
#include "omni/recorder/mavlink.h"
#include "omni/sim/simulator.h"
#include "omni/vio/batch_vio.h"
#include "reference_rig.h"
#include "test_data.h"

namespace omni::live {
namespace {

// A 6 s flight (2 s still, then a circle), made once per test process.
const std::string& Flight() {
  static const std::string path = [] {
    const std::string dir = testing::MakeTempDir();
    sim::SimOptions so;
    so.width = 640;
    so.height = 360;
    so.trajectory.duration_s = 6.0;
    so.trajectory.scenario = sim::Scenario::kCircle;
    auto s = sim::Simulate(testing::ReferenceRig(), so, dir + "/f.mcap", dir + "/gt.tum", "");
    EXPECT_TRUE(s.ok()) << s.status().ToString();
    return dir + "/f.mcap";
  }();
  return path;
}

// ATE RMSE (SE3 alignment) of a TUM trajectory against the flight's ground truth.
double Ate(const std::string& est) { return testing::AteSe3(Flight().substr(0, Flight().size() - 6) + "gt.tum", est); }

std::string ReadFile(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

TEST(Live, LockstepReproducesTheBatchTrajectoryExactly) {
  const std::string dir = testing::MakeTempDir();
  vio::BatchVioOptions b;
  b.log_path = Flight();
  b.out_tum = dir + "/batch.tum";
  auto batch = vio::RunBatchVio(b);
  ASSERT_TRUE(batch.ok()) << batch.status().ToString();
  LiveOptions o;
  o.replay_log = Flight();
  o.lockstep = true;
  o.out_tum = dir + "/live.tum";
  o.depth = true;  // Depth runs too (on every frame in lockstep) and must not change VIO.
  auto live = RunLive(o, nullptr);
  ASSERT_TRUE(live.ok()) << live.status().ToString();
  std::printf("%s", live->ToText().c_str());
  const std::string a = ReadFile(b.out_tum), l = ReadFile(o.out_tum);
  EXPECT_GT(a.size(), 1000u);
  EXPECT_EQ(a, l);  // Byte for byte.
  EXPECT_EQ(live->vio_frames, static_cast<uint64_t>(batch->frames));
  EXPECT_EQ(live->depth_dropped, 0u);
  EXPECT_EQ(live->depth_frames, live->vio_estimated);
  EXPECT_GT(live->cloud_points, 1000u);
}

// mapping.fusion means the same live and in batch (one map stage): live in lockstep with
// fusion: voxel writes the centroid cloud that omni depth writes from the same poses (the live
// run's own trajectory), point for point.
TEST(Live, VoxelFusionIsTheBatchMap) {
  const std::string dir = testing::MakeTempDir();
  LiveOptions o;
  o.replay_log = Flight();
  o.lockstep = true;
  o.depth = true;
  o.depth_config.mapping.fusion = "voxel";
  o.out_tum = dir + "/live.tum";
  o.out_cloud = dir + "/live.ply";
  auto live = RunLive(o, nullptr);
  ASSERT_TRUE(live.ok()) << live.status().ToString();
  depth::BatchDepthOptions b;
  b.log_path = Flight();
  b.poses_path = o.out_tum;
  b.config = o.depth_config;
  b.out_cloud = dir + "/batch.ply";
  auto batch = depth::RunBatchDepth(b);
  ASSERT_TRUE(batch.ok()) << batch.status().ToString();
  EXPECT_EQ(batch->processed, live->depth_frames);
  auto lc = formats::ReadPointCloud(o.out_cloud), bc = formats::ReadPointCloud(b.out_cloud);
  ASSERT_TRUE(lc.ok() && bc.ok());
  EXPECT_EQ(lc->scalar_name, "count");  // Centroids, not the TSDF's surface ("weight").
  ASSERT_GT(lc->size(), 1000u);
  ASSERT_EQ(lc->size(), bc->size());
  auto sorted = [](const formats::PointCloud& c) {
    std::vector<std::array<float, 4>> v;
    for (size_t i = 0; i < c.size(); ++i) v.push_back({c.points[i].x(), c.points[i].y(), c.points[i].z(), c.scalars[i]});
    std::sort(v.begin(), v.end());
    return v;
  };
  const auto l = sorted(*lc), r = sorted(*bc);
  double worst = 0;
  for (size_t i = 0; i < l.size(); ++i) {
    for (int k = 0; k < 3; ++k) worst = std::max(worst, static_cast<double>(std::abs(l[i][k] - r[i][k])));
    EXPECT_EQ(l[i][3], r[i][3]) << i;
  }
  EXPECT_LT(worst, 1e-5) << "m";
}

// A UDP socket on 127.0.0.1 (an ephemeral port) that collects every ODOMETRY it is sent and, as
// PX4 does, sends TIMESYNC requests back to the sender (every 20 ms) and collects the answers.
class OdometryReceiver {
 public:
  OdometryReceiver() {
    fd_ = socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a));
    socklen_t n = sizeof(a);
    getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n);
    port_ = ntohs(a.sin_port);
    int big = 8 << 20;
    setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &big, sizeof(big));
    thread_ = std::thread([this] { Run(); });
  }
  ~OdometryReceiver() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    close(fd_);
  }
  int port() const { return port_; }
  std::vector<recorder::Odometry> Take() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    return got_;
  }
  uint64_t frames = 0, bad = 0;
  std::vector<recorder::Timesync> timesync_replies;
  uint64_t timesync_sent = 0;

 private:
  void Run() {
    recorder::MavlinkParser parser;
    std::vector<uint8_t> buf(2048);
    std::vector<recorder::MavlinkFrame> frames_out;
    sockaddr_in sender{};
    bool have_sender = false;
    int64_t next_sync = 0;
    uint8_t seq = 0;
    while (!stop_) {
      if (have_sender && recorder::HostNowNs() >= next_sync) {
        next_sync = recorder::HostNowNs() + 20'000'000;
        recorder::Timesync req;
        req.ts1 = 1000 + static_cast<int64_t>(timesync_sent);  // The "FC clock": a counter to match the echo.
        const auto out = recorder::EncodeMavlink2(recorder::kMsgTimesync, recorder::EncodeTimesync(req), seq++, 1, 1);
        sendto(fd_, out.data(), out.size(), 0, reinterpret_cast<const sockaddr*>(&sender), sizeof(sender));
        ++timesync_sent;
      }
      pollfd p{fd_, POLLIN, 0};
      if (poll(&p, 1, 5) <= 0) continue;
      while (true) {
        sockaddr_in from{};
        socklen_t len = sizeof(from);
        const ssize_t n = recvfrom(fd_, buf.data(), buf.size(), MSG_DONTWAIT, reinterpret_cast<sockaddr*>(&from), &len);
        if (n <= 0) break;
        if (!have_sender) sender = from, have_sender = true;
        frames_out.clear();
        parser.Feed(buf.data(), static_cast<size_t>(n), &frames_out);
        for (const auto& f : frames_out) {
          ++frames;
          if (f.msgid == recorder::kMsgTimesync) {
            auto t = recorder::DecodeTimesync(f.payload);
            if (t.ok())
              timesync_replies.push_back(*t);
            else
              ++bad;
            continue;
          }
          auto m = recorder::DecodeOdometry(f.payload);
          if (f.msgid != recorder::kMsgOdometry || !m.ok()) {
            ++bad;
            continue;
          }
          got_.push_back(*m);
        }
      }
    }
  }
  int fd_ = -1, port_ = 0;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  std::vector<recorder::Odometry> got_;
};

TEST(Live, OdometryOverUdpMatchesTheTrajectory) {
  const std::string dir = testing::MakeTempDir();
  OdometryReceiver rx;
  LiveOptions o;
  o.replay_log = Flight();
  o.lockstep = true;
  o.depth = false;
  o.odometry_rate_hz = 100;
  o.mavlink = "udp:127.0.0.1:" + std::to_string(rx.port());
  o.out_tum = dir + "/live.tum";
  auto live = RunLive(o, nullptr);
  ASSERT_TRUE(live.ok()) << live.status().ToString();
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  const std::vector<recorder::Odometry> got = rx.Take();
  EXPECT_EQ(rx.bad, 0u);
  EXPECT_EQ(got.size(), live->odometry_sent);
  // TIMESYNC: every request answered while the run lasted, the request's stamp echoed, the answer
  // on the data's clock (lockstep: the newest log stamp read, within the flight).
  std::printf("%llu TIMESYNC requests, %zu answers (%llu by live's count)\n", static_cast<unsigned long long>(rx.timesync_sent), rx.timesync_replies.size(),
              static_cast<unsigned long long>(live->timesync_replies));
  EXPECT_GE(rx.timesync_replies.size(), 5u);
  EXPECT_EQ(rx.timesync_replies.size(), live->timesync_replies);
  int64_t last_ts1 = 0, last_tc1 = 0;
  for (const auto& r : rx.timesync_replies) {
    EXPECT_GT(r.ts1, last_ts1);  // Echoes, in order.
    EXPECT_GE(r.tc1, last_tc1);  // The data clock never runs back.
    EXPECT_GE(r.tc1, 0);
    EXPECT_LE(r.tc1, 10'000'000'000);  // Within the 6 s flight (log clock, ns).
    last_ts1 = r.ts1, last_tc1 = r.tc1;
  }
  auto traj = formats::ReadTrajectory(o.out_tum);
  ASSERT_TRUE(traj.ok()) << traj.status().ToString();
  // Frame-rate messages carry the trajectory's stamps: compare them (FRD = FLU turned about x).
  std::map<uint64_t, const recorder::Odometry*> by_time;
  for (const auto& m : got) by_time[m.time_usec] = &m;
  int matched = 0, estimated_cov = 0;
  double worst_p = 0, worst_q = 0;
  for (const auto& p : *traj) {
    auto it = by_time.find(static_cast<uint64_t>(p.t_ns / 1000));
    if (it == by_time.end()) continue;
    ++matched;
    const recorder::Odometry& m = *it->second;
    const Eigen::Vector3d t = p.pose.translation();
    worst_p = std::max(worst_p, (Eigen::Vector3d(m.x, m.y, m.z) - Eigen::Vector3d(t.x(), -t.y(), -t.z())).norm());
    const Eigen::Matrix3d F = Eigen::Vector3d(1, -1, -1).asDiagonal();
    const Eigen::Quaterniond q_frd(F * p.pose.rotation() * F);
    const Eigen::Quaterniond q_msg(m.q[0], m.q[1], m.q[2], m.q[3]);
    worst_q = std::max(worst_q, q_frd.angularDistance(q_msg));
    EXPECT_EQ(m.frame_id, 20);        // MAV_FRAME_LOCAL_FRD.
    EXPECT_EQ(m.child_frame_id, 12);  // MAV_FRAME_BODY_FRD.
    EXPECT_GT(m.pose_covariance[0], 0.f);
    // The estimator's covariance (once the first window is solved), not the configured one:
    // positive definite in position and attitude.
    if (m.pose_covariance[0] != static_cast<float>(o.position_std_m * o.position_std_m)) {
      ++estimated_cov;
      Eigen::Matrix<double, 6, 6> P;
      for (int i = 0, k = 0; i < 6; ++i) {
        for (int j = i; j < 6; ++j, ++k) P(i, j) = P(j, i) = m.pose_covariance[k];
      }
      const Eigen::LLT<Eigen::Matrix<double, 6, 6>> llt(P);
      EXPECT_EQ(llt.info(), Eigen::Success);
    }
  }
  std::printf("%d frame messages with the estimator's covariance\n", estimated_cov);
  EXPECT_GT(estimated_cov, matched * 3 / 4);
  std::printf("%zu ODOMETRY received, %d at frame stamps; worst position %.2e m, rotation %.2e rad\n", got.size(), matched, worst_p, worst_q);
  EXPECT_EQ(matched, static_cast<int>(traj->size()));
  EXPECT_LT(worst_p, 1e-4);  // float32 in the message.
  EXPECT_LT(worst_q, 1e-5);
  // Between frames: IMU-propagated messages at ~100 Hz of log time.
  EXPECT_GT(got.size(), traj->size() * 4);
}

TEST(Live, RealTimeReplayKeepsEveryVioFrame) {
  const std::string dir = testing::MakeTempDir();
  LiveOptions o;
  o.replay_log = Flight();
  o.rate = 1.0;
  o.out_log = dir + "/results.mcap";
  o.out_tum = dir + "/live.tum";
  o.out_cloud = dir + "/map.ply";
  o.out_octomap = dir + "/map.bt";
  o.map_interval_s = 1.0;  // The map as it grows.
  int statuses = 0;
  auto live = RunLive(o, [&](const LiveStatus& st) {
    ++statuses;
    std::printf("%s\n", st.ToLine().c_str());
  });
  ASSERT_TRUE(live.ok()) << live.status().ToString();
  std::printf("%s", live->ToText().c_str());
  EXPECT_EQ(live->vio_frames, live->frame_sets);  // Nothing dropped from VIO.
  EXPECT_EQ(live->vio_dropped, 0u);
  EXPECT_EQ(live->vio_latency.count, live->vio_estimated);
  EXPECT_EQ(live->track_latency.count, live->vio_estimated);
  // Keyframes are solved behind the pose: each one's window ran (and was timed) once.
  EXPECT_EQ(live->window_latency.count, static_cast<uint64_t>(live->vio.keyframes));
  EXPECT_GT(live->vio.keyframes, 5);
  // What went out in real time (a keyframe's pose is its IMU prediction from the last optimized
  // keyframe, <= keyframe_max_interval_s plus a solve earlier) is as good as the batch result
  // within the IMU's drift over that span: well under a centimetre at the simulated noise.
  vio::BatchVioOptions b;
  b.log_path = Flight();
  b.out_tum = dir + "/batch.tum";
  ASSERT_TRUE(vio::RunBatchVio(b).ok());
  const double ate_live = Ate(o.out_tum), ate_batch = Ate(b.out_tum);
  std::printf("ATE real time %.4f m, batch %.4f m\n", ate_live, ate_batch);
  EXPECT_LT(ate_live, ate_batch + 0.01);
  EXPECT_LT(ate_live, 0.05);
  EXPECT_GT(live->depth_frames, 0u);
  EXPECT_EQ(live->depth_frames + live->depth_dropped, live->vio_estimated);  // Every posed set: fused or dropped.
  EXPECT_GE(statuses, 4);                                                    // ~6 s at 1x: a line a second.
  EXPECT_GT(live->wall_s, 5.5);                                              // Played at the log's pace, not faster.
  // The results log: a pose per estimated frame, a cloud per fused set.
  auto info = formats::InspectLog(o.out_log);
  ASSERT_TRUE(info.ok()) << info.status().ToString();
  std::map<std::string, uint64_t> counts;
  for (const auto& t : info->topics) counts[t.topic] = t.count;
  EXPECT_EQ(counts["/vio/odometry"], live->vio_estimated);
  EXPECT_EQ(counts["/vio/tracks"], live->vio_frames);  // Tracks of every set VIO took.
  EXPECT_EQ(counts["/depth/points"], live->depth_frames);
  EXPECT_GT(counts["/vio/odometry_imu"], live->vio_estimated);
  EXPECT_TRUE(info->problems.empty());
  // The map while it grew: a snapshot a second (of the depth thread's time) in the results, and
  // the files at the end.
  EXPECT_GE(live->map_updates, 2u);
  EXPECT_EQ(counts["/map/points"], live->map_updates);
  EXPECT_GT(live->octomap_occupied, 100u);
  EXPECT_GT(std::filesystem::file_size(o.out_octomap), 1000u);
  auto cloud = formats::ReadPointCloud(o.out_cloud);
  ASSERT_TRUE(cloud.ok()) << cloud.status().ToString();
  EXPECT_EQ(cloud->points.size(), live->cloud_points);
  EXPECT_FALSE(std::filesystem::exists(dir + "/.map.partial.ply"));
}

// Live from the recorder's sources (the replay rig: fake cameras, trigger and IMU serving the
// flight in real time), recording raw data and results into one log, through three faults: camera
// 2 stalls for 40 edges (2 s: the recorder calls a camera silent after 0.5 s, checked once a
// second), the IMU goes silent for 300 ms, and the disk writes at 6 MB/s (the sets
// come at ~18 MB/s, the writer's 16 MB queue fills and sets are dropped from the recording).
// VIO takes every set regardless, each fault is reported, and the trajectory stays on the ground
// truth.
TEST(Live, CaptureThroughACameraStallAnImuGapAndASlowDisk) {
  const std::string dir = testing::MakeTempDir();
  const std::string config = dir + "/live.yaml";
  {
    std::ofstream f(config);
    f << "camchain: \"\"\n"  // The replay log's rig.
      << "cameras: {source: replay}\n"
      << "trigger: {source: replay, rate_hz: 20}\n"
      << "imu: {source: replay, rate_hz: 500}\n"
      << "sets: {max_wait_ms: 300}\n"  // Generous: the fake cameras are threads on a loaded machine.
      << "replay: {log: " << Flight() << ", faults: [\"stall:2:30:40\", \"imu-gap:80:300\"]}\n"
      << "writer: {compression: lz4, max_queue_mb: 16, throttle_mb_s: 6, min_free_mb: 0}\n"
      << "live: {depth: true, odometry_rate_hz: 50}\n";
  }
  LiveOptions o;
  ASSERT_TRUE(LoadLiveConfig(config, &o).ok());
  o.duration_s = 5.0;  // Within the 6 s flight (no loop).
  o.record_out = dir + "/rec.mcap";
  o.out_tum = dir + "/live.tum";
  std::string warnings;
  auto live = RunLive(o, [&](const LiveStatus& st) {
    std::printf("%s\n", st.ToLine().c_str());
    for (const std::string& w : st.warnings) warnings += w + "\n";
  });
  ASSERT_TRUE(live.ok()) << live.status().ToString();
  std::printf("%s", live->ToText().c_str());
  ASSERT_TRUE(live->capture.has_value());
  const recorder::RecordSummary& rec = *live->capture;
  // VIO took every set the recorder assembled, whatever the disk did. Counted against the run's
  // own edges (start-up and a loaded timer make fewer than 5 s x 20 Hz): every edge became a set
  // (the last may still be assembling at the stop), and a floor only a broken capture misses.
  EXPECT_LE(rec.sets, rec.trigger_edges);
  EXPECT_GE(rec.sets + 1, rec.trigger_edges) << "sets " << rec.sets << ", edges " << rec.trigger_edges;
  EXPECT_GE(rec.trigger_edges + rec.missed_triggers, 60u);
  EXPECT_EQ(live->frame_sets, rec.sets);
  EXPECT_EQ(live->vio_frames, rec.sets);
  // The faults, counted and reported.
  // 40 stalled edges, less any the loaded timer skipped (no exposure then: counted as missed).
  EXPECT_LE(rec.frames_dropped[2], 40u);
  EXPECT_GE(rec.frames_dropped[2] + rec.missed_triggers, 40u);
  EXPECT_GE(rec.incomplete, rec.frames_dropped[2]);
  EXPECT_NEAR(static_cast<double>(rec.imu_lost), 150.0, 3.0);  // 300 ms at 500 Hz.
  EXPECT_GE(live->imu_gaps, 1u);
  EXPECT_GT(rec.sets_dropped, 0u);  // The slow disk.
  EXPECT_EQ(rec.sets_written + rec.sets_dropped, rec.sets);
  EXPECT_NE(warnings.find("capture: camera 2 silent"), std::string::npos) << warnings;
  EXPECT_NE(warnings.find("capture: camera 2 back"), std::string::npos) << warnings;
  EXPECT_NE(warnings.find("vio: imu gap"), std::string::npos) << warnings;
  // One log with the raw data and the results, valid and closed.
  auto info = formats::InspectLog(o.record_out);
  ASSERT_TRUE(info.ok()) << info.status().ToString();
  EXPECT_TRUE(info->problems.empty());
  std::map<std::string, uint64_t> counts;
  for (const auto& t : info->topics) counts[t.topic] = t.count;
  EXPECT_EQ(counts["/cam0/image_raw"], rec.sets_written);
  EXPECT_GT(counts["/vio/odometry"], 0u);
  EXPECT_LE(counts["/vio/odometry"], live->vio_estimated);
  bool has_live_md = false;
  for (const auto& [name, md] : info->metadata) has_live_md = has_live_md || name == "omni_live";
  EXPECT_TRUE(has_live_md);
  // The trajectory (host clock) against the ground truth (log clock): the offset from the IMU,
  // whose recorded samples are the log's own values.
  int64_t offset = 0;
  {
    std::vector<formats::ImuSample> log_imu;
    auto reader = formats::LogReader::Open(Flight());
    ASSERT_TRUE(reader.ok());
    formats::LogReader::Callbacks cb;
    cb.on_imu = [&](const formats::ImuSample& m) {
      log_imu.push_back(m);
      return Status::Ok();
    };
    ASSERT_TRUE((*reader)->Read(cb).ok());
    auto recorded = formats::LogReader::Open(o.record_out);
    ASSERT_TRUE(recorded.ok());
    int n = 0;
    formats::LogReader::Callbacks cr;
    cr.on_imu = [&](const formats::ImuSample& m) {
      if (++n != 200) return Status::Ok();
      for (const auto& l : log_imu) {
        if (l.gyro == m.gyro && l.accel == m.accel) offset = m.t_ns - l.t_ns;
      }
      return CancelledError("found");
    };
    (void)(*recorded)->Read(cr);
    ASSERT_NE(offset, 0);
  }
  auto traj = formats::ReadTrajectory(o.out_tum);
  ASSERT_TRUE(traj.ok());
  for (auto& p : *traj) p.t_ns -= offset;
  const std::string shifted = dir + "/live_log_clock.tum";
  ASSERT_TRUE(formats::WriteTumTrajectory(shifted, *traj).ok());
  const double ate = Ate(shifted);
  std::printf("ATE through the faults %.4f m over %zu poses\n", ate, traj->size());
  // A pose for every estimated set; all but the initialization's (0.5 s of IMU at rest = 10 sets,
  // and the first set, which has no image motion to compare) estimated.
  EXPECT_EQ(traj->size(), live->vio_estimated);
  EXPECT_GE(live->vio_estimated + 11, rec.sets);
  EXPECT_LT(ate, 0.05);
}

// A VIO that cannot keep up at all (the log played 100x faster than real time): its queue stays
// bounded (max_vio_queue_frames) and what did not fit is dropped and counted, not lost silently.
TEST(Live, VioQueueIsBoundedWhenVioCannotKeepUp) {
  LiveOptions o;
  o.replay_log = Flight();
  o.rate = 100;
  o.depth = false;
  o.max_vio_queue_frames = 4;
  // A VIO many times slower than the replay can feed it on any build: eight times the features in
  // windows of 23 px instead of 11 (the default keeps up with a 100x replay under TSan, whose
  // reader is slow too).
  o.vio.frontend.max_features = 800;
  o.vio.frontend.lk_window_px = 23;
  auto live = RunLive(o, nullptr);
  ASSERT_TRUE(live.ok()) << live.status().ToString();
  std::printf("%s", live->ToText().c_str());
  EXPECT_GT(live->vio_dropped, 0u);
  EXPECT_EQ(live->vio_frames + live->vio_dropped, live->frame_sets);
  EXPECT_LE(live->vio_queue_peak, 4u);
  EXPECT_GE(live->vio_frames, 4u);  // At least the queue's last four.
}

TEST(Live, BadOptionsAreRefused) {
  LiveOptions o;
  EXPECT_NE(RunLive(o, nullptr).status().message().find("no source"), std::string::npos);
  o.replay_log = Flight();
  o.mavlink = "tcp:1.2.3.4:5";
  EXPECT_NE(RunLive(o, nullptr).status().message().find("not udp or serial"), std::string::npos);
  o.mavlink = "udp:localhost:14540";
  EXPECT_NE(RunLive(o, nullptr).status().message().find("not an IPv4 address"), std::string::npos);
  o.mavlink = "";
  o.rate = 0;
  EXPECT_NE(RunLive(o, nullptr).status().message().find("--rate"), std::string::npos);
  o.rate = 1;
  o.capture = recorder::RecordOptions();
  EXPECT_NE(RunLive(o, nullptr).status().message().find("two sources"), std::string::npos);
  o.replay_log = "";
  o.lockstep = true;
  EXPECT_NE(RunLive(o, nullptr).status().message().find("--lockstep"), std::string::npos);
  o.lockstep = false;
  o.capture->imu.rate_hz = 0;
  EXPECT_NE(RunLive(o, nullptr).status().message().find("imu.rate_hz"), std::string::npos);
  // A live.yaml with an unknown key names it.
  const std::string dir = testing::MakeTempDir();
  std::ofstream(dir + "/live.yaml") << "live: {mavlnk: udp:127.0.0.1:14540}\n";
  LiveOptions f;
  const Status bad = LoadLiveConfig(dir + "/live.yaml", &f);
  EXPECT_NE(bad.message().find("mavlnk"), std::string::npos) << bad.ToString();
}

}  // namespace
}  // namespace omni::live
