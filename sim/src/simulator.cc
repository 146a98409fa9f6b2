#include "omni/sim/simulator.h"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <optional>
#include <random>
#include <thread>

#include "omni/formats/feature_tracks.h"
#include "omni/formats/pointcloud_io.h"
#include "omni/formats/trajectory_io.h"

namespace omni::sim {
namespace {

const Eigen::Vector3d kGravity(0, 0, -9.81);

// Rows are handed out in small blocks from a shared counter: image halves differ in cost (floor
// against far walls), so a static split leaves one thread idle.
template <typename Fn>
void ParallelRows(int rows, int threads, Fn fn) {
  if (threads <= 1) {
    fn(0, rows);
    return;
  }
  constexpr int kBlock = 8;
  std::atomic<int> next{0};
  auto work = [&] {
    for (int a = next.fetch_add(kBlock); a < rows; a = next.fetch_add(kBlock)) fn(a, std::min(rows, a + kBlock));
  };
  std::vector<std::thread> pool;
  for (int k = 0; k < threads; ++k) pool.emplace_back(work);
  for (auto& t : pool) t.join();
}

}  // namespace

Status SimOptions::Validate() const {
  OMNI_RETURN_IF_ERROR(trajectory.Validate());
  OMNI_RETURN_IF_ERROR(scene.Validate());
  if (width < 0 || height < 0 || (width == 0) != (height == 0)) return InvalidArgumentError("resolution must be WxH with both positive");
  if (!(camera_rate_hz > 0) || imu_rate_hz < 0 || !(mocap_rate_hz > 0)) return InvalidArgumentError("sensor rates must be positive");
  if (image_noise_sigma < 0 || supersampling < 1 || supersampling > 4) return InvalidArgumentError("image noise >= 0, supersampling 1..4");
  if (!(exposure_variation >= 0 && exposure_variation < 1)) return InvalidArgumentError("exposure variation must be in [0, 1)");
  if (oracle_tracks < 0 || oracle_tracks > 10000) return InvalidArgumentError("oracle tracks per camera must be in 0..10000");
  if (exposure_s < 0 || blur_samples < 1) return InvalidArgumentError("exposure_s >= 0 and blur_samples >= 1");
  if (lidar.enabled && (!(lidar.rate_hz > 0) || lidar.points_per_scan < 1)) return InvalidArgumentError("lidar rate and points per scan must be positive");
  if (!(accel_turn_on_bias >= 0 && accel_turn_on_bias < 10) || !(gyro_turn_on_bias >= 0 && gyro_turn_on_bias < 1)) {
    return InvalidArgumentError(fmt::format("turn-on biases must be in [0, 10) m/s^2 and [0, 1) rad/s, got {} and {}", accel_turn_on_bias, gyro_turn_on_bias));
  }
  return Status::Ok();
}

std::string SimSummary::ToText() const {
  std::string s = fmt::format(
      "{} frame sets, {} IMU samples, {} mocap poses, {} lidar scans over {:.1f} s ({:.1f} m flown); rendering {:.1f} s ({:.1f} frame sets/s)\n", frame_sets,
      imu_samples, mocap_poses, lidar_scans, duration_s, length_m, render_seconds, render_seconds > 0 ? frame_sets / render_seconds : 0.0);
  if (!accel_bias0.isZero() || !gyro_bias0.isZero()) {
    s += fmt::format("IMU turn-on biases: accelerometer [{:.4f}, {:.4f}, {:.4f}] m/s^2, gyro [{:.5f}, {:.5f}, {:.5f}] rad/s\n", accel_bias0.x(),
                     accel_bias0.y(), accel_bias0.z(), gyro_bias0.x(), gyro_bias0.y(), gyro_bias0.z());
  }
  return s;
}

std::vector<Eigen::Vector3f> LidarScan(const Scene& scene, const SE3& T_world_lidar, const LidarOptions& o, int64_t scan, uint64_t seed) {
  std::mt19937_64 rng(seed * 1315423911ull + static_cast<uint64_t>(scan));
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<Eigen::Vector3f> points;
  points.reserve(o.points_per_scan);
  const double lo = o.fov_down_deg * M_PI / 180, hi = o.fov_up_deg * M_PI / 180;
  const Eigen::Matrix3d R = T_world_lidar.rotation();
  for (int i = 0; i < o.points_per_scan; ++i) {
    // Additive recurrences with irrational steps (golden ratio, sqrt 2): the pattern fills the
    // field of view more densely scan after scan and never repeats.
    const double n = static_cast<double>(scan) * o.points_per_scan + i;
    const double az = 2 * M_PI * std::fmod(n * 0.6180339887498949, 1.0);
    const double el = lo + (hi - lo) * std::fmod(n * 0.4142135623730951 + 0.5, 1.0);
    const Eigen::Vector3d dir(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
    Hit hit;
    if (!scene.Intersect(T_world_lidar.translation(), R * dir, &hit)) continue;
    if (hit.distance < o.min_range_m || hit.distance > o.max_range_m) continue;
    const double range = hit.distance + o.range_noise_m * noise(rng);
    points.push_back((range * dir).cast<float>());
  }
  return points;
}

Result<Rig> RenderedRig(const Rig& rig, int width, int height) {
  Rig out = rig;
  // The simulated rig is exact: its camera-to-camera chain is the one its T_cam_imu imply (a real
  // calibration's chain disagrees with its IMU extrinsics by centimetres).
  for (int i = 1; i < out.num_cameras(); ++i) {
    if (out.cameras[i].T_cam_imu && out.cameras[i - 1].T_cam_imu) {
      out.cameras[i].T_cn_cnm1 = *out.cameras[i].T_cam_imu * out.cameras[i - 1].T_cam_imu->Inverse();
    }
  }
  if (width == 0) return out;
  for (RigCamera& c : out.cameras) {
    Result<std::unique_ptr<CameraModel>> scaled = c.model->Scaled(width, height);
    if (!scaled.ok()) return scaled.status().WithContext(c.name);
    c.model = std::shared_ptr<const CameraModel>(std::move(scaled).value());
  }
  return out;
}

Renderer::Renderer(const Scene* scene, const CameraModel* camera, int ss, bool vignetting) : scene_(scene), camera_(camera), ss_(ss) {
  const int w = camera->width(), h = camera->height();
  rays_.assign(static_cast<size_t>(w) * h * ss * ss, Eigen::Vector3f::Zero());
  pixel_angle_.assign(static_cast<size_t>(w) * h, 0.f);
  vignette_.assign(static_cast<size_t>(w) * h, 1.f);
  for (int v = 0; v < h; ++v) {
    for (int u = 0; u < w; ++u) {
      const size_t px = static_cast<size_t>(v) * w + u;
      for (int sy = 0; sy < ss; ++sy) {
        for (int sx = 0; sx < ss; ++sx) {
          Eigen::Vector3d ray;
          const Eigen::Vector2d uv(u + (sx + 0.5) / ss - 0.5, v + (sy + 0.5) / ss - 0.5);
          if (camera->Unproject(uv, &ray)) rays_[px * ss * ss + sy * ss + sx] = ray.cast<float>();
        }
      }
      Eigen::Vector3d r0, r1;
      if (camera->Unproject(Eigen::Vector2d(u, v), &r0) && camera->Unproject(Eigen::Vector2d(u + 1, v), &r1)) {
        pixel_angle_[px] = static_cast<float>(std::acos(std::clamp(r0.dot(r1), -1.0, 1.0)));
        // Fall-off with the angle from the optical axis (fisheye lenses lose ~40% at 90 deg).
        if (!vignetting) continue;
        const double off_axis = std::acos(std::clamp(r0.z(), -1.0, 1.0));
        vignette_[px] = static_cast<float>(1.0 - 0.4 * std::pow(std::min(off_axis / (M_PI / 2), 1.3), 2) / 1.69);
      }
    }
  }
}

void Renderer::Render(const SE3& T_world_cam, uint8_t* image, double gain, int threads) const {
  const int w = camera_->width(), h = camera_->height();
  const Eigen::Matrix3f R = T_world_cam.rotation().cast<float>();
  const Eigen::Vector3d o = T_world_cam.translation();
  ParallelRows(h, threads, [&](int v0, int v1) {
    for (int v = v0; v < v1; ++v) {
      for (int u = 0; u < w; ++u) {
        const size_t px = static_cast<size_t>(v) * w + u;
        double sum = 0;
        int n = 0;
        for (int k = 0; k < ss_ * ss_; ++k) {
          const Eigen::Vector3f& ray = rays_[px * ss_ * ss_ + k];
          if (ray.squaredNorm() == 0) continue;
          Hit hit;
          const Eigen::Vector3d dir = (R * ray).cast<double>();
          if (!scene_->Intersect(o, dir, &hit)) continue;
          // Footprint: the pixel's angular size at this distance, widened for grazing views.
          const double cos_inc = std::max(0.2, std::abs(hit.normal.dot(dir)));
          sum += scene_->Shade(hit, hit.distance * pixel_angle_[px] / ss_ / cos_inc);
          ++n;
        }
        const double value = n ? 255.0 * gain * vignette_[px] * sum / (ss_ * ss_) : 0.0;
        image[px] = static_cast<uint8_t>(std::clamp(std::lround(value), 0l, 255l));
      }
    }
  });
}

bool Renderer::PointAt(const SE3& T_world_cam, const Eigen::Vector2d& uv, Eigen::Vector3d* point) const {
  Eigen::Vector3d ray;
  if (!camera_->Unproject(uv, &ray)) return false;
  Hit hit;
  if (!scene_->Intersect(T_world_cam.translation(), T_world_cam.rotation() * ray, &hit)) return false;
  *point = hit.point;
  return true;
}

namespace {

// Exact observations of scene points, kept as a feature tracker keeps its tracks: each camera owns
// up to `per_camera` points (rays through random pixels within 70 deg of its axis, onto the
// scene), a point lives while its owner sees it, and it is observed in every camera that sees it
// (in front, inside the image, nothing nearer on the ray), the owner's observation first.
class OracleTracks {
 public:
  OracleTracks(const Scene* scene, const Rig* rig, int per_camera, uint64_t seed)
      : scene_(scene), rig_(rig), per_camera_(per_camera), rng_(seed * 0x9E3779B97F4A7C15ull + 5) {}

  std::vector<formats::TrackPoint> Observe(const SE3& T_world_body) {
    const int n = rig_->num_cameras();
    std::vector<SE3> T_world_cam;
    for (const RigCamera& c : rig_->cameras) T_world_cam.push_back(T_world_body * c.T_cam_imu->Inverse());
    std::vector<formats::TrackPoint> out;
    std::vector<int> owned(n, 0);
    std::vector<Point> alive;
    for (Point& p : points_) {
      if (!ObservePoint(p, T_world_cam, &out)) continue;
      ++p.age;
      ++owned[p.owner];
      alive.push_back(p);
    }
    points_ = std::move(alive);
    std::uniform_real_distribution<double> unit(0.0, 1.0);
    for (int c = 0; c < n; ++c) {
      const CameraModel& m = *rig_->cameras[c].model;
      for (int tries = 0; owned[c] < per_camera_ && tries < 20 * per_camera_; ++tries) {
        const Eigen::Vector2d uv(unit(rng_) * (m.width() - 1), unit(rng_) * (m.height() - 1));
        Eigen::Vector3d ray;
        if (!m.Unproject(uv, &ray) || ray.z() < std::cos(70 * M_PI / 180)) continue;
        Hit hit;
        if (!scene_->Intersect(T_world_cam[c].translation(), T_world_cam[c].rotation() * ray, &hit)) continue;
        Point p{next_id_++, c, 0, hit.point};
        if (!ObservePoint(p, T_world_cam, &out)) continue;  // Grazing or at the image edge.
        p.age = 1;
        points_.push_back(p);
        ++owned[c];
      }
    }
    return out;
  }

 private:
  struct Point {
    uint32_t id;
    int owner;
    int age;
    Eigen::Vector3d world;
  };
  // Appends p's observations in every camera that sees it, its owner's first; false, appending
  // nothing, where its owner does not see it.
  bool ObservePoint(const Point& p, const std::vector<SE3>& T_world_cam, std::vector<formats::TrackPoint>* out) const {
    const int n = rig_->num_cameras();
    for (int j = 0; j < n; ++j) {
      const int c = (p.owner + j) % n;
      formats::TrackPoint t;
      if (!See(c, T_world_cam[c], p.world, &t)) {
        if (j == 0) return false;
        continue;
      }
      t.id = p.id;
      t.age = static_cast<uint16_t>(std::min(p.age, 65535));
      out->push_back(t);
    }
    return true;
  }
  bool See(int c, const SE3& T_world_cam, const Eigen::Vector3d& world, formats::TrackPoint* t) const {
    const CameraModel& m = *rig_->cameras[c].model;
    const Eigen::Vector3d pc = T_world_cam.Inverse() * world;
    Eigen::Vector2d uv;
    if (!m.Project(pc, &uv) || !m.InImage(uv)) return false;
    const double d = pc.norm();
    Hit hit;
    const Eigen::Vector3d dir = (world - T_world_cam.translation()) / d;
    if (scene_->Intersect(T_world_cam.translation(), dir, &hit) && hit.distance < d - 1e-3 - 1e-4 * d) return false;  // Occluded.
    t->bearing = (pc / d).cast<float>();
    t->uv = uv.cast<float>();
    t->camera = static_cast<uint16_t>(c);
    return true;
  }
  const Scene* scene_;
  const Rig* rig_;
  int per_camera_;
  std::mt19937_64 rng_;
  uint32_t next_id_ = 1;
  std::vector<Point> points_;
};

// One simulated flight being written: the sensors' streams in time order, each from its own
// step, drawing noise from one generator in the order the flight's samples come (so that a seed
// gives one flight).
class FlightWriter {
 public:
  FlightWriter(const SimOptions& o, const Rig& rig, const Scene& scene, const Trajectory& traj, formats::LogWriter* writer)
      : o_(o), rig_(rig), scene_(scene), traj_(traj), writer_(writer), rng_(o.seed * 0x5DEECE66Dull + 11) {
    threads_ = o.threads > 0 ? o.threads : std::max(1u, std::thread::hardware_concurrency());
    renderers_.reserve(rig.num_cameras());
    for (const RigCamera& c : rig.cameras) renderers_.emplace_back(&scene, c.model.get(), o.supersampling, o.vignetting);
    if (o.oracle_tracks > 0) oracle_.emplace(&scene, &rig, o.oracle_tracks, o.seed);
    const ImuNoise& n = *rig.imu;
    dt_imu_ = 1.0 / rig.imu->update_rate_hz;
    sa_ = o.imu_noise ? n.accelerometer_noise_density / std::sqrt(dt_imu_) : 0.0;
    sg_ = o.imu_noise ? n.gyroscope_noise_density / std::sqrt(dt_imu_) : 0.0;
    wa_ = o.imu_noise ? n.accelerometer_random_walk * std::sqrt(dt_imu_) : 0.0;
    wg_ = o.imu_noise ? n.gyroscope_random_walk * std::sqrt(dt_imu_) : 0.0;
    // Drawn only when asked for, so that flights without them keep their noise sequence.
    if (o.accel_turn_on_bias > 0) ba_ = o.accel_turn_on_bias * Randn3();
    if (o.gyro_turn_on_bias > 0) bg_ = o.gyro_turn_on_bias * Randn3();
    summary_.duration_s = traj.duration();
    summary_.length_m = traj.Length();
    summary_.accel_bias0 = ba_;
    summary_.gyro_bias0 = bg_;
  }

  // Every stream over the trajectory: before each IMU sample the frame sets, mocap poses and
  // LiDAR scans due by its time.
  Status Run() {
    const double T = traj_.duration(), imu_rate = rig_.imu->update_rate_hz;
    const int64_t n_imu = static_cast<int64_t>(std::floor(T * imu_rate)) + 1;
    const int64_t n_cam = static_cast<int64_t>(std::floor(T * o_.camera_rate_hz)) + 1;
    const int64_t n_mocap = static_cast<int64_t>(std::floor(T * o_.mocap_rate_hz)) + 1;
    const int64_t n_lidar = o_.lidar.enabled ? static_cast<int64_t>(std::floor(T * o_.lidar.rate_hz)) + 1 : 0;
    int64_t ic = 0, im = 0, il = 0;
    for (int64_t ii = 0; ii < n_imu; ++ii) {
      const double t = ii * dt_imu_;
      for (; ic < n_cam && ic / o_.camera_rate_hz <= t; ++ic) OMNI_RETURN_IF_ERROR(WriteFrameSet(ic / o_.camera_rate_hz));
      for (; im < n_mocap && im / o_.mocap_rate_hz <= t; ++im) OMNI_RETURN_IF_ERROR(WriteMocap(im / o_.mocap_rate_hz));
      for (; o_.lidar.enabled && il < n_lidar && il / o_.lidar.rate_hz <= t; ++il) OMNI_RETURN_IF_ERROR(WriteLidar(il, il / o_.lidar.rate_hz));
      OMNI_RETURN_IF_ERROR(WriteImu(t));
    }
    summary_.render_seconds = render_s_;
    return Status::Ok();
  }

  const SimSummary& summary() const { return summary_; }
  const std::vector<formats::StampedPose>& ground_truth() const { return gt_; }

 private:
  static int64_t Stamp(double t) { return kT0Ns + static_cast<int64_t>(std::llround(t * 1e9)); }
  Eigen::Vector3d Randn3() { return Eigen::Vector3d(normal_(rng_), normal_(rng_), normal_(rng_)); }

  Status WriteFrameSet(double tc) {
    formats::FrameSet set;
    set.t_ns = Stamp(tc);
    const double gain = 1.0 + o_.exposure_variation * std::sin(2 * M_PI * tc / 17.0);
    const auto start = std::chrono::steady_clock::now();
    for (int c = 0; c < rig_.num_cameras(); ++c) set.images.push_back(RenderImage(c, tc, gain));
    render_s_ += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    OMNI_RETURN_IF_ERROR(writer_->WriteFrameSet(set));
    if (oracle_) {
      const std::vector<formats::TrackPoint> seen = oracle_->Observe(traj_.Pose(std::clamp(tc + o_.cam_imu_time_offset_s, 0.0, traj_.duration())));
      OMNI_RETURN_IF_ERROR(writer_->WritePointCloud2(formats::kSimTracksTopic, set.t_ns, formats::EncodeTracks(set.t_ns, seen)));
    }
    ++summary_.frame_sets;
    return Status::Ok();
  }

  // Camera c's image at tc; with an exposure, motion blur: the average of renders spread over it,
  // centred on the stamp; then the image noise.
  formats::CameraImage RenderImage(int c, double tc, double gain) {
    const CameraModel& m = *rig_.cameras[c].model;
    formats::CameraImage img;
    img.width = m.width();
    img.height = m.height();
    img.step = static_cast<uint32_t>(m.width());
    img.data.resize(static_cast<size_t>(m.width()) * m.height());
    const int samples = o_.exposure_s > 0 ? o_.blur_samples : 1;
    std::vector<uint16_t> acc(samples > 1 ? img.data.size() : 0, 0);
    for (int j = 0; j < samples; ++j) {
      const double dt = samples > 1 ? o_.exposure_s * (static_cast<double>(j) / (samples - 1) - 0.5) : 0.0;
      const SE3 T_world_body = traj_.Pose(std::clamp(tc + o_.cam_imu_time_offset_s + dt, 0.0, traj_.duration()));
      renderers_[c].Render(T_world_body * rig_.cameras[c].T_cam_imu->Inverse(), img.data.data(), gain, threads_);
      for (size_t q = 0; q < acc.size(); ++q) acc[q] = static_cast<uint16_t>(acc[q] + img.data[q]);
    }
    if (samples > 1) {
      for (size_t q = 0; q < acc.size(); ++q) img.data[q] = static_cast<uint8_t>((acc[q] + samples / 2) / samples);
    }
    if (o_.image_noise_sigma > 0) {
      for (uint8_t& px : img.data) px = static_cast<uint8_t>(std::clamp(std::lround(px + o_.image_noise_sigma * normal_(rng_)), 0l, 255l));
    }
    return img;
  }

  Status WriteMocap(double tm) {
    SE3 marker = traj_.Pose(tm) * o_.T_body_marker;
    if (o_.mocap_noise_m > 0 || o_.mocap_noise_rad > 0) {
      marker = SE3(marker.so3() * ExpSO3(o_.mocap_noise_rad * Randn3()), marker.translation() + o_.mocap_noise_m * Randn3());
    }
    OMNI_RETURN_IF_ERROR(writer_->WritePose(formats::kMocapTopic, Stamp(tm), marker));
    ++summary_.mocap_poses;
    return Status::Ok();
  }

  Status WriteLidar(int64_t index, double tl) {
    const std::vector<Eigen::Vector3f> pts = LidarScan(scene_, traj_.Pose(tl) * o_.lidar.T_body_lidar, o_.lidar, index, o_.seed);
    OMNI_RETURN_IF_ERROR(writer_->WritePointCloud("/lidar/points", Stamp(tl), pts, {}, "", "lidar"));
    ++summary_.lidar_scans;
    return Status::Ok();
  }

  // The IMU sample at t: the true motion plus the biases and white noise; the biases then walk.
  Status WriteImu(double t) {
    const KinematicState k = traj_.State(t);
    formats::ImuSample s;
    s.t_ns = Stamp(t);
    s.gyro = k.omega_body + bg_ + sg_ * Randn3();
    s.accel = k.q_world_body.conjugate() * (k.a_world - kGravity) + ba_ + sa_ * Randn3();
    bg_ += wg_ * Randn3();
    ba_ += wa_ * Randn3();
    OMNI_RETURN_IF_ERROR(writer_->WriteImu(s));
    gt_.push_back({s.t_ns, k.T_world_body()});
    ++summary_.imu_samples;
    return Status::Ok();
  }

  static constexpr int64_t kT0Ns = 1'000'000'000;  // Stamps start at 1 s.
  const SimOptions& o_;
  const Rig& rig_;
  const Scene& scene_;
  const Trajectory& traj_;
  formats::LogWriter* writer_;
  int threads_ = 1;
  std::vector<Renderer> renderers_;
  std::optional<OracleTracks> oracle_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
  double dt_imu_ = 0, sa_ = 0, sg_ = 0, wa_ = 0, wg_ = 0;
  Eigen::Vector3d ba_ = Eigen::Vector3d::Zero(), bg_ = Eigen::Vector3d::Zero();
  SimSummary summary_;
  std::vector<formats::StampedPose> gt_;
  double render_s_ = 0;
};

}  // namespace

Result<SimSummary> Simulate(const Rig& rig_in, const SimOptions& o, const std::string& out_log, const std::string& gt_tum, const std::string& gt_cloud) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  if (rig_in.num_cameras() == 0 || !rig_in.HasImuExtrinsics()) {
    return InvalidArgumentError("the rig needs cameras with T_cam_imu");
  }
  if (!rig_in.imu) return InvalidArgumentError("the rig needs an IMU noise model (--imu)");
  OMNI_ASSIGN_OR_RETURN(Rig rig, RenderedRig(rig_in, o.width, o.height));
  SceneOptions so = o.scene;
  so.seed = o.seed;
  OMNI_ASSIGN_OR_RETURN(const Scene scene, Scene::Create(so));
  TrajectoryOptions to = Trajectory::WithDefaults(o.trajectory);
  to.seed = o.seed;
  OMNI_ASSIGN_OR_RETURN(const Trajectory traj, Trajectory::Create(to));
  const double imu_rate = o.imu_rate_hz > 0 ? o.imu_rate_hz : rig.imu->update_rate_hz;
  if (!(imu_rate > 0)) return InvalidArgumentError("IMU rate unknown: pass imu_rate_hz");
  rig.imu->update_rate_hz = imu_rate;
  for (RigCamera& c : rig.cameras) c.timeshift_cam_imu_s = o.cam_imu_time_offset_s;

  formats::LogWriterOptions lo;
  lo.mcap.compression = o.compression;
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<formats::LogWriter> writer, formats::LogWriter::Create(out_log, rig, lo));
  if (o.lidar.enabled) OMNI_RETURN_IF_ERROR(writer->AddStaticTransform("imu", "lidar", o.lidar.T_body_lidar));
  FlightWriter flight(o, rig, scene, traj, writer.get());
  OMNI_RETURN_IF_ERROR(flight.Run());
  const SimSummary& summary = flight.summary();
  const double T = traj.duration();
  OMNI_RETURN_IF_ERROR(
      writer->WriteMetadata("sim", {{"scenario", ToString(to.scenario)},
                                    {"yaw", ToString(to.yaw)},
                                    {"seed", std::to_string(o.seed)},
                                    {"duration_s", fmt::format("{}", T)},
                                    {"length_m", fmt::format("{:.3f}", summary.length_m)},
                                    {"dark_wall", so.dark_wall ? "true" : "false"},
                                    {"exposure_s", fmt::format("{}", o.exposure_s)},
                                    {"lidar", o.lidar.enabled ? "/lidar/points" : ""},
                                    {"oracle_tracks", o.oracle_tracks ? formats::kSimTracksTopic : ""},
                                    {"board", so.board ? o.board_description : ""},
                                    {"T_world_board", so.board ? fmt::format("{}", fmt::join(so.board->T_world_board.Matrix().reshaped().eval(), " ")) : ""},
                                    {"T_body_lidar", fmt::format("{}", fmt::join(o.lidar.T_body_lidar.Matrix().reshaped().eval(), " "))}}));
  OMNI_RETURN_IF_ERROR(writer->Close());
  if (!gt_tum.empty()) OMNI_RETURN_IF_ERROR(formats::WriteTumTrajectory(gt_tum, flight.ground_truth()));
  if (!gt_cloud.empty()) OMNI_RETURN_IF_ERROR(formats::WritePointCloud(gt_cloud, scene.SurfaceCloud(0.02)));
  return summary;
}

}  // namespace omni::sim
