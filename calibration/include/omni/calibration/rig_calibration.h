#pragma once
// The whole calibration of a rig from one recording of a target, in resumable stages, each
// leaving its result in the output folder:
//   detect      detections.json    the target's corners in every camera image (the slow stage)
//   intrinsics  intrinsics.json    per camera: model, rms, used and dropped views; with
//               detections_refined.json: the corners refined again in undistorted views through
//               the first intrinsics (TartanCalib's idea), then the intrinsics again from them;
//               the corners far off the final intrinsics left out (also without the refinement:
//               the later stages read this file)
//   extrinsics  extrinsics.json, camchain.yaml   the joint adjustment: cameras in camera 0's frame
//   imu         imu.json, camchain-imucam.yaml   cameras to IMU, time offset (with an IMU file)
// A stage runs when its file is missing, when what it was made from (the earlier stage's result
// and this stage's options) changed, or from `from` on; otherwise it is read back. A stage that
// fails leaves the earlier stages' files in place.

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "omni/calibration/detections.h"
#include "omni/calibration/extrinsics.h"
#include "omni/calibration/imu_calibration.h"
#include "omni/calibration/intrinsics.h"
#include "omni/calibration/target.h"
#include "omni/core/rig.h"
#include "omni/core/status.h"

namespace omni::calibration {

enum class CalibStage { kDetect, kIntrinsics, kExtrinsics, kImu };
const char* ToString(CalibStage stage);
Result<CalibStage> CalibStageFromString(const std::string& name);

struct RigCalibrationOptions {
  DetectOptions detect;
  // One model for every camera, or one per camera (in the order of detect.cameras or the log's).
  std::vector<CameraModelType> models = {CameraModelType::kMeiRadtan};
  IntrinsicsOptions intrinsics;    // Its model is set per camera from `models`.
  bool refine_undistorted = true;  // The second intrinsics pass on corners refined in undistorted views.
  ExtrinsicsOptions extrinsics;
  std::string imu_file;  // Kalibr IMU noise YAML: runs the imu stage (the log must have IMU).
  ImuCalibrationOptions imu;
  std::optional<CalibStage> from;  // Rerun this stage and the later ones.
  // Progress of the current stage: its name, the work done and the total (any unit).
  std::function<void(const std::string& stage, int64_t done, int64_t total)> progress;
  Status Validate() const;
};

struct RigCalibrationSummary {
  std::vector<std::string> ran, reused;  // Stage names.
  Rig rig;                               // The result (T_cam_imu after the imu stage).
  std::string report;                    // Multi-line text: per stage what it found.
};

Result<RigCalibrationSummary> CalibrateRig(const std::string& log, const CalibrationTarget& target, const std::string& out_dir,
                                           const RigCalibrationOptions& options);

}  // namespace omni::calibration
