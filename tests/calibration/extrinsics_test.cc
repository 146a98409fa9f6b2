#include "omni/calibration/extrinsics.h"

#include <gtest/gtest.h>

#include <random>

#include "omni/calibration/intrinsics.h"
#include "omni/calibration/rig_comparison.h"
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
  // Before and after the solve: the corners end at the recording's noise (0.1 px a coordinate).
  EXPECT_GE(x->before.rms, x->after.rms);
  EXPECT_NEAR(x->after.rms, 0.1 * std::sqrt(2.0), 0.05);
  EXPECT_EQ(x->after.count + x->outlier_corners, x->before.count);

  // Every 40th corner 3 px off after the intrinsics (which saw them clean): the pass after the
  // joint solve leaves them out, and the extrinsics stay where the clean ones are.
  RecordingDetections bad = det;
  int moved = 0;
  for (auto& cam : bad.views) {
    for (TargetObservation& v : cam) {
      for (size_t j = 0; j < v.corners.size(); j += 40) v.corners[j].y() -= 3.0, ++moved;
    }
  }
  Result<ExtrinsicsResult> dirty = CalibrateExtrinsics(t, bad, ptrs);
  ASSERT_TRUE(dirty.ok()) << dirty.status().ToString();
  std::cout << moved << " corners moved: " << dirty->BriefReport();
  EXPECT_GT(dirty->before.max, 2.5);
  // None of the moved ones is left in (each would be ~3 px off), and hardly a good one is left out
  // (the moved ones of views without a target pose were never in the adjustment).
  EXPECT_LT(dirty->after.max, 1.0);
  EXPECT_GT(dirty->outlier_corners, 0);
  EXPECT_LE(dirty->outlier_corners, moved + x->before.count / 1000);
  EXPECT_NEAR(dirty->after.rms, x->after.rms, 0.005);

  // Intrinsics held (omni calib run --hold-intrinsics): the models come back as they went in, the
  // extrinsics still within the bounds above.
  ExtrinsicsOptions held;
  held.refine_intrinsics = false;
  Result<ExtrinsicsResult> h = CalibrateExtrinsics(t, det, ptrs, held);
  ASSERT_TRUE(h.ok()) << h.status().ToString();
  for (size_t e = 0; e < det.cameras.size(); ++e) {
    EXPECT_EQ(h->models[e]->params(), ptrs[e]->params()) << "cam" << e;
    if (e == 0) continue;
    const SE3 err = truth.T_cam_cam0[e].Inverse() * h->T_cam_cam0[e];
    EXPECT_LT(1e3 * err.translation().norm(), 1.0) << "cam" << e;
    EXPECT_LT(testing::RotationDeg(err), 0.05) << "cam" << e;
  }
  for (size_t e = 1; e < det.cameras.size(); ++e) {
    const SE3 diff = x->T_cam_cam0[e].Inverse() * dirty->T_cam_cam0[e];
    EXPECT_LT(1e3 * diff.translation().norm(), 0.2) << "cam" << e;
    EXPECT_LT(testing::RotationDeg(diff), 0.01) << "cam" << e;
  }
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
// The detection summary says per camera how many views it had and how much of its image their
// corners covered, and what to record more of: a camera that saw the target in few frame sets, one
// whose corners stayed in the middle of its image. A camera with plenty of both gets no advice.
TEST(Detections, SummaryAdvisesWhatToRecordMoreOf) {
  RecordingDetections det;
  det.cameras = {0, 1, 2};
  det.widths = {640, 640, 640};
  det.heights = {400, 400, 400};
  for (int f = 0; f < 100; ++f) det.t_ns.push_back(1'000'000'000LL + f * 50'000'000LL);
  det.views.assign(3, std::vector<TargetObservation>(100));
  for (int f = 0; f < 100; ++f) {
    TargetObservation spread, centre;
    for (int k = 0; k < 16; ++k) {
      spread.ids.push_back(k);
      spread.corners.emplace_back(20 + 600.0 * ((f * 7 + k * 13) % 64) / 64, 10 + 380.0 * ((f * 11 + k * 5) % 64) / 64);
      centre.ids.push_back(k);
      centre.corners.emplace_back(300 + 40.0 * k / 16, 180 + 40.0 * (f % 16) / 16);
    }
    spread.tags = centre.tags = 4;
    det.views[0][f] = spread;
    det.views[2][f] = centre;
    if (f % 10 == 0) det.views[1][f] = spread;  // 10 views only.
  }
  const std::string s = det.Summary();
  EXPECT_NE(s.find("cam0: target in 100 of 100 frame sets"), std::string::npos) << s;
  EXPECT_NE(s.find("cam1: target in 10 of 100 frame sets"), std::string::npos) << s;
  EXPECT_NE(s.find("to record more of"), std::string::npos) << s;
  EXPECT_NE(s.find("cam1 saw the target in 10 frame sets only: record longer"), std::string::npos) << s;
  EXPECT_NE(s.find("cam2's corners cover"), std::string::npos) << s;
  EXPECT_EQ(s.find("cam0 saw"), std::string::npos) << s;
  EXPECT_EQ(s.find("cam0's corners"), std::string::npos) << s;
  EXPECT_NE(s.find("(5 s recorded)"), std::string::npos) << s;
}

}  // namespace omni::calibration
