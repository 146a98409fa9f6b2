#pragma once
// The calibration report: one self-contained HTML page (inline SVG, no scripts) from a calibration
// output folder: per camera the target's coverage of the image (a heatmap of detected corners),
// the reprojection residuals (scatter) and each view's error over time, the dropped views and why;
// the cameras' placement and the links between them; the camera-IMU result; and the virtual
// stereo pairs' baselines from the result beside those of the recording's own calibration.

#include <string>

#include "omni/calibration/target.h"
#include "omni/core/status.h"

namespace omni::calibration {

struct ReportSummary {
  std::string html_path;
  std::string text;  // The figures of the page, as lines.
};

// Reads `dir` (detections.json and whichever stage files exist, target.yaml) and writes
// dir/report.html. A folder with detections only gives the coverage pictures.
Result<ReportSummary> WriteCalibrationReport(const std::string& dir);

}  // namespace omni::calibration
