#include "omni/calibration/extrinsics.h"

#include <gtest/gtest.h>

#include <random>

#include "omni/calibration/intrinsics.h"
#include "omni/sim/simulator.h"
#include "omni/sim/trajectory.h"
#include "reference_rig.h"

namespace omni::calibration {
namespace {

// Detections of the calibration scenario's motion, projected (no rendering): every camera's view of
// the target in every frame set, with Gaussian corner noise.
RecordingDetections ProjectedRecording(const Rig& rig, const CalibrationTarget& t, double duration_s, double sigma, uint64_t seed) {
  sim::TrajectoryOptions to;
  to.scenario = sim::Scenario::kCalibration;
  to.duration_s = duration_s;
  Result<sim::Trajectory> traj = sim::Trajectory::Create(to);
  EXPECT_TRUE(traj.ok());
  const SE3 T_world_target = sim::CalibrationBoardPose(to, 0.87 * t.Extent().maxCoeff()) * SE3(Eigen::Quaterniond::Identity(), -t.Center());
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> n(0, sigma);
  RecordingDetections d;
  for (int c = 0; c < rig.num_cameras(); ++c) {
    d.cameras.push_back(c);
    d.widths.push_back(rig.cameras[c].model->width());
    d.heights.push_back(rig.cameras[c].model->height());
  }
  d.views.resize(rig.num_cameras());
  for (double time = 0; time < duration_s; time += 0.05) {
    d.t_ns.push_back(static_cast<int64_t>(std::llround(time * 1e9)));
    const SE3 T_world_imu = traj->Pose(time);
    for (int c = 0; c < rig.num_cameras(); ++c) {
      const CameraModel& m = *rig.cameras[c].model;
      const SE3 T_cam_target = *rig.cameras[c].T_cam_imu * T_world_imu.Inverse() * T_world_target;
      TargetObservation o;
      for (int id = 0; id < t.NumPoints(); ++id) {
        const Eigen::Vector3d p = T_cam_target * t.Point(id);
        // Seen from the front only (the target's z towards the camera).
        const Eigen::Vector3d normal = T_cam_target.rotation().col(2);
        Eigen::Vector2d uv;
        if (normal.dot(-p) <= 0.2 * p.norm() || !m.Project(p, &uv) || !m.InImage(uv, 5)) continue;
        o.ids.push_back(id);
        o.corners.push_back(uv + Eigen::Vector2d(n(rng), n(rng)));
      }
      if (o.ids.size() < 16) o = TargetObservation();
      o.tags = static_cast<int>(o.ids.size() / 4);
      d.views[c].push_back(o);
    }
  }
  return d;
}

TEST(Extrinsics, FourFisheyesFromOneTargetRecording) {
  const Rig full = testing::ReferenceRig();
  Result<Rig> rig = sim::RenderedRig(full, 640, 400);
  ASSERT_TRUE(rig.ok());
  const CalibrationTarget t = CalibrationTarget::KalibrAprilGrid6x6();
  const RecordingDetections det = ProjectedRecording(*rig, t, 40.0, 0.1, 21);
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
  const SE3 T_c0_imu = *rig->cameras[0].T_cam_imu;
  for (size_t e = 1; e < det.cameras.size(); ++e) {
    const SE3 truth = *rig->cameras[e].T_cam_imu * T_c0_imu.Inverse();
    const SE3 err = truth.Inverse() * x->T_cam_cam0[e];
    const double dt_mm = 1e3 * err.translation().norm();
    const double dr_deg = 2 * std::asin(std::min(1.0, err.so3().vec().norm())) * 180 / M_PI;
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
  RecordingDetections det = ProjectedRecording(*rig, t, 12.0, 0.1, 3);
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
