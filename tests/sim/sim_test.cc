// The simulator as a test oracle: the noise-free IMU integrates back to the ground truth, a known
// scene point projects to the pixel where the renderer drew it, the flight respects its limits,
// and the output is deterministic by seed.
#include "omni/sim/simulator.h"

#include <gtest/gtest.h>

#include <map>
#include <set>

#include "omni/core/file_util.h"
#include "omni/formats/feature_tracks.h"
#include "omni/formats/ros2_messages.h"
#include "omni/formats/trajectory_io.h"
#include "reference_rig.h"
#include "test_data.h"
#include "tracks.h"

namespace omni::sim {
namespace {

using testing::ReferenceRig;

SimOptions Tiny(double duration) {
  SimOptions o;
  o.trajectory.duration_s = duration;
  o.width = 32;
  o.height = 18;
  o.threads = 1;
  return o;
}

TEST(Sim, NoiseFreeImuIntegratesToTheGroundTruth) {
  const std::string dir = testing::MakeTempDir();
  SimOptions o = Tiny(12.0);
  o.imu_noise = false;
  o.imu_rate_hz = 1000;  // RK4 steps of 2 ms use the samples at t, t + 1 ms and t + 2 ms.
  ASSERT_TRUE(Simulate(ReferenceRig(), o, dir + "/a.mcap", dir + "/gt.tum").ok());
  auto gt = formats::ReadTumTrajectory(dir + "/gt.tum");
  ASSERT_TRUE(gt.ok());
  std::vector<formats::ImuSample> imu;
  auto reader = formats::LogReader::Open(dir + "/a.mcap");
  ASSERT_TRUE(reader.ok());
  formats::LogReader::Callbacks cb;
  cb.on_imu = [&](const formats::ImuSample& s) {
    imu.push_back(s);
    return Status::Ok();
  };
  ASSERT_TRUE((*reader)->Read(cb).ok());
  ASSERT_EQ(imu.size(), gt->size());
  const Eigen::Vector3d g(0, 0, -9.81);
  // State: q (world from body), v, p. The flight starts still: v = 0.
  Eigen::Quaterniond q = (*gt)[0].pose.so3();
  Eigen::Vector3d p = (*gt)[0].pose.translation(), v = Eigen::Vector3d::Zero();
  struct D {
    Eigen::Vector3d dtheta, dv, dp;
  };
  auto deriv = [&](const Eigen::Quaterniond& qq, const Eigen::Vector3d& vv, const formats::ImuSample& s) { return D{s.gyro, qq * s.accel + g, vv}; };
  double worst = 0;
  for (size_t k = 0; k + 2 < imu.size(); k += 2) {
    const double h = 2e-3;
    // RK4 with the rotation integrated through its exponential map.
    const D k1 = deriv(q, v, imu[k]);
    const Eigen::Quaterniond q2 = q * ExpSO3(0.5 * h * k1.dtheta);
    const D k2 = deriv(q2, v + 0.5 * h * k1.dv, imu[k + 1]);
    const Eigen::Quaterniond q3 = q * ExpSO3(0.5 * h * k2.dtheta);
    const D k3 = deriv(q3, v + 0.5 * h * k2.dv, imu[k + 1]);
    const Eigen::Quaterniond q4 = q * ExpSO3(h * k3.dtheta);
    const D k4 = deriv(q4, v + h * k3.dv, imu[k + 2]);
    p += h / 6 * (k1.dp + 2 * k2.dp + 2 * k3.dp + k4.dp);
    v += h / 6 * (k1.dv + 2 * k2.dv + 2 * k3.dv + k4.dv);
    q = (q * ExpSO3(h / 6 * (k1.dtheta + 2 * k2.dtheta + 2 * k3.dtheta + k4.dtheta))).normalized();
    worst = std::max(worst, (p - (*gt)[k + 2].pose.translation()).norm());
  }
  std::printf("worst position error integrating 12 s of noise-free IMU: %.3e m\n", worst);
  EXPECT_LT(worst, 1e-4);  // << 1 mm over 10 s of flight.
}

TEST(Sim, KnownScenePointLandsWhereTheRendererDrewIt) {
  SceneOptions so;
  auto scene = Scene::Create(so);
  ASSERT_TRUE(scene.ok());
  const Rig rig = ReferenceRig();
  const CameraModel& cam = *rig.cameras[0].model;
  Renderer r(&*scene, &cam);
  TrajectoryOptions to;
  auto traj = Trajectory::Create(to);
  ASSERT_TRUE(traj.ok());
  const SE3 T_world_cam = traj->Pose(20.0) * rig.cameras[0].T_cam_imu->Inverse();
  int checked = 0;
  // Points on the floor, ceiling and walls (known surfaces), wherever camera 0 sees them.
  for (double x = -4.5; x <= 4.5; x += 0.5) {
    for (double y = -3.5; y <= 3.5; y += 0.5) {
      for (const Eigen::Vector3d& known : {Eigen::Vector3d(x, y, 0.0), Eigen::Vector3d(x, y, 3.0), Eigen::Vector3d(5.0, y, 1.0 + 0.1 * x)}) {
        if (!scene->IsFree(known + Eigen::Vector3d(0, 0, known.z() < 1 ? 0.01 : -0.01), 0.0) && known.x() < 4.99) continue;
        Eigen::Vector2d uv;
        if (!cam.Project(T_world_cam.Inverse() * known, &uv) || !cam.InImage(uv, 1.0)) continue;
        // The renderer's ray through the projected position hits the known point exactly (the
        // camera model, the pose and the ray caster agree); an obstacle in front shows as a far
        // miss and is skipped.
        Eigen::Vector3d drawn;
        if (!r.PointAt(T_world_cam, uv, &drawn)) continue;
        if ((drawn - known).norm() > 0.01) continue;
        EXPECT_LT((drawn - known).norm(), 1e-6) << known.transpose();
        ++checked;
      }
    }
  }
  EXPECT_GT(checked, 30);
}

TEST(Sim, FlightsRespectTheirLimitsAndLengths) {
  for (auto sc : {Scenario::kInfinity, Scenario::kCircle, Scenario::kRandom}) {
    for (auto yaw : {YawMode::kFixed, YawMode::kFollow}) {
      TrajectoryOptions o;
      o.scenario = sc;
      o.yaw = yaw;
      auto t = Trajectory::Create(o);
      ASSERT_TRUE(t.ok());
      double vmax = 0, amax = 0;
      for (double s = 0; s < t->duration(); s += 0.05) {
        const KinematicState k = t->State(s);
        vmax = std::max(vmax, k.v_world.norm());
        amax = std::max(amax, k.a_world.norm());
        if (s < o.still_s) {
          EXPECT_LT(k.v_world.norm(), 1e-9);  // Still at the start.
        }
      }
      EXPECT_LE(vmax, 1.0 + 1e-6) << ToString(sc);
      EXPECT_LE(amax, 0.6 + 1e-6) << ToString(sc);
      const double len = t->Length();
      if (sc == Scenario::kInfinity) {
        EXPECT_NEAR(len, 70, 5);
      } else if (sc == Scenario::kCircle) {
        EXPECT_TRUE(len >= 43 && len <= 60) << len;
      } else {
        EXPECT_NEAR(len, 60, 5);
      }
    }
  }
}

TEST(Sim, SameSeedSameBytesDifferentSeedDifferentNoise) {
  const std::string dir = testing::MakeTempDir();
  SimOptions o = Tiny(5.0);
  ASSERT_TRUE(Simulate(ReferenceRig(), o, dir + "/a.mcap").ok());
  ASSERT_TRUE(Simulate(ReferenceRig(), o, dir + "/b.mcap").ok());
  o.seed = 2;
  ASSERT_TRUE(Simulate(ReferenceRig(), o, dir + "/c.mcap").ok());
  auto a = ReadFileToString(dir + "/a.mcap"), b = ReadFileToString(dir + "/b.mcap"), c = ReadFileToString(dir + "/c.mcap");
  ASSERT_TRUE(a.ok() && b.ok() && c.ok());
  EXPECT_EQ(*a, *b);
  EXPECT_NE(*a, *c);
}

// Turn-on biases: at rest (the first 2 s, level) the accelerometer reads gravity's reaction plus
// the drawn bias and the gyro its bias, within the white noise's mean over the samples (over 1.5 s
// each axis' std is 1.5e-3 m/s^2 and 1.3e-4 rad/s; the bounds are ~3.5 std of the 3-axis norm, the
// walks add < 1e-4). Without them the log is the same bytes as before the option (checked against
// a zero-sigma run drawing nothing).
TEST(Sim, TurnOnBiasesShowAtRest) {
  const std::string dir = testing::MakeTempDir();
  SimOptions o = Tiny(5.0);
  o.accel_turn_on_bias = 0.05;
  o.gyro_turn_on_bias = 0.005;
  auto sum = Simulate(ReferenceRig(), o, dir + "/a.mcap");
  ASSERT_TRUE(sum.ok()) << sum.status().ToString();
  EXPECT_GT(sum->accel_bias0.norm(), 1e-3);
  EXPECT_GT(sum->gyro_bias0.norm(), 1e-4);
  EXPECT_NE(sum->ToText().find("turn-on biases"), std::string::npos);
  auto reader = formats::LogReader::Open(dir + "/a.mcap");
  ASSERT_TRUE(reader.ok());
  Eigen::Vector3d a = Eigen::Vector3d::Zero(), g = Eigen::Vector3d::Zero();
  int n = 0;
  int64_t t0 = -1;
  formats::LogReader::Callbacks cb;
  cb.on_imu = [&](const formats::ImuSample& s) {
    if (t0 < 0) t0 = s.t_ns;
    if (s.t_ns - t0 < 1'500'000'000) a += s.accel, g += s.gyro, ++n;
    return Status::Ok();
  };
  ASSERT_TRUE((*reader)->Read(cb).ok());
  ASSERT_GT(n, 500);
  a /= n, g /= n;
  EXPECT_LT((a - Eigen::Vector3d(0, 0, 9.81) - sum->accel_bias0).norm(), 0.008) << a.transpose();
  EXPECT_LT((g - sum->gyro_bias0).norm(), 7e-4) << g.transpose();
  SimOptions none = Tiny(5.0), zero = Tiny(5.0);
  zero.accel_turn_on_bias = zero.gyro_turn_on_bias = 0;
  ASSERT_TRUE(Simulate(ReferenceRig(), none, dir + "/none.mcap").ok());
  ASSERT_TRUE(Simulate(ReferenceRig(), zero, dir + "/zero.mcap").ok());
  EXPECT_EQ(*ReadFileToString(dir + "/none.mcap"), *ReadFileToString(dir + "/zero.mcap"));
  SimOptions bad = Tiny(5.0);
  bad.accel_turn_on_bias = -1;
  EXPECT_FALSE(Simulate(ReferenceRig(), bad, dir + "/bad.mcap").ok());
}

// The oracle's tracks (/sim/tracks): every observation is the exact projection of one fixed scene
// point (the ray of its first observation onto the scene), in every camera that sees it, and the
// points live on as a tracker's features do.
TEST(Sim, OracleTracksObserveFixedScenePointsExactly) {
  const std::string dir = testing::MakeTempDir();
  SimOptions o = Tiny(5.0);
  o.oracle_tracks = 40;
  auto sum = Simulate(ReferenceRig(), o, dir + "/a.mcap", dir + "/gt.tum");
  ASSERT_TRUE(sum.ok()) << sum.status().ToString();
  auto gt = formats::ReadTumTrajectory(dir + "/gt.tum");
  ASSERT_TRUE(gt.ok());
  std::map<int64_t, SE3> pose_at;
  for (const auto& p : *gt) pose_at[p.t_ns] = p.pose;
  SceneOptions so = o.scene;
  so.seed = o.seed;
  auto scene = Scene::Create(so);
  ASSERT_TRUE(scene.ok());
  auto reader = formats::LogReader::Open(dir + "/a.mcap");
  ASSERT_TRUE(reader.ok());
  const Rig rig = (*reader)->rig().value();
  std::map<uint32_t, Eigen::Vector3d> world;  // Point id -> the scene point of its first observation.
  std::map<uint32_t, std::set<int>> cameras_of;
  int messages = 0, checked = 0, continued = 0;
  size_t observations = 0;
  double worst_rad = 0, worst_px = 0;
  std::set<uint32_t> prev;
  ASSERT_TRUE(testing::ForEachTrackMessage(**reader, formats::kSimTracksTopic, [&](int64_t t_ns, const std::vector<formats::TrackPoint>& points) {
    const SE3& T_world_body = pose_at.at(t_ns);
    std::set<uint32_t> ids;
    for (const formats::TrackPoint& t : points) {
      const SE3 T_world_cam = T_world_body * rig.cameras.at(t.camera).T_cam_imu->Inverse();
      const Eigen::Vector3d b = t.bearing.cast<double>();
      Eigen::Vector2d uv;
      EXPECT_TRUE(rig.cameras[t.camera].model->Project(b, &uv));
      worst_px = std::max(worst_px, (uv - t.uv.cast<double>()).norm());
      auto [it, first] = world.try_emplace(t.id);
      if (first) {
        Hit hit;
        EXPECT_TRUE(scene->Intersect(T_world_cam.translation(), T_world_cam.rotation() * b.normalized(), &hit));
        it->second = hit.point;
      } else {
        const Eigen::Vector3d want = (T_world_cam.Inverse() * it->second).normalized();
        worst_rad = std::max(worst_rad, std::acos(std::clamp(want.dot(b.normalized()), -1.0, 1.0)));
        ++checked;
      }
      cameras_of[t.id].insert(t.camera);
      continued += !ids.count(t.id) && prev.count(t.id);
      ids.insert(t.id);
    }
    observations += points.size();
    prev = std::move(ids);
    ++messages;
  }));
  EXPECT_EQ(messages, 101);                // One per frame set: 5 s at 20 Hz, both ends.
  EXPECT_GE(observations, 101u * 4 * 40);  // Each camera's points, at least in their own camera.
  EXPECT_GT(checked, 10000);
  EXPECT_LT(worst_px, 1e-3);                 // float32 storage of the bearing and the pixel.
  EXPECT_LT(worst_rad, 2e-6);                // The same scene point in every later observation (float32 bearings).
  EXPECT_GT(continued, 100 * 4 * 40 * 0.8);  // Most points carry on from frame to frame.
  int in_two = 0;
  for (const auto& [id, cams] : cameras_of) in_two += cams.size() >= 2;
  EXPECT_GT(in_two, 40);  // Seen across cameras (the fisheyes overlap).
}

TEST(Sim, LogOpensWithTheScaledRigAndAllCameras) {
  const std::string dir = testing::MakeTempDir();
  SimOptions o = Tiny(5.0);
  ASSERT_TRUE(Simulate(ReferenceRig(), o, dir + "/a.mcap", "", dir + "/gt.ply").ok());
  auto reader = formats::LogReader::Open(dir + "/a.mcap");
  ASSERT_TRUE(reader.ok());
  ASSERT_TRUE((*reader)->rig().ok());
  EXPECT_EQ((*reader)->rig()->cameras[0].model->width(), 32);
  int sets = 0;
  formats::LogReader::Callbacks cb;
  cb.on_frame_set = [&](const formats::FrameSet& f) {
    EXPECT_EQ(f.integrity, formats::FrameSet::Integrity::kComplete);
    ++sets;
    return Status::Ok();
  };
  ASSERT_TRUE((*reader)->Read(cb).ok());
  EXPECT_EQ(sets, 101);  // 5 s at 20 Hz, both ends included.
  auto cloud = formats::ReadPly(dir + "/gt.ply");
  ASSERT_TRUE(cloud.ok());
  EXPECT_GT(cloud->size(), 200000u);
  SimOptions bad = Tiny(5.0);
  bad.width = 10;
  bad.height = 0;
  EXPECT_FALSE(Simulate(ReferenceRig(), bad, dir + "/x.mcap").ok());
}

}  // namespace
}  // namespace omni::sim

namespace omni::sim {
namespace {

TEST(Sim, LidarPointsLieOnTheSceneWithinTheRangeNoise) {
  auto scene = Scene::Create(SceneOptions{});
  ASSERT_TRUE(scene.ok());
  LidarOptions lo;
  lo.enabled = true;
  lo.range_noise_m = 0.0;
  const SE3 T_world_lidar(Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitZ())), Eigen::Vector3d(0.5, -0.3, 1.6));
  const auto a = LidarScan(*scene, T_world_lidar, lo, 0, 1);
  const auto b = LidarScan(*scene, T_world_lidar, lo, 1, 1);
  EXPECT_GT(a.size(), 19000u);  // Indoors nearly every beam hits.
  EXPECT_NE(a.front(), b.front()) << "the pattern does not repeat from scan to scan";
  // Noise-free points are exactly on surfaces: casting towards them from the sensor hits them.
  for (size_t i = 0; i < a.size(); i += 97) {
    const Eigen::Vector3d p = T_world_lidar * a[i].cast<double>();
    const Eigen::Vector3d dir = (p - T_world_lidar.translation()).normalized();
    Hit hit;
    ASSERT_TRUE(scene->Intersect(T_world_lidar.translation(), dir, &hit));
    EXPECT_LT((hit.point - p).norm(), 1e-4);
    const double el = std::asin(a[i].z() / a[i].norm()) * 180 / M_PI;
    EXPECT_TRUE(el >= -7.0 - 1e-3 && el <= 52.0 + 1e-3) << el;
  }
  // With noise, the ranges scatter by the configured std.
  lo.range_noise_m = 0.02;
  const auto noisy = LidarScan(*scene, T_world_lidar, lo, 0, 1);
  ASSERT_EQ(noisy.size(), a.size());
  double sq = 0;
  for (size_t i = 0; i < a.size(); ++i) sq += std::pow(noisy[i].norm() - a[i].norm(), 2);
  EXPECT_NEAR(std::sqrt(sq / a.size()), 0.02, 0.002);
}

TEST(Sim, LidarScansAndMotionBlurInTheLog) {
  const std::string dir = testing::MakeTempDir();
  SimOptions o = Tiny(11.0);
  o.width = 160;
  o.height = 90;
  o.trajectory.yaw = YawMode::kFollow;  // Turning: the blur shows across the whole image.
  o.image_noise_sigma = 0;
  o.lidar.enabled = true;
  o.lidar.points_per_scan = 2000;
  ASSERT_TRUE(Simulate(ReferenceRig(), o, dir + "/sharp.mcap").ok());
  o.exposure_s = 0.2;  // Exaggerated, so the blur is unmistakable.
  ASSERT_TRUE(Simulate(ReferenceRig(), o, dir + "/blur.mcap").ok());
  auto image_at = [&](const std::string& log, int64_t t_ns) {
    std::vector<uint8_t> out;
    auto reader = formats::LogReader::Open(log);
    formats::LogReader::Callbacks cb;
    cb.on_frame_set = [&](const formats::FrameSet& f) {
      if (f.t_ns == t_ns) out = f.images[0]->data;
      return Status::Ok();
    };
    EXPECT_TRUE((*reader)->Read(cb).ok());
    return out;
  };
  // Mid-flight (at 10 s the drone flies and turns); the mean absolute gradient drops with blur.
  const auto sharp = image_at(dir + "/sharp.mcap", 11'000'000'000), blur = image_at(dir + "/blur.mcap", 11'000'000'000);
  ASSERT_EQ(sharp.size(), blur.size());
  ASSERT_FALSE(sharp.empty());
  auto gradient = [](const std::vector<uint8_t>& img) {
    double g = 0;
    for (size_t i = 1; i < img.size(); ++i) g += std::abs(static_cast<int>(img[i]) - static_cast<int>(img[i - 1]));
    return g;
  };
  EXPECT_NE(sharp, blur);
  EXPECT_LT(gradient(blur), 0.98 * gradient(sharp));
  // LiDAR scans are in the log as PointCloud2 at 10 Hz.
  auto src = formats::FileSource::Open(dir + "/sharp.mcap");
  auto reader = formats::McapIndexedReader::Open(src->get());
  ASSERT_TRUE(reader.ok());
  int scans = 0;
  formats::McapIndexedReader::MessageFilter f;
  f.topics = {"/lidar/points"};
  ASSERT_TRUE((*reader)
                  ->ReadMessages(f,
                                 [&](const formats::mcap::Channel&, const formats::mcap::Message& m) {
                                   auto pc = formats::ros2::Decode<formats::ros2::PointCloud2>(m.data);
                                   EXPECT_TRUE(pc.ok());
                                   EXPECT_GT(pc->width, 1800u);
                                   EXPECT_EQ(pc->point_step, 12u);
                                   EXPECT_EQ(pc->header.frame_id, "lidar");
                                   ++scans;
                                   return Status::Ok();
                                 })
                  .ok());
  EXPECT_EQ(scans, 111);
}

}  // namespace
}  // namespace omni::sim
