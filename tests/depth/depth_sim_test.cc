// Omni-Depth against the simulator's exact geometry: depth per pixel against ray casting, and the
// accumulated cloud of a short flight against the scene's surface.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include <octomap/OcTree.h>

#include "omni/depth/batch_depth.h"
#include "omni/evaluation/cloud_metrics.h"
#include "omni/formats/ros2_messages.h"
#include "omni/formats/trajectory_io.h"
#include "test_data.h"
#include "omni/depth/depth_estimator.h"
#include "omni/sim/simulator.h"
#include "reference_rig.h"

namespace omni::depth {
namespace {

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

struct SimFrame {
  Rig rig;
  sim::Scene scene;
  SE3 T_world_body;
  formats::FrameSet fs;
};

SimFrame RenderFrame(double t) {
  Result<Rig> rig = sim::RenderedRig(testing::ReferenceRig(), 640, 360);
  EXPECT_TRUE(rig.ok());
  Result<sim::Scene> scene = sim::Scene::Create(sim::SceneOptions{});
  EXPECT_TRUE(scene.ok());
  sim::TrajectoryOptions to;
  Result<sim::Trajectory> traj = sim::Trajectory::Create(to);
  EXPECT_TRUE(traj.ok());
  SimFrame f{*rig, *scene, traj->Pose(t), {}};
  f.fs.t_ns = static_cast<int64_t>(t * 1e9);
  for (const RigCamera& c : f.rig.cameras) {
    formats::CameraImage img;
    img.width = c.model->width();
    img.height = c.model->height();
    img.step = img.width;
    img.data.resize(static_cast<size_t>(img.width) * img.height);
    sim::Renderer r(&f.scene, c.model.get());
    r.Render(f.T_world_body * c.T_cam_imu->Inverse(), img.data.data(), 1.0, 2);
    f.fs.images.push_back(img);
  }
  return f;
}

TEST(DepthSim, DepthPerPixelMatchesRayCasting) {
  const SimFrame f = RenderFrame(30.0);
  Result<std::unique_ptr<DepthEstimator>> e = DepthEstimator::Create(f.rig, DepthOptions{});
  ASSERT_TRUE(e.ok()) << e.status().ToString();
  Result<DepthFrame> frame = (*e)->Process(f.fs);
  ASSERT_TRUE(frame.ok()) << frame.status().ToString();
  for (size_t k = 0; k < frame->pairs.size(); ++k) {
    const StereoPair& p = (*e)->pairs()[k];
    const PairResult& pr = frame->pairs[k];
    const SE3 T_world_rect = f.T_world_body * p.T_body_rect;
    std::vector<std::vector<double>> err(6), signed_err(6);
    for (int v = 0; v < p.height; ++v) {
      for (int u = 0; u < p.width; ++u) {
        const float d = pr.depth.at<float>(v, u);
        if (!std::isfinite(d)) continue;
        const Eigen::Vector3d ray = p.Ray(u, v);
        sim::Hit hit;
        if (!f.scene.Intersect(T_world_rect.translation(), (T_world_rect.rotation() * ray).normalized(), &hit)) continue;
        const double est = d * ray.norm();
        const int bin = std::min(5, static_cast<int>(hit.distance));
        err[bin].push_back(std::abs(est - hit.distance) / hit.distance);
        signed_err[bin].push_back(est - hit.distance);
      }
    }
    for (int b = 0; b < 6; ++b) {
      if (err[b].empty()) continue;
      std::printf("pair %s range %d-%d m: %6zu px, median |error| %.2f%% of range, median signed %+.3f m\n", p.Name().c_str(), b, b + 1,
                  err[b].size(), 100 * Median(err[b]), Median(signed_err[b]));
      // Disparity noise of ~0.1 px at f b = 20 px m: 1-2% at 2-3 m, growing linearly with range.
      if (err[b].size() > 1000) {
        EXPECT_LT(Median(err[b]), 0.012 * (b + 1)) << p.Name() << " at " << b << " m";
        EXPECT_LT(std::abs(Median(signed_err[b])), 0.01 * (b + 1) * (b + 1)) << p.Name() << " at " << b << " m";
      }
    }
    EXPECT_GT(pr.valid_fraction, 0.5) << p.Name();
  }
  // The body-frame cloud covers the full circle around the robot: every 10 deg of azimuth.
  std::vector<int> bins(36, 0);
  for (const auto& p : frame->points_body) bins[std::min(35, static_cast<int>((std::atan2(p.y(), p.x()) + M_PI) / (2 * M_PI) * 36))]++;
  for (int b = 0; b < 36; ++b) EXPECT_GT(bins[b], 100) << "azimuth " << b * 10 - 180 << " deg";
}

TEST(DepthSim, ShortFlightCloudAgainstGroundTruth) {
  const std::string dir = testing::MakeTempDir();
  sim::SimOptions so;
  so.width = 640;
  so.height = 360;
  so.trajectory.duration_s = 5.0;
  so.trajectory.scenario = sim::Scenario::kCircle;
  Result<sim::SimSummary> s = sim::Simulate(testing::ReferenceRig(), so, dir + "/flight.mcap", dir + "/gt.tum", dir + "/gt.ply");
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  BatchDepthOptions o;
  o.log_path = dir + "/flight.mcap";
  o.poses_path = dir + "/gt.tum";
  o.out_cloud = dir + "/cloud.ply";
  o.octomap_path = dir + "/map.bt";
  o.out_log = dir + "/depth.mcap";
  o.every = 2;
  Result<BatchDepthSummary> r = RunBatchDepth(o);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  std::printf("%s", r->BriefReport().c_str());
  EXPECT_EQ(r->processed, (r->frame_sets + 1) / 2);
  for (const PairSummary& p : r->pairs) {
    EXPECT_GT(p.mean_valid_fraction, 0.5) << p.name;
    EXPECT_GT(p.points, 10000u) << p.name;
  }
  Result<formats::PointCloud> est = formats::ReadPointCloud(o.out_cloud), ref = formats::ReadPointCloud(dir + "/gt.ply");
  ASSERT_TRUE(est.ok() && ref.ok());
  evaluation::CloudEvalOptions eo;
  Result<evaluation::CloudEvalResult> ev = evaluation::EvaluateCloud(*ref, *est, eo);
  ASSERT_TRUE(ev.ok()) << ev.status().ToString();
  std::printf("%s", ev->ToText().c_str());
  EXPECT_LT(ev->accuracy.median, 0.05);
  EXPECT_LT(std::abs(ev->bias.median), 0.03);
  // The occupancy map: occupied cells on the scene's surfaces, free where the robot flew.
  octomap::OcTree tree(0.1);
  ASSERT_TRUE(tree.readBinary(o.octomap_path));
  EXPECT_GT(r->octomap_occupied, 1000u);
  Result<std::vector<formats::StampedPose>> gt = formats::ReadTrajectory(dir + "/gt.tum");
  ASSERT_TRUE(gt.ok());
  int free = 0, known = 0;
  for (size_t i = 0; i < gt->size(); i += 50) {
    const Eigen::Vector3d p = (*gt)[i].pose.translation();
    if (octomap::OcTreeNode* n = tree.search(p.x(), p.y(), p.z())) ++known, free += tree.isNodeOccupied(n) ? 0 : 1;
  }
  EXPECT_GT(known, 5);
  EXPECT_EQ(free, known);
  // The per-frame clouds in the output log, one PointCloud2 per processed frame set.
  Result<std::unique_ptr<formats::LogReader>> log = formats::LogReader::Open(o.out_log);
  ASSERT_TRUE(log.ok()) << log.status().ToString();
  formats::McapIndexedReader::MessageFilter filter;
  filter.topics = {"/depth/points"};
  int clouds = 0;
  ASSERT_TRUE((*log)->mcap().ReadMessages(filter, [&](const formats::mcap::Channel&, const formats::mcap::Message& m) {
    Result<formats::ros2::PointCloud2> pc = formats::ros2::Decode<formats::ros2::PointCloud2>(m.data);
    EXPECT_TRUE(pc.ok());
    if (pc.ok()) {
      EXPECT_GT(pc->width * pc->height, 10000u);
    }
    ++clouds;
    return Status::Ok();
  }).ok());
  EXPECT_EQ(clouds, r->processed);
}

}  // namespace
}  // namespace omni::depth
