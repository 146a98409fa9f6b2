// The front end on simulated images: tracked bearings against the scene's exact geometry, after
// 8 frames and after 40 (2 s), and their bias along the parallax on planes and across depth edges.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <set>

#include "omni/sim/simulator.h"
#include "omni/vio/frontend.h"
#include "reference_rig.h"

namespace omni::vio {
namespace {

double Mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return v.empty() ? 0.0 : s / static_cast<double>(v.size());
}

// Whether the scene's surface around the ray `bearing` from T_world_cam (within +-half_angle rad,
// a 3x3 grid of rays) is more than one plane: a plane's inverse depth along the rays, projected
// on the centre ray, is affine in the tangent coordinates, so opposite samples average to the
// centre's; a depth edge's do not (5% of the centre's inverse depth).
bool AcrossDepthEdge(const sim::Scene& scene, const SE3& T_world_cam, const Eigen::Vector3d& bearing, double half_angle) {
  const Eigen::Vector3d u = bearing.unitOrthogonal(), v = bearing.cross(u);
  double inv[3][3];
  for (int i = -1; i <= 1; ++i) {
    for (int j = -1; j <= 1; ++j) {
      const Eigen::Vector3d r = (bearing + half_angle * (i * u + j * v)).normalized();
      sim::Hit h;
      if (!scene.Intersect(T_world_cam.translation(), T_world_cam.rotation() * r, &h)) return true;
      inv[i + 1][j + 1] = 1.0 / (h.distance * r.dot(bearing));
    }
  }
  double worst = 0;
  for (auto [i, j] : {std::pair{0, 0}, {0, 1}, {0, 2}, {1, 0}}) worst = std::max(worst, std::abs(inv[i][j] + inv[2 - i][2 - j] - 2 * inv[1][1]) / inv[1][1]);
  return worst > 0.05;
}

// The reference rig at 640x360 rendering the default scene, with the default flight's poses.
struct RenderedWorld {
  Rig rig;
  std::optional<sim::Scene> scene;
  std::optional<sim::Trajectory> traj;
  std::vector<sim::Renderer> renderers;

  static std::unique_ptr<RenderedWorld> Create() {
    auto w = std::make_unique<RenderedWorld>();
    Result<Rig> rig = sim::RenderedRig(testing::ReferenceRig(), 640, 360);
    auto scene = sim::Scene::Create(sim::SceneOptions{});
    auto traj = sim::Trajectory::Create(sim::TrajectoryOptions{});
    if (!rig.ok() || !scene.ok() || !traj.ok()) return nullptr;
    w->rig = std::move(*rig), w->scene.emplace(std::move(*scene)), w->traj.emplace(std::move(*traj));
    for (const auto& c : w->rig.cameras) w->renderers.emplace_back(&*w->scene, c.model.get());
    return w;
  }
  // Every camera's image with the IMU at T_world_imu.
  formats::FrameSet Render(int64_t t_ns, const SE3& T_world_imu) {
    formats::FrameSet fs;
    fs.t_ns = t_ns;
    for (size_t c = 0; c < rig.cameras.size(); ++c) {
      formats::CameraImage img;
      img.width = rig.cameras[c].model->width(), img.height = rig.cameras[c].model->height(), img.step = img.width;
      img.data.resize(static_cast<size_t>(img.width) * img.height);
      renderers[c].Render(T_world_imu * rig.cameras[c].T_cam_imu->Inverse(), img.data.data(), 1.0, 2);
      fs.images.push_back(img);
    }
    return fs;
  }
};

TEST(Frontend, TracksAgreeWithTheSceneGeometry) {
  std::unique_ptr<RenderedWorld> world = RenderedWorld::Create();
  ASSERT_TRUE(world);
  const Rig* rig = &world->rig;
  const sim::Scene* scene = &*world->scene;
  const sim::Trajectory* traj = &*world->traj;
  Result<std::unique_ptr<Frontend>> fe = Frontend::Create(*rig, {0, 1, 2, 3}, FrontendOptions{});
  ASSERT_TRUE(fe.ok()) << fe.status().ToString();
  const double t0 = 20.0;
  std::map<uint64_t, std::pair<int, Eigen::Vector3d>> first;  // id -> camera, bearing at t0.
  std::map<int, std::vector<double>> err_px;                  // Frames tracked -> errors.
  std::vector<double> cross_px;
  // After 40 frames, per patch kind (0: one plane, 1: across a depth edge): the error along the
  // track's parallax and the parallax, px.
  std::vector<double> along[2], parallax[2];
  for (int k = 0; k <= 40; ++k) {
    const double t = t0 + 0.05 * k;
    const formats::FrameSet fs = world->Render(static_cast<int64_t>(t * 1e9), traj->Pose(t));
    Result<FrontendFrame> f = (*fe)->Process(fs);
    ASSERT_TRUE(f.ok()) << f.status().ToString();
    // Every 4th frame set is a keyframe (re-aligned tracks, cross-camera matches), as the
    // estimator's hook would make it; the checked frames 0, 8 and 40 are among them.
    if (k % 4 == 0) {
      ASSERT_TRUE((*fe)->CompleteKeyframe(&*f).ok());
    }
    EXPECT_EQ(f->cross.empty(), k % 4 != 0);
    // Cross-camera matches of this frame set against the geometry: the scene point behind the
    // feature's ray, seen from the other camera.
    for (const CrossObservation& x : f->cross) {
      const Feature* ft = nullptr;
      for (const Feature& g : f->cameras[x.from]) ft = g.id == x.id ? &g : ft;
      ASSERT_NE(ft, nullptr);
      const SE3 Ta = traj->Pose(t) * rig->cameras[x.from].T_cam_imu->Inverse(), Tb = traj->Pose(t) * rig->cameras[x.to].T_cam_imu->Inverse();
      sim::Hit hit;
      if (!scene->Intersect(Ta.translation(), Ta.rotation() * ft->bearing, &hit)) continue;
      const Eigen::Vector3d b = (Tb.Inverse() * hit.point).normalized();
      cross_px.push_back(std::acos(std::clamp(b.dot(x.bearing), -1.0, 1.0)) * (*fe)->focal_px());
    }
    for (size_t c = 0; c < f->cameras.size(); ++c) {
      EXPECT_GE(f->cameras[c].size(), 60u) << "camera " << c;
      for (const Feature& ft : f->cameras[c]) {
        if (k == 0) {
          first[ft.id] = {static_cast<int>(c), ft.bearing};
          continue;
        }
        if (k != 8 && k != 40) continue;
        auto it = first.find(ft.id);
        if (it == first.end()) continue;
        // The scene point behind the first bearing, projected into the last frame.
        const SE3 T0 = traj->Pose(t0) * rig->cameras[c].T_cam_imu->Inverse(), T1 = traj->Pose(t) * rig->cameras[c].T_cam_imu->Inverse();
        sim::Hit hit;
        if (!scene->Intersect(T0.translation(), T0.rotation() * it->second.second, &hit)) continue;
        const Eigen::Vector3d b = (T1.Inverse() * hit.point).normalized();
        err_px[k].push_back(std::acos(std::clamp(b.dot(ft.bearing), -1.0, 1.0)) * (*fe)->focal_px());
        // The parallax: the point's direction now against where the rotation alone would have
        // taken its first bearing (its direction from T1 at infinity).
        const Eigen::Vector3d b_inf = (T1.rotation().inverse() * T0.rotation() * it->second.second).normalized();
        Eigen::Vector3d par = b - b_inf;
        par -= b * b.dot(par);
        if (k != 40 || par.norm() * (*fe)->focal_px() < 1.0) continue;
        const int kind = AcrossDepthEdge(*scene, T0, it->second.second, 7.0 / (*fe)->focal_px()) ? 1 : 0;
        along[kind].push_back((ft.bearing - b).dot(par.normalized()) * (*fe)->focal_px());
        parallax[kind].push_back(par.norm() * (*fe)->focal_px());
      }
    }
  }
  ASSERT_GT(cross_px.size(), 200u);
  std::sort(cross_px.begin(), cross_px.end());
  std::printf("%zu cross-camera matches: median error %.3f px, p90 %.3f px\n", cross_px.size(), cross_px[cross_px.size() / 2],
              cross_px[cross_px.size() * 9 / 10]);
  // Each match re-aligned by an affine warp seeded from the two cylinders' local map
  // (frontend.cross_affine): 3347 matches, median 0.111 px, p90 0.283 px; translation-only (as
  // the LK search leaves them): 3414, 0.307 and 1.010 px.
  EXPECT_LT(cross_px[cross_px.size() / 2], 0.15);
  EXPECT_LT(cross_px[cross_px.size() * 9 / 10], 0.40);
  for (auto& [k, e] : err_px) {
    ASSERT_GT(e.size(), 100u);
    std::sort(e.begin(), e.end());
    const double median = e[e.size() / 2], p90 = e[e.size() * 9 / 10];
    std::printf("%zu tracks over %d frames: median error %.3f px, p90 %.3f px (cylinder f = %.1f px/rad)\n", e.size(), k, median, p90, (*fe)->focal_px());
    // Re-aligned to their first appearance by an affine warp at the keyframes
    // (frontend.refine_affine): medians 0.111 / 0.159 px at 8 / 40 frames (380 / 275 tracks), p90
    // 0.285 / 0.460 px. By translation only, whose error grows with the perspective change of the
    // patch: 0.178 / 0.556 px (385 / 331 tracks), p90 0.400 / 1.325 px.
    EXPECT_LT(median, k == 8 ? 0.15 : 0.22);
    EXPECT_LT(p90, k == 8 ? 0.40 : 0.65);
  }
  // Bias along the parallax (what moves the scale): tracks on one plane follow their point; a
  // window across a depth edge follows a blend of the two surfaces' motions, which is no point.
  double mean_along[2], mean_par[2];
  for (int kind = 0; kind < 2; ++kind) {
    ASSERT_GT(along[kind].size(), 30u) << "kind " << kind;
    mean_along[kind] = Mean(along[kind]), mean_par[kind] = Mean(parallax[kind]);
    std::printf("%s: %zu tracks after 40 frames, mean error along the parallax %+.4f px of %.2f px (%+.2f%%)\n", kind ? "across a depth edge" : "on one plane",
                along[kind].size(), mean_along[kind], mean_par[kind], 100 * mean_along[kind] / mean_par[kind]);
  }
  // Measured: one plane -0.036 px of 25.0 (-0.15%, 150 tracks), across an edge +0.133 px of 14.9
  // (+0.89%, 82 tracks); on the 30 s random-follow flight of seed 913 from 15 s, +0.04% (216) and
  // +3.0% (127). The plane's bound, 0.5% of the parallax, is 10x the standard error of its mean
  // (~150 tracks of ~0.15 px: 0.012 px, 0.05% of 25 px).
  EXPECT_LT(std::abs(mean_along[0]), 0.005 * mean_par[0]);
}

}  // namespace
}  // namespace omni::vio

namespace omni::vio {
namespace {

// The rig's cameras turned about the body's z axis by `deg` (positions and directions alike).
Rig Yawed(Rig rig, const std::vector<double>& deg) {
  std::vector<RigCamera> cams;
  for (size_t k = 0; k < deg.size(); ++k) {
    RigCamera c = rig.cameras[0];
    const SE3 turn(Eigen::Quaterniond(Eigen::AngleAxisd(deg[k] * M_PI / 180, Eigen::Vector3d::UnitZ())), Eigen::Vector3d::Zero());
    c.T_cam_imu = *c.T_cam_imu * turn.Inverse();
    c.T_cn_cnm1.reset();
    cams.push_back(c);
  }
  rig.cameras = cams;
  return rig;
}

std::set<std::pair<size_t, size_t>> Pairs(const Rig& rig, const std::vector<int>& cameras) {
  auto fe = Frontend::Create(rig, cameras, FrontendOptions{});
  EXPECT_TRUE(fe.ok()) << fe.status().ToString();
  if (!fe.ok()) return {};
  return {(*fe)->cross_pairs().begin(), (*fe)->cross_pairs().end()};
}

// Cameras are matched across where their views overlap, whatever their order or number: the
// reference rig's neighbours (not its opposite cameras, 180 deg apart), the same neighbours when
// the cameras are given in another order, every pair of a three-camera rig 120 deg apart.
TEST(Frontend, CrossCameraPairsFollowTheViewsNotTheOrder) {
  const Rig rig = testing::ReferenceRig();
  using P = std::set<std::pair<size_t, size_t>>;
  EXPECT_EQ(Pairs(rig, {0, 1, 2, 3}), (P{{0, 1}, {1, 0}, {1, 2}, {2, 1}, {2, 3}, {3, 2}, {3, 0}, {0, 3}}));
  // Rig cameras 0, 2, 1, 3 at positions 0..3: rig neighbours 0-1 are positions 0-2, 1-2 are 2-1, ...
  EXPECT_EQ(Pairs(rig, {0, 2, 1, 3}), (P{{0, 2}, {2, 0}, {2, 1}, {1, 2}, {1, 3}, {3, 1}, {3, 0}, {0, 3}}));
  EXPECT_EQ(Pairs(rig, {0, 2}), P{});
  EXPECT_EQ(Pairs(Yawed(rig, {0, 120, 240}), {0, 1, 2}), (P{{0, 1}, {1, 0}, {1, 2}, {2, 1}, {0, 2}, {2, 0}}));
  // Two cameras looking the same way (a forward stereo pair) overlap almost wholly.
  EXPECT_EQ(Pairs(Yawed(rig, {0, 10}), {0, 1}), (P{{0, 1}, {1, 0}}));
  FrontendOptions off;
  off.cross_camera = false;
  auto fe = Frontend::Create(rig, {0, 1, 2, 3}, off);
  ASSERT_TRUE(fe.ok());
  EXPECT_TRUE((*fe)->cross_pairs().empty());
}

}  // namespace
}  // namespace omni::vio

namespace omni::vio {
namespace {

// The rig spinning in place at 300 deg/s (15 deg, about 25 px of the cylinder, between frame sets):
// with the gyro's rotation as the prediction, two pyramid levels keep nearly every track, at the
// scene's geometry (frame to frame); the same two levels without it lose most of them.
TEST(Frontend, GyroPredictionKeepsTracksThroughFastRotation) {
  std::unique_ptr<RenderedWorld> world = RenderedWorld::Create();
  ASSERT_TRUE(world);
  const Rig* rig = &world->rig;
  const sim::Scene* scene = &*world->scene;
  const Eigen::Vector3d p = world->traj->Pose(20.0).translation();
  const double rate = 300 * M_PI / 180;  // rad/s about the body's z axis.
  auto pose = [&](int64_t t_ns) { return SE3(Eigen::Quaterniond(Eigen::AngleAxisd(rate * t_ns * 1e-9, Eigen::Vector3d::UnitZ())), p); };
  FrontendOptions o;
  o.lk_levels_predicted = 1;
  Result<std::unique_ptr<Frontend>> predicted = Frontend::Create(*rig, {0, 1, 2, 3}, o);
  o.lk_levels = 1;  // The same two levels, unpredicted.
  Result<std::unique_ptr<Frontend>> plain = Frontend::Create(*rig, {0, 1, 2, 3}, o);
  ASSERT_TRUE(predicted.ok() && plain.ok());
  (*predicted)->set_rotation_predictor([&](int64_t t0, int64_t t1) -> std::optional<Eigen::Matrix3d> {
    return (pose(t0).rotation().transpose() * pose(t1).rotation()).eval();
  });
  std::map<Frontend*, std::pair<int, int>> kept;  // Tracks carried on / tracks before, over the run.
  std::vector<double> err_px;
  std::map<uint64_t, Eigen::Vector3d> prev_bearing[4];
  for (int k = 0; k < 8; ++k) {
    const formats::FrameSet fs = world->Render(50'000'000LL * k, pose(50'000'000LL * k));
    for (Frontend* fe : {predicted->get(), plain->get()}) {
      Result<FrontendFrame> f = fe->Process(fs);
      ASSERT_TRUE(f.ok()) << f.status().ToString();
      EXPECT_EQ(f->predicted, fe == predicted->get() && k > 0 ? 4 : 0);
      for (size_t c = 0; c < f->cameras.size(); ++c) {
        int carried = 0;
        for (const Feature& ft : f->cameras[c]) {
          carried += ft.age > 0;
          if (fe != predicted->get() || ft.age == 0) continue;
          // The scene point behind the last bearing, seen from this frame's camera (the cameras sit
          // off the rotation's axis: not a pure rotation).
          const SE3 T0 = pose(fs.t_ns - 50'000'000) * rig->cameras[c].T_cam_imu->Inverse(), T1 = pose(fs.t_ns) * rig->cameras[c].T_cam_imu->Inverse();
          sim::Hit hit;
          if (!scene->Intersect(T0.translation(), T0.rotation() * prev_bearing[c][ft.id], &hit)) continue;
          const Eigen::Vector3d expect = (T1.Inverse() * hit.point).normalized();
          err_px.push_back(std::acos(std::clamp(expect.dot(ft.bearing), -1.0, 1.0)) * fe->focal_px());
        }
        if (k > 0) kept[fe].first += carried;
        if (fe == predicted->get()) {
          prev_bearing[c].clear();
          for (const Feature& ft : f->cameras[c]) prev_bearing[c][ft.id] = ft.bearing;
        }
      }
      if (k < 7) {
        for (const auto& cam : f->cameras) kept[fe].second += static_cast<int>(cam.size());
      }
    }
  }
  const double with = double(kept[predicted->get()].first) / kept[predicted->get()].second;
  const double without = double(kept[plain->get()].first) / kept[plain->get()].second;
  ASSERT_GT(err_px.size(), 500u);
  std::sort(err_px.begin(), err_px.end());
  std::printf("tracks carried on: %.0f%% predicted, %.0f%% unpredicted; predicted tracks' median error %.3f px\n", 100 * with, 100 * without,
              err_px[err_px.size() / 2]);
  EXPECT_GT(with, 0.85);
  EXPECT_LT(without, 0.5);
  EXPECT_LT(err_px[err_px.size() / 2], 0.25);  // Measured 0.15 px (the 8-frame tracks of the test above: 0.2).
}

// The keyframe's RANSAC takes the rotation since the last keyframe from the gyro, frame by frame:
// under a fast turn (200 deg/s, keyframes 0.2 s apart: 40 deg between them) the true rotation
// keeps the tracks; with a gyro 10% off (4 deg between keyframes, 70 px on the cylinders) the
// tracks well off the horizon fit no direction and are dropped (near it a turn about z looks like
// a sideways translation: those stay).
TEST(Frontend, KeyframeRansacTakesTheGyrosRotation) {
  std::unique_ptr<RenderedWorld> world = RenderedWorld::Create();
  ASSERT_TRUE(world);
  const Eigen::Vector3d p = world->traj->Pose(20.0).translation();
  const double rate = 200 * M_PI / 180;
  // Turning about z while moving 0.5 m/s along x (the RANSAC has a direction to find).
  auto pose = [&](int64_t t_ns) {
    const double t = t_ns * 1e-9;
    return SE3(Eigen::Quaterniond(Eigen::AngleAxisd(rate * t, Eigen::Vector3d::UnitZ())), p + Eigen::Vector3d(0.5 * t, 0, 0));
  };
  const auto run = [&](double gyro_scale, int* kept, int* rejected) {
    Result<std::unique_ptr<Frontend>> fe = Frontend::Create(world->rig, {0, 1, 2, 3}, FrontendOptions{});
    ASSERT_TRUE(fe.ok());
    (*fe)->set_rotation_predictor([&](int64_t t0, int64_t t1) -> std::optional<Eigen::Matrix3d> {
      const Eigen::AngleAxisd truth(pose(t0).rotation().transpose() * pose(t1).rotation());
      return Eigen::AngleAxisd(truth.angle() * gyro_scale, truth.axis()).toRotationMatrix();
    });
    *kept = *rejected = 0;
    for (int k = 0; k <= 12; ++k) {
      const formats::FrameSet fs = world->Render(50'000'000LL * k, pose(50'000'000LL * k));
      Result<FrontendFrame> f = (*fe)->Process(fs);
      ASSERT_TRUE(f.ok()) << f.status().ToString();
      if (k % 4 != 0) continue;
      ASSERT_TRUE((*fe)->CompleteKeyframe(&*f).ok());
      if (k == 0) continue;
      *rejected += f->rejected_ransac;
      for (const auto& cam : f->cameras) *kept += static_cast<int>(cam.size());
    }
  };
  int kept = 0, rejected = 0;
  run(1.0, &kept, &rejected);
  std::printf("true gyro: %d tracks kept at 3 keyframes, %d dropped by RANSAC\n", kept, rejected);
  EXPECT_GT(kept, 600);
  EXPECT_LT(rejected, kept / 50);  // Measured: none.
  int kept_off = 0, rejected_off = 0;
  run(0.9, &kept_off, &rejected_off);
  std::printf("gyro 10%% off: %d kept, %d dropped by RANSAC\n", kept_off, rejected_off);
  EXPECT_GT(rejected_off, kept_off / 10);  // Measured: 189 of 1023.
}

// omni vio --oracle-noise: white noise of sigma px on each oracle observation, in the tangent
// plane of its bearing; a function of (seed, stamp, camera, point) alone, so the same observation
// gets the same noise whatever else is in the log (and in runs on other camera selections).
TEST(Frontend, OracleNoiseIsWhiteAndTiedToEachObservation) {
  Frontend::OracleTracks tracks;
  std::mt19937 rng(3);
  std::normal_distribution<float> nd;
  for (int64_t t = 0; t < 50; ++t) {
    for (uint32_t id = 0; id < 200; ++id) {
      formats::TrackPoint p;
      p.bearing = Eigen::Vector3f(nd(rng), nd(rng), nd(rng)).normalized();
      p.id = id;
      p.camera = static_cast<uint16_t>(id % 4);
      tracks[t * 50'000'000].push_back(p);
    }
  }
  const double focal = 100.0, sigma_px = 0.5;
  const Frontend::OracleTracks a = Frontend::WithNoise(tracks, sigma_px, focal, 1);
  // Per axis of the tangent plane: mean and deviation of the step, px.
  double sum[2] = {0, 0}, sq[2] = {0, 0};
  size_t n = 0;
  for (const auto& [t, pts] : tracks) {
    for (size_t i = 0; i < pts.size(); ++i) {
      const Eigen::Vector3d b = pts[i].bearing.cast<double>(), q = a.at(t)[i].bearing.cast<double>();
      EXPECT_NEAR(q.norm(), 1.0, 1e-6);
      const Eigen::Vector3d e1 = b.unitOrthogonal(), e2 = b.cross(e1);
      const double d[2] = {q.dot(e1) / q.dot(b) * focal, q.dot(e2) / q.dot(b) * focal};
      for (int k = 0; k < 2; ++k) sum[k] += d[k], sq[k] += d[k] * d[k];
      ++n;
    }
  }
  for (int k = 0; k < 2; ++k) {
    const double mean = sum[k] / n, sd = std::sqrt(sq[k] / n - mean * mean);
    // 10000 draws: the mean's standard error is 0.005 px, the deviation's 0.7%.
    EXPECT_NEAR(mean, 0.0, 0.02) << "axis " << k;
    EXPECT_NEAR(sd, sigma_px, 0.03 * sigma_px) << "axis " << k;
  }
  // Reproducible; another seed is another draw; an observation's noise does not depend on the
  // others (half of the points left out).
  const Frontend::OracleTracks again = Frontend::WithNoise(tracks, sigma_px, focal, 1), other = Frontend::WithNoise(tracks, sigma_px, focal, 2);
  Frontend::OracleTracks half = tracks;
  for (auto& [t, pts] : half) pts.erase(pts.begin(), pts.begin() + 100);
  const Frontend::OracleTracks half_noisy = Frontend::WithNoise(half, sigma_px, focal, 1);
  size_t same_other = 0;
  for (const auto& [t, pts] : a) {
    for (size_t i = 0; i < pts.size(); ++i) {
      EXPECT_EQ(pts[i].bearing, again.at(t)[i].bearing);
      same_other += pts[i].bearing == other.at(t)[i].bearing;
      if (i >= 100) {
        EXPECT_EQ(pts[i].bearing, half_noisy.at(t)[i - 100].bearing);
      }
    }
  }
  EXPECT_EQ(same_other, 0u);
}

}  // namespace
}  // namespace omni::vio
