// Camera model throughput: project, project with both Jacobians, and unproject, per model, on the
// same 4096 valid points; cv::omnidir::projectPoints on the MEI points in the same run is the
// baseline. At the end a Markdown table gives ns per point and the ratio to that baseline.
#include <benchmark/benchmark.h>

#include <opencv2/ccalib/omnidir.hpp>
#include <opencv2/core.hpp>

#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <vector>

#include "bench_table.h"
#include "omni/core/camera.h"

namespace {

using omni::CameraModel;
using omni::CameraModelType;

constexpr int kNumPoints = 4096;

struct Model {
  const char* name;
  std::unique_ptr<CameraModel> model;
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector2d> pixels;
};

std::unique_ptr<CameraModel> MakeModel(CameraModelType t, std::vector<double> p, int w, int h) {
  return std::move(CameraModel::Create(t, Eigen::Map<Eigen::VectorXd>(p.data(), static_cast<Eigen::Index>(p.size())), w, h)).value();
}

// Points spread over each model's valid domain (Fibonacci sphere, depths 0.5-20 m).
std::vector<Model>& Models() {
  static std::vector<Model> models = [] {
    std::vector<Model> m;
    m.push_back({"omni-radtan (MEI)", MakeModel(CameraModelType::kMeiRadtan, {2.078, 1124.7, 1124.9, 632.7, 327.6, -0.2117, 0.4394, 0.00154, -0.00074}, 1280, 720), {}, {}});
    m.push_back({"pinhole-radtan", MakeModel(CameraModelType::kPinholeRadtan, {458.654, 457.296, 367.215, 248.375, -0.2834, 0.07396, 0.000194, 1.76e-05}, 752, 480), {}, {}});
    m.push_back({"pinhole-equi (KB)", MakeModel(CameraModelType::kPinholeEquidistant, {282.02, 280.71, 415.96, 396.66, -0.00327, 0.05405, -0.05159, 0.01075}, 848, 800), {}, {}});
    m.push_back({"ds", MakeModel(CameraModelType::kDoubleSphere, {-0.1721, 0.5931, 158.29, 158.27, 254.96, 256.89}, 512, 512), {}, {}});
    m.push_back({"eucm", MakeModel(CameraModelType::kExtendedUnified, {0.5903, 1.1275, 460.76, 459.41, 365.89, 249.33}, 752, 480), {}, {}});
    m.push_back({"cylindrical", MakeModel(CameraModelType::kCylindrical, {96.5, 96.5, 159.5, 119.5}, 320, 240), {}, {}});
    const double golden = M_PI * (3.0 - std::sqrt(5.0));
    for (Model& model : m) {
      for (int i = 0; static_cast<int>(model.points.size()) < kNumPoints; ++i) {
        const double z = 1.0 - 2.0 * ((i * 7919) % 100003 + 0.5) / 100003;
        const double r = std::sqrt(1.0 - z * z);
        const Eigen::Vector3d p = (0.5 + (i % 40) * 0.5) * Eigen::Vector3d(r * std::cos(golden * i), r * std::sin(golden * i), z);
        Eigen::Vector2d uv;
        if (model.model->Project(p, &uv) && model.model->InImage(uv)) {
          model.points.push_back(p);
          model.pixels.push_back(uv);
        }
      }
    }
    return m;
  }();
  return models;
}

void BM_Project(benchmark::State& state) {
  const Model& m = Models()[state.range(0)];
  Eigen::Vector2d uv;
  for (auto _ : state) {
    for (const auto& p : m.points) {
      benchmark::DoNotOptimize(m.model->Project(p, &uv));
      benchmark::DoNotOptimize(uv);
    }
  }
  state.SetItemsProcessed(state.iterations() * kNumPoints);
  state.SetLabel(m.name);
}

void BM_ProjectWithJacobians(benchmark::State& state) {
  const Model& m = Models()[state.range(0)];
  Eigen::Vector2d uv;
  CameraModel::Jacobian2x3 Jp;
  CameraModel::JacobianParams Jk(2, m.model->num_params());
  for (auto _ : state) {
    for (const auto& p : m.points) {
      benchmark::DoNotOptimize(m.model->Project(p, &uv, &Jp, &Jk));
      benchmark::DoNotOptimize(Jk.data());
    }
  }
  state.SetItemsProcessed(state.iterations() * kNumPoints);
  state.SetLabel(m.name);
}

void BM_Unproject(benchmark::State& state) {
  const Model& m = Models()[state.range(0)];
  Eigen::Vector3d ray;
  for (auto _ : state) {
    for (const auto& uv : m.pixels) {
      benchmark::DoNotOptimize(m.model->Unproject(uv, &ray));
      benchmark::DoNotOptimize(ray);
    }
  }
  state.SetItemsProcessed(state.iterations() * kNumPoints);
  state.SetLabel(m.name);
}

// Baseline: OpenCV's MEI projection of the same MEI points, one batched call.
void BM_OpenCvOmnidirProject(benchmark::State& state) {
  const Model& m = Models()[0];
  const Eigen::VectorXd& k = m.model->params();
  std::vector<cv::Point3d> pts;
  for (const auto& p : m.points) pts.emplace_back(p.x(), p.y(), p.z());
  const cv::Matx33d K(k[1], 0, k[3], 0, k[2], k[4], 0, 0, 1);
  const cv::Vec4d D(k[5], k[6], k[7], k[8]);
  std::vector<cv::Point2d> uv;
  for (auto _ : state) {
    cv::omnidir::projectPoints(pts, uv, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), K, k[0], D);
    benchmark::DoNotOptimize(uv.data());
  }
  state.SetItemsProcessed(state.iterations() * kNumPoints);
  state.SetLabel("omni-radtan (MEI)");
}

// Second baseline, for unprojection: OpenCV's MEI undistortion of the same MEI pixels (a fixed
// 20-iteration fixed-point loop, then the lift to the sphere).
void BM_OpenCvOmnidirUndistort(benchmark::State& state) {
  const Model& m = Models()[0];
  const Eigen::VectorXd& k = m.model->params();
  std::vector<cv::Point2d> px;
  for (const auto& uv : m.pixels) px.emplace_back(uv.x(), uv.y());
  const cv::Matx33d K(k[1], 0, k[3], 0, k[2], k[4], 0, 0, 1);
  const cv::Vec4d D(k[5], k[6], k[7], k[8]);
  const cv::Matx33d R = cv::Matx33d::eye();
  std::vector<cv::Point2d> out;
  for (auto _ : state) {
    cv::omnidir::undistortPoints(px, out, K, D, cv::Matx<double, 1, 1>(k[0]), R);
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * kNumPoints);
  state.SetLabel("omni-radtan (MEI)");
}

BENCHMARK(BM_Project)->DenseRange(0, 5);
BENCHMARK(BM_ProjectWithJacobians)->DenseRange(0, 5);
BENCHMARK(BM_Unproject)->DenseRange(0, 5);
BENCHMARK(BM_OpenCvOmnidirProject);
BENCHMARK(BM_OpenCvOmnidirUndistort);

}  // namespace

int main(int argc, char** argv) {
  const auto runs = omni::bench::RunAndCollect(&argc, argv);
  // ns per point (time unit is ns; each iteration handles kNumPoints).
  auto ns_per_point = [](const benchmark::BenchmarkReporter::Run& r) { return r.GetAdjustedRealTime() / kNumPoints; };
  double baseline = 0;
  for (const auto& r : runs) {
    if (r.run_name.function_name == "BM_OpenCvOmnidirProject") baseline = ns_per_point(r);
  }
  std::printf("\n| operation | model | ns / point | vs cv::omnidir::projectPoints |\n|---|---|---:|---:|\n");
  for (const auto& r : runs) {
    std::printf("| %s | %s | %.1f | %.3fx |\n", r.run_name.function_name.substr(3).c_str(), r.report_label.c_str(),
                ns_per_point(r), baseline > 0 ? ns_per_point(r) / baseline : 0.0);
  }
  return 0;
}
