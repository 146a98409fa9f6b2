#pragma once
// The rig description: cameras (model, extrinsics, time shift) and the IMU noise model, loaded
// from and saved to Kalibr's camchain / camchain-imucam YAML and IMU YAML, and loaded from Basalt
// calibration JSON, camodocal camera YAML and EuRoC/ASL sensor.yaml files.
//
// Frames: T_cam_imu maps IMU-frame points into the camera frame (Kalibr's definition);
// T_cn_cnm1 maps points of camera n-1 into camera n.

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "omni/core/camera.h"
#include "omni/core/se3.h"
#include "omni/core/status.h"

namespace omni {

// Kalibr's IMU noise model (continuous time).
struct ImuNoise {
  double accelerometer_noise_density = 0.0;  // m / s^2 / sqrt(Hz), white noise.
  double accelerometer_random_walk = 0.0;    // m / s^3 / sqrt(Hz), bias diffusion.
  double gyroscope_noise_density = 0.0;      // rad / s / sqrt(Hz), white noise.
  double gyroscope_random_walk = 0.0;        // rad / s^2 / sqrt(Hz), bias diffusion.
  double update_rate_hz = 0.0;               // Nominal sample rate; 0 = unknown (imu_utils files).
  std::string rostopic;                      // Topic in the source bag ("" if unknown).

  // All densities >= 0 and finite, rate >= 0.
  Status Validate() const;
};

struct RigCamera {
  std::string name;                          // Key in the file: "cam0", ...
  std::shared_ptr<const CameraModel> model;  // Never null in a loaded rig.
  std::optional<SE3> T_cam_imu;              // Camera from IMU, when the file has it.
  std::optional<SE3> T_cn_cnm1;              // This camera from the previous one, when given.
  double timeshift_cam_imu_s = 0.0;          // t_imu = t_cam + timeshift (Kalibr), seconds.
  std::string rostopic;
  std::vector<int> overlaps;  // Kalibr cam_overlaps (indices of other cameras).
};

struct Rig {
  std::vector<RigCamera> cameras;
  std::optional<ImuNoise> imu;

  int num_cameras() const { return static_cast<int>(cameras.size()); }
  // True when every camera has T_cam_imu.
  bool HasImuExtrinsics() const;
  // T_ci_cj from the IMU extrinsics when every camera has them, else from the T_cn_cnm1 chain.
  // Fails (naming the camera) when neither is available.
  Result<SE3> T_ci_cj(int i, int j) const;
  // Where a camera has both T_cam_imu and T_cn_cnm1, how far the chain disagrees with the IMU
  // extrinsics: one line per camera ("cam2: T_cn_cnm1 differs from T_cam_imu by 2.89 cm, 0.52
  // deg"). Empty when there is nothing to compare.
  std::vector<std::string> ExtrinsicsConsistency() const;
  // The lines of ExtrinsicsConsistency beyond a tolerance: the default (5 cm, 5 deg) passes
  // Kalibr's own chains, which differ from its IMU extrinsics by a few centimetres, and catches a
  // swapped, stale or hand-edited block (tens of degrees).
  static constexpr double kChainToleranceM = 0.05, kChainToleranceDeg = 5.0;
  std::vector<std::string> ExtrinsicsContradictions(double max_m = kChainToleranceM, double max_deg = kChainToleranceDeg) const;
  // Share of camera i's image (sampled on a grid, rays at infinity) that falls inside camera j's
  // image: the angular overlap of two fields of view, in [0, 1].
  Result<double> OverlapFraction(int i, int j, int grid_step_px = 8) const;
};

// Kalibr camchain(-imucam) YAML. Unknown per-camera keys are logged and ignored (other tools add
// their own); malformed known keys are errors naming the file, camera and key.
Result<Rig> LoadKalibrCamchain(const std::string& path);

// What a command does with a rig whose T_cn_cnm1 contradicts its T_cam_imu (the commands use
// T_cam_imu): a warning per camera naming `source`, or with `strict` an error.
Status CheckRigExtrinsics(const Rig& rig, const std::string& source, bool strict);
// The same for YAML text in memory (a log's attachment); `name` stands for the file in messages.
Result<Rig> ParseKalibrCamchain(const std::string& text, const std::string& name);
// Serializes with full double precision; cameras without extrinsics omit T_cam_imu.
std::string ToKalibrCamchainYaml(const Rig& rig);
Status SaveKalibrCamchain(const Rig& rig, const std::string& path);

// Kalibr IMU YAML: top-level keys (imu.yaml) or an imu0 map (imu chain files).
Result<ImuNoise> LoadKalibrImu(const std::string& path);
Result<ImuNoise> ParseKalibrImu(const std::string& text, const std::string& name);
std::string ToKalibrImuYaml(const ImuNoise& imu);
Status SaveKalibrImu(const ImuNoise& imu, const std::string& path);

// Basalt calibration JSON (value0.T_imu_cam, intrinsics ds / eucm / kb4 / pinhole, resolution,
// IMU noise std and update rate).
Result<Rig> LoadBasaltCalib(const std::string& path);

// camodocal camera YAML (model_type MEI, PINHOLE or KANNALA_BRANDT): one camera, no extrinsics.
Result<Rig> LoadCamodocalCamera(const std::string& path);

// EuRoC/ASL sensor.yaml of a camera (T_BS, intrinsics, distortion) or of an IMU (noise figures).
Result<Rig> LoadEurocSensor(const std::string& path);

// imu_utils Allan-variance result (type: IMU, Gyr/Acc avg-axis gyr_n, gyr_w, acc_n, acc_w).
// It carries no sample rate: update_rate_hz is 0.
Result<ImuNoise> LoadImuUtilsAllan(const std::string& path);

// VINS-Fusion config: num_of_cam, camN_calib (camodocal files, relative to the config), body_T_camN
// (OpenCV matrices, IMU from camera). Its IMU figures are estimator tuning and are not loaded.
Result<Rig> LoadVinsFusionConfig(const std::string& path);

// A selection of the rig's cameras (--cameras 0,1): every index in the rig, none twice. The error
// lists the rig's cameras ("the rig has 4 cameras: 0 cam0, 1 cam1, ...").
Status CheckCameraSelection(const Rig& rig, const std::vector<int>& cameras);
// "4 cameras: 0 (cam0), 1 (cam1), 2 (cam2), 3 (cam3)".
std::string ListRigCameras(const Rig& rig);

// Recognises the format of `path` from its content and loads it: Kalibr camchain, Kalibr IMU,
// Basalt JSON, camodocal, EuRoC sensor.yaml, VINS-Fusion config or imu_utils. An IMU-only file gives a rig without cameras.
Result<Rig> LoadCalibration(const std::string& path);

// Loads a camchain and, when imu_path is non-empty, its Kalibr IMU file. A relative path that is
// not a file in the working folder names a shipped one (ResolveDataFile: "hw/omninxt/imu.yaml").
Result<Rig> LoadRig(const std::string& camchain_path, const std::string& imu_path);

}  // namespace omni

namespace omni {
// A readable multi-line summary: per camera its model, resolution and parameters, extrinsics
// (position of the camera in the IMU frame and its optical axis), then the baselines and angular
// field-of-view overlaps between cameras, and the IMU noise figures.
std::string DescribeRig(const Rig& rig);
}  // namespace omni
