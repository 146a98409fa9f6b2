#pragma once
// A calibration target as vector art, true to scale, to print (`omni calib target`), as Kalibr's
// kalibr_create_target_pdf does: every black square of the target in its own frame (metres), and
// the same as an SVG or a one-page PDF whose page is the target plus a white margin and a caption
// line (what it is, "print at 100%", the size one tag edge must measure).
#include <string>
#include <vector>

#include "omni/calibration/target.h"
#include "omni/core/status.h"

namespace omni::calibration {

// The target's ink as rectangles (LayOutTarget's): per tag its black cells, runs of a row merged;
// then the solid squares.
Result<std::vector<TargetRect>> TargetRectangles(const CalibrationTarget& target);

// The printed page: [x0, x1] x [y0, y1] of the target frame (the ink's bounds plus margin_m, and
// room for the caption below).
struct TargetPage {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  std::string caption;
};
Result<TargetPage> TargetPageOf(const CalibrationTarget& target, double margin_m);

// The page as SVG (width and height in millimetres, the viewBox in millimetres too) or PDF
// (1.4, one page, sized in points: 72 per inch), the ink as filled rectangles.
Result<std::string> TargetSvg(const CalibrationTarget& target, double margin_m = 0.02);
Result<std::string> TargetPdf(const CalibrationTarget& target, double margin_m = 0.02);

}  // namespace omni::calibration
