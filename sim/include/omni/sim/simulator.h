#pragma once
// Synthetic flights of a rig: four fisheye cameras rendered by ray casting through their camera
// models (the same trigger stamp for all), a 500 Hz IMU with Kalibr-model noise and bias random
// walks, motion capture at 100 Hz, and the ground truth (TUM trajectory of the IMU, dense surface
// cloud of the scene), written as an ordinary OmniKit log.

#include <cstdint>
#include <string>
#include <vector>

#include "omni/core/rig.h"
#include "omni/formats/compression.h"
#include "omni/formats/log.h"
#include "omni/sim/scene.h"
#include "omni/sim/trajectory.h"

namespace omni::sim {

// A Livox Mid-360-like scanner: 360 deg around, -7..52 deg elevation, a non-repetitive pattern
// (low-discrepancy azimuth/elevation sequences that never repeat), range noise along the beam.
struct LidarOptions {
  bool enabled = false;
  double rate_hz = 10.0;
  int points_per_scan = 20000;
  double range_noise_m = 0.02;  // Std along the beam.
  double min_range_m = 0.1, max_range_m = 40.0;
  double fov_down_deg = -7.0, fov_up_deg = 52.0;
  SE3 T_body_lidar = SE3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0, 0, 0.1));
};

struct SimOptions {
  TrajectoryOptions trajectory;
  SceneOptions scene;
  int width = 0, height = 0;  // Rendered resolution (0: the rig's own); intrinsics scaled.
  double camera_rate_hz = 20.0;
  double imu_rate_hz = 0.0;  // 0: the rig's IMU file rate (500 Hz for hw/omninxt).
  double mocap_rate_hz = 100.0;
  bool imu_noise = true;  // White noise and bias random walks from the IMU file.
  // Turn-on biases: each axis of the accelerometer's (m/s^2) and the gyro's (rad/s) starting bias
  // drawn from N(0, this^2) (0: the biases start at zero). A real MEMS IMU starts every flight with
  // some (a flight controller's calibrated accelerometer: ~0.01-0.05 m/s^2 left); the random walks
  // (imu_noise) go on from there.
  double accel_turn_on_bias = 0.0;
  double gyro_turn_on_bias = 0.0;
  double cam_imu_time_offset_s = 0.0;  // Images show the scene at stamp + offset (Kalibr timeshift).
  double image_noise_sigma = 2.0;      // Grey levels (0 to disable).
  bool vignetting = true;              // cos^4-like fall-off towards the image border.
  double exposure_variation = 0.1;     // Slow gain change, +- this fraction (0..1).
  double mocap_noise_m = 0.0;          // Position noise of the motion capture (std, m).
  double mocap_noise_rad = 0.0;
  SE3 T_body_marker;        // Motion-capture marker in the body frame.
  int supersampling = 1;    // Rays per pixel side (1: one ray, band-limited texture).
  double exposure_s = 0.0;  // Motion blur: renders averaged over the exposure (0: off).
  int blur_samples = 4;     // Renders per image when motion blur is on.
  LidarOptions lidar;       // Scans on /lidar/points (sensor frame "lidar").
  // Exact observations of this many scene points per camera on /sim/tracks, one message per frame
  // set (formats/feature_tracks.h; 0: none): the oracle omni vio --oracle-tracks uses in place of
  // its tracker.
  int oracle_tracks = 0;
  uint64_t seed = 1;              // Noise; the scene and random trajectory use it too.
  std::string board_description;  // What scene.board shows, for the log's metadata.
  // As the recorder writes a flight (recorder::RecordingLogOptions): lz4, which costs a reader
  // about a memcpy; zstd saves ~8% on these images (their noise leaves it little to find) for ten
  // instructions a byte when read, 9% of one-core omni vio.
  formats::Compression compression = formats::Compression::kLz4;
  int threads = 0;  // Render threads (0: hardware concurrency).
  Status Validate() const;
};

struct SimSummary {
  uint64_t frame_sets = 0, imu_samples = 0, mocap_poses = 0, lidar_scans = 0;
  Eigen::Vector3d accel_bias0 = Eigen::Vector3d::Zero(), gyro_bias0 = Eigen::Vector3d::Zero();  // The IMU's biases at the start.
  double duration_s = 0, length_m = 0;
  double render_seconds = 0;  // Wall time spent rendering.
  std::string ToText() const;
};

// One scan of the scanner at T_world_lidar: points in the lidar frame (noisy ranges); scan_index
// advances the non-repetitive pattern.
std::vector<Eigen::Vector3f> LidarScan(const Scene& scene, const SE3& T_world_lidar, const LidarOptions& options, int64_t scan_index, uint64_t seed);

// A rig's camera models at the rendered resolution (the log's calibration), with T_cn_cnm1 made
// consistent with T_cam_imu (the simulated rig is exact).
Result<Rig> RenderedRig(const Rig& rig, int width, int height);

// Renders one camera image (mono8, row-major) of the scene from T_world_cam.
class Renderer {
 public:
  // vignetting: the fisheye's fall-off towards the border (off: a flat response).
  Renderer(const Scene* scene, const CameraModel* camera, int supersampling = 1, bool vignetting = true);
  void Render(const SE3& T_world_cam, uint8_t* image, double gain, int threads) const;
  // The scene point the renderer's ray through pixel position uv hits (pixel centres at integers;
  // for tests), false where there is no ray or hit.
  bool PointAt(const SE3& T_world_cam, const Eigen::Vector2d& uv, Eigen::Vector3d* point) const;

 private:
  const Scene* scene_;
  const CameraModel* camera_;
  int ss_;
  std::vector<Eigen::Vector3f> rays_;  // Per sub-sample, camera frame; zero = invalid.
  std::vector<float> pixel_angle_;     // Angular size of a pixel (rad), per pixel.
  std::vector<float> vignette_;
};

// Simulates the whole flight and writes the log (and, when their paths are non-empty, the
// ground-truth TUM trajectory of the IMU and the scene's surface cloud).
Result<SimSummary> Simulate(const Rig& rig, const SimOptions& options, const std::string& out_log, const std::string& gt_tum = "",
                            const std::string& gt_cloud = "");

}  // namespace omni::sim
