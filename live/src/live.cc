#include "omni/live/live.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <filesystem>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include <fmt/format.h>

#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/core/options_schema.h"
#include "omni/depth/mapping.h"
#include "omni/formats/log.h"
#include "omni/formats/pointcloud_io.h"
#include "omni/formats/trajectory_io.h"
#include "omni/recorder/mavlink.h"
#include "omni/recorder/mavlink_link.h"
#include "omni/recorder/record_writer.h"
#include "omni/recorder/serial.h"
#include "omni/recorder/sources.h"
#include "omni/vio/pipeline.h"

namespace omni::live {
namespace {

using recorder::HostNowNs;

constexpr size_t kReadAheadFrames = 40;  // Frame sets the replay reads ahead of its clock (2 s at 20 Hz).
constexpr size_t kOdometryBytes = 400;   // A nav_msgs/Odometry, for the recording's queue budget.

// ODOMETRY from a VIO state. OmniKit's world is gravity-aligned z-up and the IMU frame is taken as
// the vehicle body (FLU); MAVLink wants LOCAL_FRD / BODY_FRD: both turn by 180 deg about x.
// time_usec is the data's clock (the host's with capture); PX4 maps it with TIMESYNC, which
// the MavlinkLink answers on the same clock.
recorder::Odometry ToOdometry(const vio::NavState& s, const LiveOptions& o, uint8_t reset_counter) {
  const Eigen::Matrix3d F = Eigen::Vector3d(1, -1, -1).asDiagonal();
  const Eigen::Matrix3d R = F * s.T_world_imu.rotation() * F;
  const Eigen::Vector3d p = F * s.T_world_imu.translation();
  const Eigen::Vector3d v = F * (s.T_world_imu.rotation().transpose() * s.v_world);
  const Eigen::Vector3d w = F * s.omega;
  const Eigen::Quaterniond q(R);
  recorder::Odometry m;
  m.time_usec = static_cast<uint64_t>(std::max<int64_t>(0, s.t_ns / 1000));
  m.x = static_cast<float>(p.x()), m.y = static_cast<float>(p.y()), m.z = static_cast<float>(p.z());
  m.q[0] = static_cast<float>(q.w()), m.q[1] = static_cast<float>(q.x()), m.q[2] = static_cast<float>(q.y()), m.q[3] = static_cast<float>(q.z());
  m.vx = static_cast<float>(v.x()), m.vy = static_cast<float>(v.y()), m.vz = static_cast<float>(v.z());
  m.rollspeed = static_cast<float>(w.x()), m.pitchspeed = static_cast<float>(w.y()), m.yawspeed = static_cast<float>(w.z());
  // Covariances (row-major upper triangles of 6x6): pose (x y z, roll pitch yaw) in LOCAL_FRD,
  // velocity and rates in BODY_FRD. The estimator's when it has one (its attitude perturbation
  // is world-side, so in FRD it is F d too), else the configured deviations.
  Eigen::Matrix<double, 6, 6> pose_cov = Eigen::Matrix<double, 6, 6>::Zero(), vel_cov = Eigen::Matrix<double, 6, 6>::Zero();
  pose_cov.diagonal() << Eigen::Vector3d::Constant(o.position_std_m * o.position_std_m), Eigen::Vector3d::Constant(o.angle_std_rad * o.angle_std_rad);
  vel_cov.diagonal() << Eigen::Vector3d::Constant(o.velocity_std_m_s * o.velocity_std_m_s), Eigen::Vector3d::Constant(o.angle_std_rad * o.angle_std_rad);
  if (s.has_covariance) {
    Eigen::Matrix<double, 6, 6> G = Eigen::Matrix<double, 6, 6>::Zero();
    G.topLeftCorner<3, 3>() = F, G.bottomRightCorner<3, 3>() = F;
    pose_cov = G * s.covariance.topLeftCorner<6, 6>() * G.transpose();
    const Eigen::Matrix3d Rb = F * s.T_world_imu.rotation().transpose();  // World velocity -> BODY_FRD.
    vel_cov.topLeftCorner<3, 3>() = Rb * s.covariance.bottomRightCorner<3, 3>() * Rb.transpose();
  }
  for (int i = 0, k = 0; i < 6; ++i) {
    for (int j = i; j < 6; ++j, ++k) {
      m.pose_covariance[k] = static_cast<float>(pose_cov(i, j));
      m.velocity_covariance[k] = static_cast<float>(vel_cov(i, j));
    }
  }
  m.reset_counter = reset_counter;
  return m;
}

class Latencies {
 public:
  void Add(double ms) {
    window_.push_back(ms);
    all_.push_back(ms);
  }
  LatencyStats Window() { return Stats(&window_, true); }
  LatencyStats All() { return Stats(&all_, false); }

 private:
  static LatencyStats Stats(std::vector<double>* v, bool clear) {
    LatencyStats s;
    s.count = v->size();
    if (!v->empty()) {
      std::vector<double> c = *v;
      std::sort(c.begin(), c.end());
      const auto at = [&](double q) { return c[std::min(c.size() - 1, static_cast<size_t>(q * (c.size() - 1) + 0.5))]; };
      s.p50_ms = at(0.5), s.p99_ms = at(0.99), s.max_ms = c.back();
    }
    if (clear) v->clear();
    return s;
  }
  std::vector<double> window_, all_;
};

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return u.ru_utime.tv_sec + u.ru_stime.tv_sec + (u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
}

double RssMb() {
  long pages = 0, rss = 0;
  if (std::FILE* f = std::fopen("/proc/self/statm", "r")) {
    if (std::fscanf(f, "%ld %ld", &pages, &rss) != 2) rss = 0;
    std::fclose(f);
  }
  return rss * static_cast<double>(sysconf(_SC_PAGESIZE)) / 1e6;
}

// The run's figures as the results' metadata "omni_live".
std::map<std::string, std::string> LiveMetadata(const LiveOptions& o, const LiveSummary& sum, uint64_t depth_frames, Latencies& vio_lat) {
  return {{"source", o.capture ? "capture (" + o.capture->cameras.source + " cameras)" : o.replay_log},
          {"frame_sets", std::to_string(sum.frame_sets)},
          {"vio_frames", std::to_string(sum.vio_frames)},
          {"depth_frames", std::to_string(depth_frames)},
          {"depth_dropped", std::to_string(sum.depth_dropped)},
          {"imu_gaps", std::to_string(sum.imu_gaps)},
          {"vio_latency_p99_ms", fmt::format("{:.1f}", vio_lat.All().p99_ms)}};
}

std::string Fmt(const LatencyStats& l) { return l.count ? fmt::format("{:.1f}/{:.1f} ms", l.p50_ms, l.p99_ms) : std::string("-"); }

}  // namespace

Status LoadLiveConfig(const std::string& path, LiveOptions* o) {
  LiveConfigFile f;
  OMNI_RETURN_IF_ERROR(LoadOptionsYaml(path, &f));
  const std::filesystem::path dir = std::filesystem::path(path).parent_path();
  f.capture.ResolvePaths(dir.string());
  const auto resolve = [&](const std::string& p) { return ResolveRelativeTo(dir.string(), p); };
  if (!f.vio_config.empty()) OMNI_RETURN_IF_ERROR(LoadOptionsYaml(resolve(f.vio_config), &o->vio).WithContext(path + ": live.vio_config"));
  if (!f.depth_config.empty()) OMNI_RETURN_IF_ERROR(LoadOptionsYaml(resolve(f.depth_config), &o->depth_config).WithContext(path + ": live.depth_config"));
  OMNI_RETURN_IF_ERROR(f.capture.Validate().WithContext(path));
  o->capture = f.capture;
  o->depth = f.depth;
  o->mavlink = f.mavlink;
  o->odometry_rate_hz = f.odometry_rate_hz;
  o->imu_wait_ms = f.imu_wait_ms;
  o->map_interval_s = f.map_interval_s;
  return Status::Ok();
}

Status LiveOptions::Validate() const {
  if (!capture && replay_log.empty()) return InvalidArgumentError("live: no source (--config live.yaml or --replay LOG)");
  if (capture && !replay_log.empty()) return InvalidArgumentError("live: two sources: --config (capture) and --replay");
  if (capture && lockstep) return InvalidArgumentError("live: --lockstep replays a log; it has no meaning with capture");
  if (!capture && !record_out.empty()) return InvalidArgumentError("live: --record needs capture (a replayed log is recorded already; --out-log writes the results)");
  if (duration_s < 0 || imu_wait_ms < 0) return InvalidArgumentError("live: duration_s and imu_wait_ms must be >= 0");
  if (capture) OMNI_RETURN_IF_ERROR(capture->Validate());
  if (!(rate > 0) || rate > 100) return InvalidArgumentError(fmt::format("live: --rate {} (0 to 100)", rate));
  if (odometry_rate_hz < 0) return InvalidArgumentError("live: odometry_rate_hz must be >= 0");
  if (map_interval_s < 0) return InvalidArgumentError("live: map_interval_s must be >= 0");
  if (max_vio_queue_frames < 2) return InvalidArgumentError("live: max_vio_queue_frames must be >= 2");
  if (!depth && (!out_cloud.empty() || !out_octomap.empty() || map_interval_s > 0)) return InvalidArgumentError("live: the map outputs need depth (no --no-depth)");
  if (status_interval_s <= 0) return InvalidArgumentError("live: status_interval_s must be > 0");
  OMNI_RETURN_IF_ERROR(vio.Validate());
  if (depth) OMNI_RETURN_IF_ERROR(depth_config.Validate());
  return Status::Ok();
}

std::string LiveStatus::ToLine() const {
  return fmt::format(
      "[{:6.1f} s] vio {:.1f} Hz {} (p50/p99; track {}, window {}) queue {} | depth {:.1f} Hz {} dropped {} | odometry {:.0f} Hz | cpu {:.0f}% rss {:.0f} MB",
      elapsed_s, vio_hz, Fmt(vio_latency), Fmt(track_latency), Fmt(window_latency), vio_queue, depth_hz, Fmt(depth_latency), depth_dropped, odometry_hz,
      cpu_percent, rss_mb) + (capture.empty() ? std::string() : " || " + capture) + [&] {
    std::string w;
    for (const std::string& x : warnings) w += " | " + x;
    return w;
  }();
}

std::string LiveSummary::ToText() const {
  std::string s = fmt::format("live: {:.1f} s of log in {:.1f} s\n", log_span_s, wall_s);
  s += fmt::format("  vio: {} of {} frame sets processed ({} dropped), {} estimated; latency p50 {:.1f} ms, p99 {:.1f} ms, max {:.1f} ms; queue peak {}\n",
                   vio_frames, frame_sets, vio_dropped, vio_estimated, vio_latency.p50_ms, vio_latency.p99_ms, vio_latency.max_ms, vio_queue_peak);
  s += fmt::format("  vio stages: tracking p50 {:.1f} ms, p99 {:.1f} ms; keyframe window (behind the pose) p50 {:.1f} ms, p99 {:.1f} ms, max {:.1f} ms\n",
                   track_latency.p50_ms, track_latency.p99_ms, window_latency.p50_ms, window_latency.p99_ms, window_latency.max_ms);
  s += fmt::format("  depth: {} frames ({:.1f} Hz), {} dropped while busy; latency p50 {:.1f} ms, p99 {:.1f} ms; world cloud {} points\n", depth_frames,
                   depth_hz, depth_dropped, depth_latency.p50_ms, depth_latency.p99_ms, cloud_points);
  if (octomap_leaves || map_updates) s += fmt::format("  map: {} snapshots while running; octomap {} leaves, {} occupied\n", map_updates, octomap_leaves, octomap_occupied);
  s += fmt::format("  odometry: {} ODOMETRY messages sent, {} send errors; {} TIMESYNC requests answered\n", odometry_sent, send_errors, timesync_replies);
  if (imu_gaps || frames_without_imu) s += fmt::format("  imu: {} gaps seen by VIO; {} frame sets estimated before the IMU reached them\n", imu_gaps, frames_without_imu);
  s += vio.BriefReport();
  if (capture) s += "capture:\n" + capture->ToText();
  return s;
}

Result<LiveSummary> RunLive(const LiveOptions& o, const std::function<void(const LiveStatus&)>& on_status) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  std::unique_ptr<formats::LogReader> reader;
  Rig rig;
  std::optional<recorder::RecordSources> sources;
  if (o.capture) {
    OMNI_ASSIGN_OR_RETURN(rig, recorder::LoadRecordRig(*o.capture));
    OMNI_ASSIGN_OR_RETURN(sources, recorder::OpenRecordSources(*o.capture));
  } else {
    OMNI_ASSIGN_OR_RETURN(reader, formats::LogReader::Open(o.replay_log));
    if (!reader->rig().ok()) return reader->rig().status().WithContext(o.replay_log);
    rig = *reader->rig();
    OMNI_RETURN_IF_ERROR(CheckRigExtrinsics(rig, o.replay_log + " (its rig)", /*strict=*/false));
  }
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<vio::VioPipeline> vio, vio::VioPipeline::Create(rig, o.cameras, o.vio, /*background_window=*/!o.lockstep));
  std::unique_ptr<depth::DepthEstimator> depth_kernel;
  std::unique_ptr<depth::WorldMap> world;  // The same stage as omni depth's: mapping.fusion, OctoMap, own thread.
  if (o.depth) {
    OMNI_ASSIGN_OR_RETURN(depth_kernel, depth::DepthEstimator::Create(rig, o.depth_config.depth));
    OMNI_ASSIGN_OR_RETURN(world, depth::WorldMap::Create(o.depth_config.mapping, /*cloud=*/true, !o.out_octomap.empty()));
  }
  std::unique_ptr<formats::LogWriter> out_log;
  std::mutex out_mu;  // The results log is written from the VIO and the depth threads.
  if (!o.out_log.empty()) {
    OMNI_ASSIGN_OR_RETURN(out_log, formats::LogWriter::Create(o.out_log, rig));
  }
  // Results go to the results log (--out-log) and into the recording (--record, through the
  // recorder's writer, which counts what it has to drop). `w` owns what it writes.
  std::atomic<recorder::RecordWriter*> rec_writer{nullptr};
  const bool keep_tracks = !o.out_log.empty() || !o.record_out.empty();
  vio->set_keep_tracks(keep_tracks);
  const auto write_result = [&](size_t bytes, const recorder::RecordWriter::ResultFn& w) -> Status {
    if (recorder::RecordWriter* r = rec_writer.load()) r->PushResult(bytes, w);
    if (!out_log) return Status::Ok();
    std::lock_guard<std::mutex> l(out_mu);
    return w(out_log.get());
  };
  std::unique_ptr<recorder::MavlinkLink> mav;
  if (!o.mavlink.empty()) {
    OMNI_ASSIGN_OR_RETURN(mav, recorder::MavlinkLink::Open(o.mavlink));
  }
  int64_t t_first = o.capture ? HostNowNs() : 0;
  if (reader) {
    if (const auto& st = reader->mcap().statistics()) t_first = static_cast<int64_t>(st->message_start_time);
  }
  vio->set_time_origin(t_first);

  LiveSummary sum;
  std::mutex mu;  // Guards everything below shared between the stages.
  std::condition_variable vio_cv, depth_cv;
  struct Item {
    std::optional<formats::ImuSample> imu;
    std::shared_ptr<const formats::FrameSet> frame;
    int64_t available_ns = 0;  // When the source had it (the live clock's "now" for that data).
  };
  std::deque<Item> vio_queue;
  size_t queued_frames = 0;  // Frame sets in vio_queue (the IMU samples between them aside); under mu.
  struct DepthJob {
    std::shared_ptr<const formats::FrameSet> frame;
    SE3 T_world_body;
    int64_t available_ns = 0;
  };
  std::optional<DepthJob> depth_slot;
  bool source_done = false, vio_done = false;
  Status failure = Status::Ok();
  Latencies vio_lat, depth_lat, track_lat, window_lat;
  vio->set_on_keyframe([&](const vio::FrameUpdate& k) {
    std::lock_guard<std::mutex> l(mu);
    window_lat.Add(k.keyframe_stage_ms + k.estimator_ms);
  });
  // Counted by the VIO thread (IMU-rate and frame-rate sends), read by the status thread: atomics,
  // so neither path needs `mu` around the link's write.
  std::atomic<uint64_t> odometry_sent{0}, send_errors{0};
  uint64_t depth_frames = 0;
  std::vector<formats::StampedPose> traj;
  uint8_t reset_counter = 0;
  uint8_t seq = 0;
  int64_t next_odometry_ns = 0;
  const int64_t odometry_period = o.odometry_rate_hz > 0 ? static_cast<int64_t>(1e9 / o.odometry_rate_hz) : 0;

  const auto send = [&](const vio::NavState& s) {
    if (!mav) return;
    const auto frame = recorder::EncodeMavlink2(recorder::kMsgOdometry, recorder::EncodeOdometry(ToOdometry(s, o, reset_counter)), seq++, o.sysid, o.compid);
    if (mav->Send(frame).ok()) odometry_sent.fetch_add(1, std::memory_order_relaxed);
    else send_errors.fetch_add(1, std::memory_order_relaxed);
  };
  std::vector<std::string> warnings;  // For the next status line; under mu.
  int64_t last_imu_ns = -1;          // The newest IMU sample VIO took (VIO's thread).
  // The VIO stage on one item (the same calls, in the same order, as RunBatchVio).
  const auto vio_apply = [&](const Item& it) -> Status {
    if (it.imu) {
      const int gaps = vio->imu_gaps();
      std::optional<vio::NavState> st = vio->AddImu(*it.imu);
      if (vio->imu_gaps() > gaps) {  // The pipeline's rule (> 3 periods), reported as it happens.
        std::lock_guard<std::mutex> l(mu);
        sum.imu_gaps = static_cast<uint64_t>(vio->imu_gaps());
        warnings.push_back(fmt::format("vio: imu gap of {:.3f} s", (it.imu->t_ns - last_imu_ns) * 1e-9));
      }
      last_imu_ns = std::max(last_imu_ns, it.imu->t_ns);
      if (st && odometry_period > 0 && it.imu->t_ns >= next_odometry_ns) {
        next_odometry_ns = it.imu->t_ns + odometry_period;
        send(*st);
        OMNI_RETURN_IF_ERROR(write_result(kOdometryBytes, [t = it.imu->t_ns, s = *st](formats::LogWriter* w) {
          return w->WriteOdometry(formats::kVioImuOdometryTopic, t, s.T_world_imu, s.v_world, s.omega);
        }));
      }
      return Status::Ok();
    }
    OMNI_ASSIGN_OR_RETURN(std::optional<vio::FrameUpdate> up, vio->AddFrameSet(*it.frame));
    if (keep_tracks) {  // The features as tracked, for inspection (as omni vio's results log).
      std::shared_ptr<const vio::FrontendFrame> tracks = vio->last_tracked();
      size_t n = 0;
      for (const auto& c : tracks->cameras) n += c.size();
      OMNI_RETURN_IF_ERROR(write_result(vio::kTrackPointBytes * n, [tracks, &rig, cams = vio->cameras()](formats::LogWriter* w) {
        return vio::WriteTracks(w, formats::kVioTracksTopic, *tracks, rig, cams);
      }));
    }
    if (up) {
      OMNI_RETURN_IF_ERROR(write_result(kOdometryBytes, [t = up->state.t_ns, s = up->state](formats::LogWriter* w) {
        return w->WriteOdometry(formats::kVioOdometryTopic, t, s.T_world_imu, s.v_world, s.omega);
      }));
    }
    if (up) {
      if (up->reinitialized) ++reset_counter;  // VIO's thread only, as send().
      send(up->state);  // Outside `mu`: a slow link must not stall the capture callbacks that take it.
      next_odometry_ns = up->state.t_ns + odometry_period;
    }
    std::lock_guard<std::mutex> l(mu);
    ++sum.vio_frames;
    if (!up) return Status::Ok();
    ++sum.vio_estimated;
    if (it.frame->t_ns > last_imu_ns) ++sum.frames_without_imu;
    if (up->reinitialized) warnings.push_back("vio: re-initialized (" + up->failure + ")");
    vio_lat.Add((HostNowNs() - it.available_ns) * 1e-6);
    track_lat.Add(up->track_ms);
    traj.push_back({up->state.t_ns, up->state.T_world_imu});  // IMU clock (stamp + timeshift).
    if (depth_kernel) {
      if (depth_slot) ++sum.depth_dropped;  // Depth is still on an older frame set: this one replaces the waiting one.
      depth_slot = DepthJob{it.frame, up->state.T_world_imu, it.available_ns};
      depth_cv.notify_one();
    }
    return Status::Ok();
  };
  // A frame set goes to VIO after the IMU up to its IMU time (a positive camera-IMU timeshift
  // puts that after its stamp); one thread feeds it (the VIO thread, or the source in lockstep).
  vio::ImuFrameOrder<Item> imu_order(vio->frame_imu_lag_ns());
  const auto vio_step = [&](const Item& it) -> Status {
    return it.imu ? imu_order.Imu(it, it.imu->t_ns, vio_apply) : imu_order.Frame(it, it.frame->t_ns, vio_apply);
  };
  // The map as it grows (on the depth thread, after a fusion): the world cloud into the results,
  // the files replaced whole (written beside, then renamed: a reader never sees half a file).
  const int64_t map_period = static_cast<int64_t>(o.map_interval_s * 1e9);
  int64_t next_map_ns = HostNowNs() + map_period;
  uint64_t map_updates = 0;
  // The map files (--out-cloud, --out-octomap): while running and at the end.
  const auto write_map_files = [&](const formats::PointCloud& cloud) -> Status {
    if (!o.out_cloud.empty()) OMNI_RETURN_IF_ERROR(ReplaceFileAtomically(o.out_cloud, [&](const std::string& f) { return formats::WritePointCloud(f, cloud); }));
    if (const depth::OccupancyMap* octomap = world->octomap()) {
      OMNI_RETURN_IF_ERROR(ReplaceFileAtomically(o.out_octomap, [&](const std::string& f) { return octomap->WriteBinary(f); }));
    }
    return Status::Ok();
  };
  const auto write_map = [&](int64_t t_ns) -> Status {
    auto cloud = std::make_shared<const formats::PointCloud>(world->Cloud());
    OMNI_RETURN_IF_ERROR(write_result(cloud->points.size() * 12, [t_ns, cloud](formats::LogWriter* w) {
      return w->WritePointCloud(formats::kMapPointsTopic, t_ns, cloud->points, {}, "", "world");
    }));
    OMNI_RETURN_IF_ERROR(write_map_files(*cloud));
    std::lock_guard<std::mutex> l(mu);
    ++map_updates;
    return Status::Ok();
  };
  const auto depth_step = [&](const DepthJob& job) -> Status {
    OMNI_ASSIGN_OR_RETURN(depth::DepthFrame frame, depth_kernel->Process(*job.frame));
    world->Add(&frame, depth_kernel->pairs(), job.T_world_body);
    if (map_period > 0 && HostNowNs() >= next_map_ns) {
      next_map_ns = HostNowNs() + map_period;
      OMNI_RETURN_IF_ERROR(write_map(job.frame->t_ns));
    }
    const size_t cloud_bytes = frame.points_body.size() * 16;
    auto cloud = std::make_shared<const depth::DepthFrame>(std::move(frame));
    OMNI_RETURN_IF_ERROR(write_result(cloud_bytes, [t = job.frame->t_ns, cloud](formats::LogWriter* w) {
      return w->WritePointCloud(formats::kDepthPointsTopic, t, cloud->points_body, cloud->pair_of_point, "pair", "imu");
    }));
    std::lock_guard<std::mutex> l(mu);
    ++depth_frames;
    depth_lat.Add((HostNowNs() - job.available_ns) * 1e-6);
    return Status::Ok();
  };

  const int64_t wall0 = HostNowNs();
  // The clock of the data's time base (the ODOMETRY stamps), for the TIMESYNC answers: the host
  // clock with capture, the replay clock, or in lockstep the newest stamp read.
  auto data_now = std::make_shared<std::atomic<int64_t>>(t_first);
  if (mav) {
    mav->StartTimesyncResponder(
        [data_now, capture = o.capture.has_value(), lockstep = o.lockstep, t_first, wall0, rate = o.rate]() -> int64_t {
          if (capture) return HostNowNs();
          if (lockstep) return data_now->load();
          return t_first + static_cast<int64_t>((HostNowNs() - wall0) * rate);
        },
        o.sysid, o.compid);
  }
  std::thread vio_thread, depth_thread;
  if (!o.lockstep) {
    vio_thread = std::thread([&] {
      const int64_t imu_wait_ns = static_cast<int64_t>(o.imu_wait_ms * 1e6);
      for (;;) {
        Item it;
        {
          std::unique_lock<std::mutex> l(mu);
          for (;;) {
            vio_cv.wait(l, [&] { return !vio_queue.empty() || source_done || !failure.ok(); });
            if (vio_queue.empty() || !failure.ok()) break;
            // With capture, a frame set waits (up to imu_wait) for the IMU to reach its stamp: IMU
            // samples queued behind it go first. A replayed log comes in time order already.
            auto pick = vio_queue.begin();
            const Item& front = vio_queue.front();
            if (o.capture && front.frame && front.frame->t_ns > last_imu_ns && !source_done) {
              pick = std::find_if(vio_queue.begin(), vio_queue.end(), [](const Item& i) { return i.imu.has_value(); });
              if (pick == vio_queue.end()) {
                const int64_t until = front.available_ns + imu_wait_ns;
                if (HostNowNs() < until) {
                  vio_cv.wait_for(l, std::chrono::nanoseconds(until - HostNowNs()));
                  continue;
                }
                pick = vio_queue.begin();  // Waited long enough (an IMU gap): on without it.
              }
            }
            it = std::move(*pick);
            vio_queue.erase(pick);
            queued_frames -= it.frame != nullptr;
            break;
          }
          if (!it.imu && !it.frame) break;
        }
        Status s = vio_step(it);
        if (!s.ok()) {
          std::lock_guard<std::mutex> l(mu);
          if (failure.ok()) failure = s.WithContext("vio");
          break;
        }
      }
      bool ok = false;
      {
        std::lock_guard<std::mutex> l(mu);
        ok = failure.ok();
      }
      if (Status s = ok ? imu_order.Flush(vio_apply) : Status::Ok(); !s.ok()) {  // The frame sets still waiting for IMU.
        std::lock_guard<std::mutex> l(mu);
        if (failure.ok()) failure = s.WithContext("vio");
      }
      std::lock_guard<std::mutex> l(mu);
      vio_done = true;
      depth_cv.notify_all();
    });
    if (depth_kernel) {
      depth_thread = std::thread([&] {
        // Depth yields to VIO: a lower priority for this thread and the pair workers it starts
        // (Linux threads inherit the nice value of their creator).
        setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), 10);
        for (;;) {
          DepthJob job;
          {
            std::unique_lock<std::mutex> l(mu);
            depth_cv.wait(l, [&] { return depth_slot || vio_done || !failure.ok(); });
            if (!depth_slot || !failure.ok()) break;
            job = std::move(*depth_slot);
            depth_slot.reset();
          }
          Status s = depth_step(job);
          std::lock_guard<std::mutex> l(mu);
          if (!s.ok()) {
            if (failure.ok()) failure = s.WithContext("depth");
            break;
          }
        }
      });
    }
  }

  // Status lines from their own thread (the source sleeps and the stages block). With capture it
  // also passes a stop on to the recorder (asked for, or a stage failed).
  std::atomic<bool> finished{false};
  std::atomic<bool> stop_capture{false};
  std::string capture_line;  // The recorder's latest status; under mu.
  std::thread status_thread([&] {
    int64_t last = wall0;
    double cpu_last = CpuSeconds();
    uint64_t vio_last = 0, depth_last = 0, odo_last = 0, dropped_at_status = 0;
    const auto period = std::chrono::nanoseconds(static_cast<int64_t>(o.status_interval_s * 1e9));
    while (!finished) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
      if (o.stop && o.stop->load()) stop_capture = true;
      const int64_t now = HostNowNs();
      if (now - last < period.count()) continue;
      LiveStatus st;
      const double dt = (now - last) * 1e-9;
      const double cpu = CpuSeconds();
      {
        std::lock_guard<std::mutex> l(mu);
        st.elapsed_s = (now - wall0) * 1e-9;
        st.vio_hz = (sum.vio_frames - vio_last) / dt, vio_last = sum.vio_frames;
        st.depth_hz = (depth_frames - depth_last) / dt, depth_last = depth_frames;
        const uint64_t sent = odometry_sent.load(std::memory_order_relaxed);
        st.odometry_hz = (sent - odo_last) / dt, odo_last = sent;
        st.vio_latency = vio_lat.Window();
        st.track_latency = track_lat.Window();
        st.window_latency = window_lat.Window();
        st.depth_latency = depth_lat.Window();
        st.vio_queue = queued_frames;
        st.depth_dropped = sum.depth_dropped;
        st.capture = capture_line;
        st.warnings.swap(warnings);
        if (sum.vio_dropped > dropped_at_status) {
          st.warnings.push_back(fmt::format("vio: {} frame sets dropped, its queue full ({} sets behind)", sum.vio_dropped - dropped_at_status,
                                            o.max_vio_queue_frames));
          dropped_at_status = sum.vio_dropped;
        }
        if (!failure.ok()) stop_capture = true;
      }
      st.cpu_percent = 100 * (cpu - cpu_last) / dt;
      st.rss_mb = RssMb();
      cpu_last = cpu, last = now;
      if (on_status) on_status(st);
    }
  });

  // The source: the log in time order, paced by the replay clock (or, in lockstep, each item
  // through every stage before the next is read).
  const double rate = o.rate;
  const auto pace = [&](int64_t t_ns) -> int64_t {
    const int64_t due = wall0 + static_cast<int64_t>((t_ns - t_first) / rate);
    for (int64_t now = HostNowNs(); now < due; now = HostNowNs()) {
      if (o.stop && o.stop->load()) break;
      recorder::SleepUntilNs(std::min<int64_t>(due, now + 50'000'000));  // Slices: a stop is seen within 50 ms.
    }
    return std::max(due, wall0);
  };
  int64_t first_frame = -1, last_frame = -1;  // The source's frame sets (their span); under mu.
  const auto lockstep_depth = [&]() -> Status {  // In lockstep, depth runs on each frame set VIO estimated.
    if (!depth_slot) return Status::Ok();
    DepthJob job = std::move(*depth_slot);
    depth_slot.reset();
    return depth_step(job);
  };
  const auto push = [&](Item it) -> Status {
    if (o.stop && o.stop->load()) return CancelledError("stopped");
    if (it.frame) {
      std::lock_guard<std::mutex> l(mu);
      ++sum.frame_sets;
      if (first_frame < 0) first_frame = it.frame->t_ns;
      last_frame = it.frame->t_ns;
    }
    if (o.lockstep) {
      OMNI_RETURN_IF_ERROR(vio_step(it));
      return lockstep_depth();
    }
    std::lock_guard<std::mutex> l(mu);
    if (!failure.ok()) return failure;
    // VIO sees every sample and frame set unless it falls a whole queue behind (it cannot keep
    // up at all): then new ones are dropped and counted, so that memory stays bounded.
    if (it.frame ? queued_frames >= o.max_vio_queue_frames : vio_queue.size() >= 100 * o.max_vio_queue_frames) {
      ++(it.frame ? sum.vio_dropped : sum.imu_dropped);
      return Status::Ok();
    }
    queued_frames += it.frame != nullptr;
    sum.vio_queue_peak = std::max(sum.vio_queue_peak, queued_frames);
    vio_queue.push_back(std::move(it));
    vio_cv.notify_one();
    return Status::Ok();
  };
  // The log is read (and its chunks decompressed) ahead of the replay clock by a thread of its
  // own, so that a chunk's decompression does not hold frames back past their time as a camera
  // would not.
  std::mutex ahead_mu;
  std::condition_variable ahead_cv;
  std::deque<Item> ahead;
  size_t ahead_frames = 0;
  bool ahead_done = false, ahead_quit = false;
  Status read = Status::Ok();
  const auto produce = [&](Item it) -> Status {
    if (o.lockstep) {
      it.available_ns = HostNowNs();
      data_now->store(it.frame ? it.frame->t_ns : it.imu->t_ns);
      return push(std::move(it));
    }
    std::unique_lock<std::mutex> l(ahead_mu);
    ahead_cv.wait(l, [&] { return ahead_frames < kReadAheadFrames || ahead_quit; });
    if (ahead_quit) return CancelledError("stopped");
    ahead_frames += it.frame != nullptr;
    ahead.push_back(std::move(it));
    ahead_cv.notify_all();
    return Status::Ok();
  };
  formats::LogReader::Callbacks cb;
  cb.on_imu = [&](const formats::ImuSample& s) -> Status {
    Item it;
    it.imu = s;
    return produce(std::move(it));
  };
  cb.on_frame_set = [&](const formats::FrameSet& fs) -> Status {
    Item it;
    it.frame = std::make_shared<const formats::FrameSet>(fs);
    return produce(std::move(it));
  };
  const auto read_log = [&] {
    Status r = reader->Read(cb);
    std::lock_guard<std::mutex> l(ahead_mu);
    read = r;
    ahead_done = true;
    ahead_cv.notify_all();
  };
  const auto finish_stages = [&] {  // The source ended: VIO and depth work off their queues.
    {
      std::lock_guard<std::mutex> l(mu);
      source_done = true;
    }
    vio_cv.notify_all();
    if (vio_thread.joinable()) vio_thread.join();  // It sets vio_done and wakes depth on its way out.
    if (depth_thread.joinable()) depth_thread.join();
  };
  if (o.capture) {
    recorder::RecordRun run;
    run.out = o.record_out;
    run.duration_s = o.duration_s;
    run.stop = &stop_capture;
    run.on_status = [&](const recorder::RecordStatus& st) {
      std::lock_guard<std::mutex> l(mu);
      capture_line = st.Figures();  // The live line has its own clock; the warnings go with the live ones.
      for (const std::string& w : st.warnings) warnings.push_back("capture: " + w);
    };
    run.on_frame_set = [&](std::shared_ptr<const formats::FrameSet> fs) {
      Item it;
      it.frame = std::move(fs);
      it.available_ns = HostNowNs();
      if (!push(std::move(it)).ok()) stop_capture = true;
    };
    run.on_imu = [&](const formats::ImuSample& m) {
      Item it;
      it.imu = m;
      it.available_ns = HostNowNs();
      if (!push(std::move(it)).ok()) stop_capture = true;
    };
    run.on_writer = [&](recorder::RecordWriter* w) { rec_writer = w; };
    run.before_close = [&] {  // The last results and the live summary go into the recording before it closes.
      finish_stages();
      if (recorder::RecordWriter* w = rec_writer.load()) {
        std::lock_guard<std::mutex> l(mu);
        w->PushResult(0, [md = LiveMetadata(o, sum, depth_frames, vio_lat)](formats::LogWriter* lw) { return lw->WriteMetadata("omni_live", md); });
      }
    };
    Result<recorder::RecordSummary> rec = recorder::Record(*o.capture, rig, std::move(*sources), run);
    rec_writer = nullptr;
    finish_stages();  // Record failed before its end: the stages stop here.
    if (!rec.ok()) {
      std::lock_guard<std::mutex> l(mu);
      if (failure.ok()) failure = rec.status().WithContext("capture");
    } else {
      sum.capture = *rec;
    }
  } else if (o.lockstep) {
    read_log();
    if (read.ok()) {
      read = imu_order.Flush([&](const Item& it) -> Status {
        OMNI_RETURN_IF_ERROR(vio_apply(it));
        return lockstep_depth();
      });
    }
  } else {
    std::thread reader_thread(read_log);
    // The pacer: each item leaves when the replay clock reaches its stamp.
    for (;;) {
      Item it;
      {
        std::unique_lock<std::mutex> l(ahead_mu);
        ahead_cv.wait(l, [&] { return !ahead.empty() || ahead_done; });
        if (ahead.empty()) break;
        it = std::move(ahead.front());
        ahead.pop_front();
        ahead_frames -= it.frame != nullptr;
        ahead_cv.notify_all();
      }
      it.available_ns = pace(it.frame ? it.frame->t_ns : it.imu->t_ns);
      if (!push(std::move(it)).ok()) {  // Stopped, or a stage failed (`failure` says why).
        std::lock_guard<std::mutex> l(ahead_mu);
        ahead_quit = true;
        ahead_cv.notify_all();
        break;
      }
    }
    reader_thread.join();
  }
  if (read.code() == StatusCode::kCancelled) read = Status::Ok();  // Ctrl-C: finish what is queued.
  if (!read.ok()) {
    std::lock_guard<std::mutex> l(mu);
    if (failure.ok()) failure = read;
  }
  finish_stages();
  finished = true;
  status_thread.join();
  if (!failure.ok()) return failure;
  OMNI_RETURN_IF_ERROR(vio->Flush().WithContext("vio"));

  sum.wall_s = (HostNowNs() - wall0) * 1e-9;
  sum.log_span_s = first_frame >= 0 ? (last_frame - first_frame) * 1e-9 : 0;
  sum.vio = vio->Summary(sum.wall_s);
  sum.vio_latency = vio_lat.All();
  sum.track_latency = track_lat.All();
  sum.window_latency = window_lat.All();
  sum.depth_latency = depth_lat.All();
  sum.depth_frames = depth_frames;
  sum.depth_hz = sum.wall_s > 0 ? depth_frames / sum.wall_s : 0;
  sum.odometry_sent = odometry_sent.load();
  sum.send_errors = send_errors.load();
  if (mav) {
    mav->StopResponder();  // The count is final then.
    sum.timesync_replies = mav->timesync_replies;
  }
  if (!o.out_tum.empty()) OMNI_RETURN_IF_ERROR(formats::WriteTumTrajectory(o.out_tum, traj));
  if (out_log) {
    OMNI_RETURN_IF_ERROR(out_log->WriteMetadata("omni_live", LiveMetadata(o, sum, depth_frames, vio_lat)));
    OMNI_RETURN_IF_ERROR(out_log->Close());
  }
  if (world) {
    const formats::PointCloud cloud = world->Cloud();
    sum.cloud_points = cloud.points.size();
    OMNI_RETURN_IF_ERROR(write_map_files(cloud));
    if (const depth::OccupancyMap* octomap = world->octomap()) sum.octomap_leaves = octomap->num_leaves(), sum.octomap_occupied = octomap->num_occupied();
  }
  sum.map_updates = map_updates;
  return sum;
}

}  // namespace omni::live
