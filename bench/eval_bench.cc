// Evaluation throughput: ATE (SE3 alignment) and RPE on 100k poses, against a plain pass over the
// same pose pairs (position differences only); cloud evaluation on 1M points, against building a
// kd-tree and querying the nearest neighbour of every estimated point (the core of the metric).
#include <benchmark/benchmark.h>

#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_types.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "bench_table.h"
#include "omni/evaluation/cloud_metrics.h"
#include "omni/evaluation/trajectory_eval.h"

namespace {

using namespace omni;
using namespace omni::evaluation;

const std::vector<StampedPose>& Poses(bool noisy) {
  static const auto make = [](bool noise) {
    std::vector<StampedPose> v;
    std::mt19937 rng(1);
    std::normal_distribution<double> n(0, 0.01);
    for (int i = 0; i < 100000; ++i) {
      const double t = i * 0.005;
      Eigen::Vector3d p(3 * std::cos(0.1 * t), 2 * std::sin(0.2 * t), 1 + 0.2 * std::sin(0.05 * t));
      if (noise) p += Eigen::Vector3d(n(rng), n(rng), n(rng));
      v.push_back({i * 5'000'000LL, SE3(Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * t, Eigen::Vector3d::UnitZ())), p)});
    }
    return v;
  };
  static const auto ref = make(false), est = make(true);
  return noisy ? est : ref;
}

void BM_PosePairsBaseline(benchmark::State& state) {
  const auto &ref = Poses(false), &est = Poses(true);
  for (auto _ : state) {
    double s = 0;
    for (size_t i = 0; i < ref.size(); ++i) s += (ref[i].pose.translation() - est[i].pose.translation()).squaredNorm();
    benchmark::DoNotOptimize(s);
  }
  state.SetLabel("100k poses");
}

void BM_Ate(benchmark::State& state) {
  TrajectoryEvalOptions o;
  o.drift_lengths_m = {};
  for (auto _ : state) {
    auto r = EvaluateTrajectory(Poses(false), Poses(true), o);
    if (!r.ok()) state.SkipWithError("ate failed");
    benchmark::DoNotOptimize(r->translation.rmse);
  }
  state.SetLabel("100k poses, se3, with drift segments");
}

void BM_Rpe(benchmark::State& state) {
  TrajectoryEvalOptions o;
  o.relative = true;
  o.delta = 1.0;
  o.delta_unit = DeltaUnit::kMeters;
  for (auto _ : state) {
    auto r = EvaluateTrajectory(Poses(false), Poses(true), o);
    if (!r.ok()) state.SkipWithError("rpe failed");
    benchmark::DoNotOptimize(r->translation.rmse);
  }
  state.SetLabel("100k poses, delta 1 m");
}

// A 1M-point room (planes every ~1.5 cm) and a noisy copy.
const formats::PointCloud& Cloud(bool noisy) {
  static const auto make = [](bool noise) {
    formats::PointCloud c;
    std::mt19937 rng(3);
    std::normal_distribution<float> n(0.f, 0.01f);
    const float s = 0.0133f;  // About 1M points in all.
    for (float x = -4; x < 4; x += s) {
      for (float y = -4; y < 4; y += s) {
        c.points.emplace_back(x, y, -1.5f + (noise ? n(rng) : 0.f));
        c.points.emplace_back(x, y, 1.5f + (noise ? n(rng) : 0.f));
      }
    }
    for (float t = -4; t < 4; t += s) {
      for (float z = -1.5f; z < 1.5f; z += s) {
        c.points.emplace_back(-4.f + (noise ? n(rng) : 0.f), t, z);
        c.points.emplace_back(4.f + (noise ? n(rng) : 0.f), t, z);
      }
    }
    return c;
  };
  static const auto ref = make(false), est = make(true);
  return noisy ? est : ref;
}

void BM_NearestNeighbourBaseline(benchmark::State& state) {
  const auto &ref = Cloud(false), &est = Cloud(true);
  for (auto _ : state) {
    pcl::PointCloud<pcl::PointXYZ>::Ptr r(new pcl::PointCloud<pcl::PointXYZ>);
    for (const auto& p : ref.points) r->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
    pcl::KdTreeFLANN<pcl::PointXYZ> tree;
    tree.setInputCloud(r);
    std::vector<int> idx(1);
    std::vector<float> d2(1);
    double s = 0;
    for (const auto& p : est.points) {
      tree.nearestKSearch(pcl::PointXYZ(p.x(), p.y(), p.z()), 1, idx, d2);
      s += d2[0];
    }
    benchmark::DoNotOptimize(s);
  }
  state.SetLabel(std::to_string(Cloud(false).size() / 1000) + "k points, one NN pass");
}

void BM_CloudEval(benchmark::State& state) {
  CloudEvalOptions o;
  for (auto _ : state) {
    auto r = EvaluateCloud(Cloud(false), Cloud(true), o);
    if (!r.ok()) state.SkipWithError("cloud eval failed");
    benchmark::DoNotOptimize(r->accuracy.mean);
  }
  state.SetLabel(std::to_string(Cloud(false).size() / 1000) + "k points, normals + both directions");
}

BENCHMARK(BM_PosePairsBaseline)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Ate)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Rpe)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_NearestNeighbourBaseline)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(BM_CloudEval)->Unit(benchmark::kMillisecond)->Iterations(1);

}  // namespace

int main(int argc, char** argv) {
  const auto runs = omni::bench::RunAndCollect(&argc, argv);
  double pairs = 0, nn = 0;
  for (const auto& r : runs) {
    if (r.run_name.function_name == "BM_PosePairsBaseline") pairs = r.GetAdjustedRealTime();
    if (r.run_name.function_name == "BM_NearestNeighbourBaseline") nn = r.GetAdjustedRealTime();
  }
  std::printf("\n| operation | input | time [ms] | vs baseline |\n|---|---|---:|---:|\n");
  for (const auto& r : runs) {
    const bool cloud = r.run_name.function_name.find("Cloud") != std::string::npos || r.run_name.function_name.find("Neighbour") != std::string::npos;
    const double base = cloud ? nn : pairs;
    std::printf("| %s | %s | %.1f | %.2fx |\n", r.run_name.function_name.substr(3).c_str(), r.report_label.c_str(), r.GetAdjustedRealTime(),
                base > 0 ? r.GetAdjustedRealTime() / base : 0.0);
  }
  return 0;
}
