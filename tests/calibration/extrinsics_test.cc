#include "omni/calibration/extrinsics.h"

#include <gtest/gtest.h>

#include <random>

#include "omni/calibration/intrinsics.h"
#include "omni/sim/simulator.h"
#include "omni/sim/trajectory.h"
#include "projected_recording.h"
#include "reference_rig.h"

namespace omni::calibration {
namespace {

TEST(Extrinsics, FourFisheyesFromOneTargetRecording) {
  const Rig full = testing::ReferenceRig();
  Result<Rig> rig = sim::RenderedRig(full, 640, 400);
  ASSERT_TRUE(rig.ok());
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  const RecordingDetections det = testing::ProjectedRecording(*rig, t, 40.0, 0.1, 21);
  std::vector<std::unique_ptr<CameraModel>> models;
  std::vector<const CameraModel*> ptrs;
  for (size_t e = 0; e < det.cameras.size(); ++e) {
    CameraViews v;
    v.width = det.widths[e];
    v.height = det.heights[e];
    v.t_ns = det.t_ns;
    v.views = det.views[e];
    Result<IntrinsicsResult> r = CalibrateIntrinsics(t, v);
    ASSERT_TRUE(r.ok()) << "cam" << e << ": " << r.status().ToString();
    std::cout << "cam" << e << " intrinsics: " << r->BriefReport() << " " << r->iterations << " iterations, initial focal " << r->initial_focal_px << "\n";
    models.push_back(std::move(r->model));
    ptrs.push_back(models.back().get());
  }
  Result<ExtrinsicsResult> x = CalibrateExtrinsics(t, det, ptrs);
  ASSERT_TRUE(x.ok()) << x.status().ToString();
  std::cout << x->BriefReport();
  const testing::TrueCameras truth = testing::TrueCamerasOf(*rig);
  for (size_t e = 1; e < det.cameras.size(); ++e) {
    const SE3 err = truth.T_cam_cam0[e].Inverse() * x->T_cam_cam0[e];
    const double dt_mm = 1e3 * err.translation().norm();
    const double dr_deg = testing::RotationDeg(err);
    std::cout << "cam" << e << ": " << dt_mm << " mm, " << dr_deg << " deg from the truth\n";
    EXPECT_LT(dt_mm, 1.0);
    EXPECT_LT(dr_deg, 0.05);
    double rms = 0;
    MaxProjectionDifference(*rig->cameras[e].model, *x->models[e], 8, &rms, nullptr, 100 * M_PI / 180);
    EXPECT_LT(rms, 0.1) << "cam" << e;
  }
  EXPECT_LT(x->rms_px, 0.16);
}

TEST(Extrinsics, ACameraThatNeverSharesTheTargetIsNamed) {
  const Rig full = testing::ReferenceRig();
  Result<Rig> rig = sim::RenderedRig(full, 640, 400);
  ASSERT_TRUE(rig.ok());
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  RecordingDetections det = testing::ProjectedRecording(*rig, t, 12.0, 0.1, 3);
  // cam2 sees the target only while no other camera does.
  for (size_t f = 0; f < det.t_ns.size(); ++f) {
    bool other = false;
    for (size_t e : {0u, 1u, 3u}) other = other || !det.views[e][f].empty();
    if (other) det.views[2][f] = TargetObservation();
  }
  std::vector<const CameraModel*> models;
  for (const RigCamera& c : rig->cameras) models.push_back(c.model.get());
  Result<ExtrinsicsResult> x = CalibrateExtrinsics(t, det, models);
  ASSERT_FALSE(x.ok());
  EXPECT_NE(x.status().message().find("cam2 never shares the target"), std::string::npos) << x.status().message();
}

}  // namespace
}  // namespace omni::calibration
