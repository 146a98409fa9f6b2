// Trajectory metrics against analytic cases: a trajectory moved by a known SE3 / Sim3 / yaw
// transform aligns back exactly; known noise gives the expected RMSE; association with dropped and
// jittered stamps; RPE pairs and errors for known drift; statistics as numpy computes them.
#include "omni/evaluation/trajectory_metrics.h"

#include <gtest/gtest.h>

#include <random>

#include <nlohmann/json.hpp>

#include "omni/core/file_util.h"
#include "omni/core/time.h"
#include "omni/evaluation/cloud_metrics.h"
#include "omni/evaluation/trajectory_eval.h"
#include "test_data.h"

namespace omni::evaluation {
namespace {

// A smooth 3-D loop, 100 Hz for 20 s, with rotation.
std::vector<StampedPose> Loop(int n = 2000) {
  std::vector<StampedPose> out;
  for (int i = 0; i < n; ++i) {
    const double t = i * 0.01;
    const Eigen::Vector3d p(3 * std::cos(0.3 * t), 2 * std::sin(0.6 * t), 1 + 0.3 * std::sin(0.2 * t));
    const Eigen::Quaterniond q(Eigen::AngleAxisd(0.3 * t, Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(0.1 * std::sin(t), Eigen::Vector3d::UnitX()));
    out.push_back({1'000'000'000LL + i * 10'000'000LL, SE3(q, p)});
  }
  return out;
}

std::vector<StampedPose> Transform(const std::vector<StampedPose>& in, const SE3& T, double scale) {
  std::vector<StampedPose> out;
  for (const auto& p : in) out.push_back({p.t_ns, T * SE3(p.pose.so3(), scale * p.pose.translation())});
  return out;
}

TEST(Align, KnownSe3AndSim3AreRecovered) {
  const auto ref = Loop();
  const SE3 T = SE3::Exp((Vector6d() << 1.5, -2.0, 0.7, 0.3, -0.2, 1.1).finished());
  for (double scale : {1.0, 0.37}) {
    const auto est = Transform(ref, T, scale);  // est = T * (s * ref): aligning must undo it.
    auto assoc = Associate(ref, est, {});
    ASSERT_TRUE(assoc.ok());
    EXPECT_EQ(assoc->ref.size(), ref.size());
    auto al = Align(*assoc, scale == 1.0 ? Alignment::kSE3 : Alignment::kSim3);
    ASSERT_TRUE(al.ok());
    EXPECT_NEAR(al->scale, 1.0 / scale, 1e-12);
    Association aligned{assoc->ref, ApplyAlignment(assoc->est, *al)};
    const ErrorStatistics t = ComputeStatistics(ComputeApe(aligned).translation_m);
    const ErrorStatistics r = ComputeStatistics(ComputeApe(aligned).rotation_deg);
    EXPECT_LT(t.max, 1e-10) << "scale " << scale;
    EXPECT_LT(r.max, 1e-6);
  }
}

TEST(Align, PosYawAndOrigin) {
  const auto ref = Loop();
  const SE3 yaw(Eigen::Quaterniond(Eigen::AngleAxisd(0.8, Eigen::Vector3d::UnitZ())), Eigen::Vector3d(4, -1, 2));
  const auto est = Transform(ref, yaw, 1.0);
  auto assoc = Associate(ref, est, {});
  ASSERT_TRUE(assoc.ok());
  auto al = Align(*assoc, Alignment::kPosYaw);
  ASSERT_TRUE(al.ok());
  EXPECT_LT((al->T_ref_est.Matrix() - yaw.Inverse().Matrix()).cwiseAbs().maxCoeff(), 1e-10);
  // Origin: the first estimated pose lands on the first reference pose; with a rigid offset
  // everything else follows.
  auto origin = Align(*assoc, Alignment::kOrigin);
  ASSERT_TRUE(origin.ok());
  const auto moved = ApplyAlignment(assoc->est, *origin);
  EXPECT_LT((moved.front().pose.Matrix() - ref.front().pose.Matrix()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((moved.back().pose.Matrix() - ref.back().pose.Matrix()).cwiseAbs().maxCoeff(), 1e-9);
  // A tilt is not a yaw: posyaw must not remove it, se3 must.
  const SE3 tilt(Eigen::Quaterniond(Eigen::AngleAxisd(0.2, Eigen::Vector3d::UnitX())), Eigen::Vector3d::Zero());
  auto tilted = Associate(ref, Transform(ref, tilt, 1.0), {});
  auto py = Align(*tilted, Alignment::kPosYaw);
  Association a{tilted->ref, ApplyAlignment(tilted->est, *py)};
  EXPECT_GT(ComputeStatistics(ComputeApe(a).translation_m).rmse, 0.05);
}

TEST(Align, FirstNPairsOnly) {
  auto ref = Loop();
  auto est = ref;
  for (size_t i = 1000; i < est.size(); ++i) est[i].pose = SE3(est[i].pose.so3(), est[i].pose.translation() + Eigen::Vector3d(0, 0, 1));
  auto assoc = Associate(ref, est, {});
  auto al = Align(*assoc, Alignment::kSE3, 500);  // The untouched first half decides.
  ASSERT_TRUE(al.ok());
  EXPECT_LT(al->T_ref_est.translation().norm(), 1e-10);
}

TEST(Ape, KnownNoiseGivesExpectedRmse) {
  const auto ref = Loop(20000);
  auto est = ref;
  std::mt19937 rng(11);
  const double sigma = 0.02;
  std::normal_distribution<double> n(0.0, sigma);
  for (auto& p : est) p.pose = SE3(p.pose.so3(), p.pose.translation() + Eigen::Vector3d(n(rng), n(rng), n(rng)));
  auto assoc = Associate(ref, est, {});
  const ErrorStatistics s = ComputeStatistics(ComputeApe(*assoc).translation_m);
  // |e| of 3-D isotropic Gaussian noise: rmse = sqrt(3) sigma; mean = sigma * 2 sqrt(2 / pi).
  // With 20000 samples the relative standard error of the rmse is about 1/sqrt(6 * 20000) = 0.3%.
  EXPECT_NEAR(s.rmse, std::sqrt(3.0) * sigma, 0.015 * std::sqrt(3.0) * sigma);
  EXPECT_NEAR(s.mean, 2 * std::sqrt(2 / M_PI) * sigma, 0.015 * 1.6 * sigma);
  EXPECT_EQ(s.n, 20000u);
}

TEST(Associate, DroppedAndJitteredStamps) {
  const auto ref = Loop();  // 100 Hz.
  std::vector<StampedPose> est;
  std::mt19937 rng(2);
  std::uniform_int_distribution<int> jitter(-3'000'000, 3'000'000);  // +-3 ms < 10 ms.
  for (size_t i = 0; i < ref.size(); ++i) {
    if (i % 3 == 0) continue;  // Dropped.
    est.push_back({ref[i].t_ns + jitter(rng), ref[i].pose});
  }
  auto a = Associate(ref, est, {});
  ASSERT_TRUE(a.ok());
  ASSERT_EQ(a->ref.size(), est.size());  // Every estimate stamp finds its reference pose...
  for (size_t k = 0; k < a->ref.size(); ++k) {
    EXPECT_EQ(a->ref[k].pose.translation(), a->est[k].pose.translation());  // ...and the right one.
  }
  // With a 0.1 s offset nothing is within 10 ms of the right pose, but poses 10 samples later are.
  AssociationOptions shifted;
  shifted.offset_s = 0.1;
  auto b = Associate(ref, est, shifted);
  ASSERT_TRUE(b.ok());
  EXPECT_LT(b->ref.size(), est.size());
  // Each pair's reference pose is the one 10 samples (0.1 s) after the estimate's own.
  for (size_t k = 0; k < b->ref.size(); ++k) {
    EXPECT_NEAR(static_cast<double>(b->ref[k].t_ns - b->est[k].t_ns), 1e8, 3.1e6);
  }
  // Tight max_diff drops the jittered pairs beyond it.
  AssociationOptions tight;
  tight.max_diff_s = 0.001;
  auto c = Associate(ref, est, tight);
  ASSERT_TRUE(c.ok());
  EXPECT_LT(c->ref.size(), est.size() / 2);
  // No overlap at all: a clear error.
  std::vector<StampedPose> late = est;
  for (auto& p : late) p.t_ns += 1'000'000'000'000LL;
  auto d = Associate(ref, late, {});
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.status().message().find("no time overlap"), std::string::npos) << d.status().message();
}

// evo's matching_time_indices written out as evo does it: for each stamp of the shorter, argmin of
// |t_long + offset - t| over every stamp of the longer (the first of equal ones).
std::vector<std::pair<size_t, size_t>> EvoMatches(const std::vector<StampedPose>& shorter, const std::vector<StampedPose>& longer, int64_t offset_long,
                                                  int64_t max_diff) {
  std::vector<std::pair<size_t, size_t>> out;
  for (size_t i = 0; i < shorter.size(); ++i) {
    size_t best = 0;
    for (size_t j = 1; j < longer.size(); ++j) {
      if (std::llabs(longer[j].t_ns + offset_long - shorter[i].t_ns) < std::llabs(longer[best].t_ns + offset_long - shorter[i].t_ns)) best = j;
    }
    if (std::llabs(longer[best].t_ns + offset_long - shorter[i].t_ns) <= max_diff) out.emplace_back(i, best);
  }
  return out;
}

TEST(Associate, RepeatedAndOutOfOrderStampsAsEvo) {
  // Ground truth at 100 Hz with stamps repeated now and then (as TUM RGB-D's fr2_desk) and a few
  // swapped; each pose distinct, so a wrong choice among equal stamps shows.
  std::mt19937 rng(7);
  std::vector<StampedPose> ref = Loop(1500);
  for (size_t i = 1; i < ref.size(); ++i) {
    if (rng() % 17 == 0) ref[i].t_ns = ref[i - 1].t_ns;                                  // Repeated.
    if (rng() % 41 == 0 && i + 1 < ref.size()) std::swap(ref[i].t_ns, ref[i + 1].t_ns);  // Out of order.
  }
  std::vector<StampedPose> est;
  std::uniform_int_distribution<int> jitter(-6'000'000, 6'000'000);
  for (size_t i = 0; i < ref.size(); i += 3) est.push_back({ref[i].t_ns + jitter(rng), ref[i].pose});
  for (size_t i = 5; i < est.size(); i += 50) est[i].t_ns = est[i - 1].t_ns;  // The estimate repeats too.
  for (double offset_s : {0.0, 0.013, -0.02}) {
    AssociationOptions o;
    o.offset_s = offset_s;
    for (bool swap : {false, true}) {  // The estimate shorter, then longer than the reference.
      const auto& r = swap ? est : ref;
      const auto& e = swap ? ref : est;
      auto a = Associate(r, e, o);
      ASSERT_TRUE(a.ok());
      const bool est_longer = e.size() > r.size();
      const int64_t off = SecondsToNs(offset_s);
      const auto expected = est_longer ? EvoMatches(r, e, off, SecondsToNs(o.max_diff_s)) : EvoMatches(e, r, -off, SecondsToNs(o.max_diff_s));
      ASSERT_EQ(a->ref.size(), expected.size()) << offset_s << " " << swap;
      for (size_t k = 0; k < expected.size(); ++k) {
        const StampedPose& want_ref = est_longer ? r[expected[k].first] : r[expected[k].second];
        const StampedPose& want_est = est_longer ? e[expected[k].second] : e[expected[k].first];
        ASSERT_EQ(a->ref[k].t_ns, want_ref.t_ns) << k;
        ASSERT_EQ(a->ref[k].pose.translation(), want_ref.pose.translation()) << k;
        ASSERT_EQ(a->est[k].pose.translation(), want_est.pose.translation()) << k;
      }
    }
  }
}

TEST(Associate, NearTiesGoAsEvosDoublesOrderThem) {
  // The estimate's stamp lies exactly halfway between two reference stamps. Exactly, it is a tie
  // (the first would win); in evo's doubles the second is nearer by 2e-7 s, and evo pairs it. The
  // same pair must come out (TUM RGB-D fr2_desk has such stamps).
  std::vector<StampedPose> ref = {{*ParseSecondsToNs("1311868164.003732"), SE3()},
                                  {*ParseSecondsToNs("1311868164.013732"), SE3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(1, 0, 0))},
                                  {*ParseSecondsToNs("1311868164.023732"), SE3()}};
  std::vector<StampedPose> est = {{*ParseSecondsToNs("1311868164.008732"), SE3()}};
  auto a = Associate(ref, est, {});
  ASSERT_TRUE(a.ok());
  ASSERT_EQ(a->ref.size(), 1u);
  EXPECT_EQ(a->ref[0].t_ns, ref[1].t_ns);
}

TEST(Rpe, PairsAndKnownScaleDrift) {
  // A straight line at 1 m/s sampled at 10 Hz; the estimate is 1% too long.
  std::vector<StampedPose> ref, est;
  for (int i = 0; i <= 100; ++i) {
    ref.push_back({i * 100'000'000LL, SE3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.1 * i, 0, 0))});
    est.push_back({i * 100'000'000LL, SE3(Eigen::Quaterniond::Identity(), Eigen::Vector3d(0.101 * i, 0, 0))});
  }
  auto frames = RpePairs(est, 10, DeltaUnit::kFrames);
  ASSERT_TRUE(frames.ok());
  ASSERT_EQ(frames->size(), 10u);
  EXPECT_EQ((*frames)[1], std::make_pair(size_t{10}, size_t{20}));
  auto metres = RpePairs(est, 1.0, DeltaUnit::kMeters);
  ASSERT_TRUE(metres.ok());
  // Indices where the estimate's path since the last index reaches 1 m: 10, 20, ... (1.01 m each).
  EXPECT_EQ((*metres)[0], std::make_pair(size_t{10}, size_t{20}));
  auto seconds = RpePairs(est, 2.0, DeltaUnit::kSeconds);
  ASSERT_TRUE(seconds.ok());
  EXPECT_EQ((*seconds)[0], std::make_pair(size_t{20}, size_t{40}));
  Association a{ref, est};
  const ErrorStatistics s = ComputeStatistics(ComputeRpe(a, *frames).translation_m);
  EXPECT_NEAR(s.mean, 0.01, 1e-12);  // 1 m of reference vs 1.01 m of estimate.
  EXPECT_NEAR(s.std, 0.0, 1e-12);
  const auto drift = ComputeDrift(a, {5.0});
  ASSERT_EQ(drift.size(), 1u);
  EXPECT_NEAR(drift[0].mean_percent, 1.0, 1e-9);
  EXPECT_EQ(drift[0].count, 51u);  // Starts 0..50 have a pose 5 m further.
  EXPECT_FALSE(RpePairs(est, 1000, DeltaUnit::kFrames).ok());
  EXPECT_FALSE(RpePairs(est, 1.5, DeltaUnit::kFrames).ok());
}

TEST(Statistics, MatchNumpyDefinitions) {
  const ErrorStatistics s = ComputeStatistics({1, 2, 3, 4});
  EXPECT_DOUBLE_EQ(s.mean, 2.5);
  EXPECT_DOUBLE_EQ(s.median, 2.5);
  EXPECT_DOUBLE_EQ(s.std, std::sqrt(1.25));  // Population std (ddof = 0), as np.std.
  EXPECT_DOUBLE_EQ(s.rmse, std::sqrt(7.5));
  EXPECT_DOUBLE_EQ(s.sse, 30);
  EXPECT_DOUBLE_EQ(ComputeStatistics({5, 1, 3}).median, 3);
}

TEST(TrajectoryEval, JsonReportAndTable) {
  const auto ref = Loop();
  const auto est = Transform(ref, SE3::Exp((Vector6d() << 1, 0, 0, 0, 0, 0.5).finished()), 1.0);
  TrajectoryEvalOptions o;
  o.sequence = "loop";
  o.method = "test";
  auto r = EvaluateTrajectory(ref, est, o);
  ASSERT_TRUE(r.ok());
  const std::string json = r->ToJson();
  for (const char* key : {"\"n\"", "\"align\"", "\"scale\"", "\"T_ref_est\"", "\"length_m\"", "\"translation\"", "\"rotation_deg\"", "\"sse\""}) {
    EXPECT_NE(json.find(key), std::string::npos) << key;
  }
  EXPECT_LT(r->translation.rmse, 1e-9);
  const std::string html = r->ToHtml();
  EXPECT_NE(html.find("<svg"), std::string::npos);
  EXPECT_EQ(html.find("<script"), std::string::npos);  // Self-contained, static.
  const std::string dir = testing::MakeTempDir();
  ASSERT_TRUE(WriteFileAtomically(dir + "/a.json", json).ok());
  o.relative = true;
  auto rpe = EvaluateTrajectory(ref, est, o);
  ASSERT_TRUE(rpe.ok());
  ASSERT_TRUE(WriteFileAtomically(dir + "/b.json", rpe->ToJson()).ok());
  auto table = ResultsTable({dir + "/a.json", dir + "/b.json"}, false);
  ASSERT_TRUE(table.ok()) << table.status().ToString();
  EXPECT_NE(table->find("| loop | test | ATE | se3 |"), std::string::npos) << *table;
  EXPECT_NE(table->find("RPE 1 m"), std::string::npos) << *table;
  ASSERT_TRUE(WriteFileAtomically(dir + "/bad.json", "{\"n\": 3}").ok());
  auto bad = ResultsTable({dir + "/bad.json"}, true);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("missing key 'kind'"), std::string::npos);
}

// The alignment written by `eval ate --json` reads back and maps a cloud of the estimate's frame
// onto the reference's (`eval cloud --align-with`); malformed files are errors, not crashes.
TEST(TrajectoryEval, AlignmentJsonMapsACloud) {
  const SE3 T = SE3::Exp((Vector6d() << 0.5, -1, 2, 0.1, -0.2, 0.7).finished());
  const auto ref = Loop();
  const auto est = Transform(ref, T.Inverse(), 1.0);  // est = T^-1 ref: aligning recovers T.
  TrajectoryEvalOptions o;
  auto r = EvaluateTrajectory(ref, est, o);
  ASSERT_TRUE(r.ok());
  const std::string dir = testing::MakeTempDir();
  ASSERT_TRUE(WriteFileAtomically(dir + "/ate.json", r->ToJson()).ok());
  auto a = ReadAlignmentJson(dir + "/ate.json");
  ASSERT_TRUE(a.ok()) << a.status().ToString();
  EXPECT_NEAR(a->scale, 1.0, 1e-12);
  formats::PointCloud cloud;
  cloud.points = {Eigen::Vector3f(1, 2, 3), Eigen::Vector3f(-4, 0.5, 1)};
  cloud.normals = {Eigen::Vector3f(0, 0, 1), Eigen::Vector3f(1, 0, 0)};
  formats::PointCloud mapped = cloud;
  ApplyAlignment(*a, &mapped);
  for (size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3d want = T * cloud.points[i].cast<double>();
    EXPECT_LT((mapped.points[i].cast<double>() - want).norm(), 1e-5);  // float storage.
    EXPECT_LT((mapped.normals[i].cast<double>() - T.rotation() * cloud.normals[i].cast<double>()).norm(), 1e-5);
  }
  for (const char* bad : {"{}", "[1, 2]", "{\"T_ref_est\": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0]]}",
                          "{\"T_ref_est\": [[1, 0, 0, \"x\"], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]}",
                          "{\"T_ref_est\": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]], \"scale\": -1}", "not json"}) {
    ASSERT_TRUE(WriteFileAtomically(dir + "/bad.json", bad).ok());
    auto b = ReadAlignmentJson(dir + "/bad.json");
    ASSERT_FALSE(b.ok()) << bad;
    EXPECT_NE(b.status().message().find("bad.json"), std::string::npos) << b.status().message();
  }
  EXPECT_FALSE(ReadAlignmentJson(dir + "/missing.json").ok());
}

TEST(TrajectoryEval, LoadsLogTopicsAndRejectsBadFiles) {
  const std::string dir = testing::MakeTempDir();
  ASSERT_TRUE(WriteFileAtomically(dir + "/cols.txt", "1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 1\n").ok());
  auto cols = LoadTrajectory(dir + "/cols.txt", "");
  ASSERT_FALSE(cols.ok());
  // Out of order and repeated: kept as in the file (as evo), each counted in a warning naming the file.
  ASSERT_TRUE(WriteFileAtomically(dir + "/mono.txt", "2.0 0 0 0 0 0 0 1\n1.0 0 0 0 0 0 0 1\n1.0 1 0 0 0 0 0 1\n").ok());
  auto mono = LoadTrajectory(dir + "/mono.txt", "");
  ASSERT_TRUE(mono.ok()) << mono.status().ToString();
  ASSERT_EQ(mono->poses.size(), 3u);
  EXPECT_EQ(mono->info.out_of_order_stamps, 1u);
  EXPECT_EQ(mono->info.repeated_stamps, 1u);
  ASSERT_EQ(mono->warnings.size(), 3u);  // Repeated, out of order, and stamps with 1 decimal.
  EXPECT_NE(mono->warnings[0].find("mono.txt: 1 repeated stamps"), std::string::npos) << mono->warnings[0];
  // The result's summary and JSON carry them.
  TrajectoryEvalOptions eo;
  eo.alignment = Alignment::kNone;
  auto r = EvaluateTrajectory(*mono, *mono, eo);
  ASSERT_TRUE(r.ok()) << r.status().ToString();
  EXPECT_NE(r->ToText().find("warning: " + mono->warnings[0]), std::string::npos);
  EXPECT_NE(r->ToJson().find("\"warnings\""), std::string::npos);
  EXPECT_NE(r->ToJson().find("1 stamps before the previous one"), std::string::npos);
  // KITTI without stamps pairs by index only with another such file of the same length.
  ASSERT_TRUE(WriteFileAtomically(dir + "/k.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 1 0 1 0 0 0 0 1 0\n").ok());
  auto k = LoadTrajectory(dir + "/k.txt", "");
  ASSERT_TRUE(k.ok()) << k.status().ToString();
  EXPECT_FALSE(k->info.stamped);
  EXPECT_FALSE(EvaluateTrajectory(*k, *mono, eo).ok());
  auto kk = EvaluateTrajectory(*k, *k, eo);
  ASSERT_TRUE(kk.ok());
  EXPECT_EQ(kk->n, 2u);
  auto rig = LoadRig("hw/omninxt/fisheye_cams.yaml", "");
  auto w = formats::LogWriter::Create(dir + "/log.mcap", *rig);
  ASSERT_TRUE(w.ok());
  const auto ref = Loop(300);
  for (const auto& p : ref) ASSERT_TRUE((*w)->WritePose("/mocap/pose", p.t_ns, p.pose).ok());
  ASSERT_TRUE((*w)->Close().ok());
  auto fromlog = LoadTrajectory(dir + "/log.mcap", "/mocap/pose");
  ASSERT_TRUE(fromlog.ok()) << fromlog.status().ToString();
  EXPECT_EQ(fromlog->poses.size(), 300u);
  auto missing = LoadTrajectory(dir + "/log.mcap", "/vio/odometry");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("'/vio/odometry'"), std::string::npos);
}

}  // namespace
}  // namespace omni::evaluation

namespace omni::evaluation {
namespace {

// A short, nearly straight flight (0.9 m along a line, 2 mm of sideways wiggle), as the first
// seconds of a simulated flight are: its se3 alignment's roll about the line is decided by the
// estimate's noise. The estimate is the reference with 1 mm white noise on the positions and its
// orientations exact, so every degree of rotation error is the alignment's.
std::vector<StampedPose> ShortLine() {
  std::vector<StampedPose> out;
  const Eigen::Vector3d dir = Eigen::Vector3d(0.6, 0.8, 0.0).normalized();
  for (int i = 0; i < 120; ++i) {
    const double s = i / 119.0;
    const Eigen::Vector3d p = 0.9 * s * dir + Eigen::Vector3d(0, 0, 1) + 0.002 * std::sin(6 * s) * Eigen::Vector3d(-0.8, 0.6, 0.0);
    out.push_back({1'000'000'000LL + i * 50'000'000LL, SE3(Eigen::Quaterniond(Eigen::AngleAxisd(0.9, Eigen::Vector3d::UnitZ())), p)});
  }
  return out;
}

std::vector<StampedPose> WithPositionNoise(std::vector<StampedPose> poses, double sigma, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, sigma);
  for (auto& p : poses) p.pose = SE3(p.pose.so3(), p.pose.translation() + Eigen::Vector3d(n(rng), n(rng), n(rng)));
  return poses;
}

bool Warns(const TrajectoryEvalResult& r, const std::string& what) {
  for (const auto& w : r.options.warnings) {
    if (w.find(what) != std::string::npos) return true;
  }
  return false;
}

// The case: se3 on a short straight flight tilts the estimate by degrees with a translation
// error of a millimetre, and says nothing. Now it warns, with the tilt and the alignment to use;
// posyaw on the same pairs is well conditioned and its rotation error is near zero; a loop of
// metres with the same noise does not warn.
TEST(TrajectoryEval, WarnsWhereTheAlignmentIsIllConditioned) {
  const auto ref = ShortLine();
  const auto est = WithPositionNoise(ref, 0.001, 3);
  TrajectoryEvalOptions o;
  o.alignment = Alignment::kSE3;
  auto se3 = EvaluateTrajectory(ref, est, o);
  ASSERT_TRUE(se3.ok()) << se3.status().ToString();
  EXPECT_LT(se3->translation.rmse, 0.002);
  // What the warning is about: se3 turned the estimate although its orientations were exact.
  EXPECT_GT(se3->rotation_deg.mean, 0.3) << "the case no longer shows the problem";
  EXPECT_TRUE(Warns(*se3, "ill-conditioned alignment")) << se3->ToText();
  EXPECT_TRUE(Warns(*se3, "--align posyaw")) << se3->ToText();
  // The weak axis is the line's direction; the lever is the wiggle's few millimetres.
  EXPECT_GT(std::abs(se3->alignment_check.weak_axis.dot(Eigen::Vector3d(0.6, 0.8, 0.0))), 0.99);
  EXPECT_LT(se3->alignment_check.lever_m, 0.005);
  EXPECT_NEAR(se3->alignment_check.tilt_deg, se3->rotation_deg.mean, 0.2);  // The whole rotation error is the tilt.
  const nlohmann::json j = nlohmann::json::parse(se3->ToJson());
  EXPECT_TRUE(j["alignment_check"]["ill_conditioned"].get<bool>());
  ASSERT_FALSE(j["warnings"].empty());
  EXPECT_NE(se3->ToText().find("warning: ill-conditioned"), std::string::npos);
  EXPECT_NE(se3->ToHtml().find("ill-conditioned"), std::string::npos);

  o.alignment = Alignment::kPosYaw;
  auto posyaw = EvaluateTrajectory(ref, est, o);
  ASSERT_TRUE(posyaw.ok());
  EXPECT_LT(posyaw->rotation_deg.mean, 0.1);
  EXPECT_FALSE(Warns(*posyaw, "ill-conditioned")) << posyaw->ToText();
  EXPECT_EQ(posyaw->alignment_check.tilt_deg, 0.0);

  o.alignment = Alignment::kSE3;
  auto loop = EvaluateTrajectory(Loop(), WithPositionNoise(Loop(), 0.001, 4), o);
  ASSERT_TRUE(loop.ok());
  EXPECT_TRUE(loop->options.warnings.empty()) << loop->ToText();
  EXPECT_LT(loop->alignment_check.sensitivity_deg, 0.1);
  // A large error on a good path is not the geometry's fault: 10 cm of noise on the loop could turn
  // the alignment by degrees, but the lever is metres; it is not called ill-conditioned.
  auto noisy = EvaluateTrajectory(Loop(), WithPositionNoise(Loop(), 0.1, 6), o);
  ASSERT_TRUE(noisy.ok());
  EXPECT_GT(noisy->alignment_check.sensitivity_deg, kIllConditionedDeg);
  EXPECT_FALSE(Warns(*noisy, "ill-conditioned")) << noisy->ToText();
}

// The wrong reference: the same path, but the estimate's body frame turned by 160 deg (a camera's
// poses against the IMU's ground truth, or another flight's file). The positions align perfectly;
// the rotation error is 160 deg, and it says so. A translation error over a quarter of the path
// (another flight) is named too; an estimate that is right is not.
TEST(TrajectoryEval, WarnsOfAWrongReference) {
  const auto ref = Loop();
  std::vector<StampedPose> turned = ref;
  const SE3 body(Eigen::Quaterniond(Eigen::AngleAxisd(160 * M_PI / 180, Eigen::Vector3d(1, 1, 0).normalized())), Eigen::Vector3d::Zero());
  for (auto& p : turned) p.pose = p.pose * body;
  TrajectoryEvalOptions o;
  auto r = EvaluateTrajectory(ref, turned, o);
  ASSERT_TRUE(r.ok());
  EXPECT_NEAR(r->rotation_deg.median, 160, 1e-6);
  EXPECT_TRUE(Warns(*r, "wrong reference?")) << r->ToText();
  EXPECT_FALSE(Warns(*r, "translation")) << r->ToText();
  o.relative = true;
  auto rpe = EvaluateTrajectory(ref, turned, o);  // The relative rotations differ too (a body-frame conjugation).
  ASSERT_TRUE(rpe.ok());
  EXPECT_EQ(Warns(*rpe, "wrong reference?"), rpe->rotation_deg.median > kImplausibleRotationDeg) << rpe->ToText();

  // Another flight: a different loop.
  std::vector<StampedPose> other;
  for (const auto& p : ref) other.push_back({p.t_ns, SE3(p.pose.so3(), Eigen::Vector3d(5e-9 * (p.t_ns - ref.front().t_ns), 0, 0))});  // A 100 m line.
  o.relative = false;
  auto wrong = EvaluateTrajectory(ref, other, o);
  ASSERT_TRUE(wrong.ok());
  EXPECT_TRUE(Warns(*wrong, "implausible translation error")) << wrong->ToText();
  auto right = EvaluateTrajectory(ref, WithPositionNoise(ref, 0.01, 5), o);
  ASSERT_TRUE(right.ok());
  EXPECT_TRUE(right->options.warnings.empty()) << right->ToText();
}

// A failed RPE says why in numbers: the trajectory's span and the delta it would take.
TEST(Rpe, TooLongADeltaSaysWhatWouldFit) {
  const auto ref = ShortLine();  // 0.9 m.
  auto pairs = RpePairs(ref, 0.5, DeltaUnit::kMeters);
  ASSERT_FALSE(pairs.ok());
  EXPECT_NE(pairs.status().message().find("twice the delta"), std::string::npos) << pairs.status().message();
  EXPECT_NE(pairs.status().message().find("--delta 0.45"), std::string::npos) << pairs.status().message();
  EXPECT_TRUE(RpePairs(ref, 0.4, DeltaUnit::kMeters).ok());  // Under half the span: pairs exist.
  auto frames = RpePairs(ref, 500, DeltaUnit::kFrames);
  ASSERT_FALSE(frames.ok());
  EXPECT_NE(frames.status().message().find("at most 119 frames"), std::string::npos) << frames.status().message();
}

}  // namespace
}  // namespace omni::evaluation
