// Rendering throughput of the simulator: frame sets (4 cameras of the reference rig) per second at
// 640x360 and at full resolution (1280x720), on this machine's cores; the target is faster than
// real time (20 frame sets/s) at 640x360. Baseline in the same run: casting the same rays without
// shading (the geometry alone).
#include <benchmark/benchmark.h>

#include <thread>

#include "bench_table.h"
#include "omni/sim/simulator.h"

namespace {

using namespace omni;
using namespace omni::sim;

struct Setup {
  Rig rig;
  Scene scene;
  Trajectory traj;
};

const Setup& TheSetup(int w, int h) {
  static std::map<int, std::unique_ptr<Setup>> cache;
  auto& s = cache[w];
  if (!s) {
    auto rig = LoadRig("hw/omninxt/fisheye_cams.yaml", "hw/omninxt/imu.yaml");
    auto scaled = RenderedRig(*rig, w, h);
    s.reset(new Setup{*scaled, *Scene::Create(SceneOptions{}), *Trajectory::Create(TrajectoryOptions{})});
  }
  return *s;
}

void BM_RenderFrameSet(benchmark::State& state) {
  const int w = static_cast<int>(state.range(0)), h = static_cast<int>(state.range(1));
  const Setup& s = TheSetup(w, h);
  std::vector<Renderer> renderers;
  for (const auto& c : s.rig.cameras) renderers.emplace_back(&s.scene, c.model.get());
  std::vector<uint8_t> img(static_cast<size_t>(w) * h);
  const int threads = std::max(1u, std::thread::hardware_concurrency());
  double t = 10;
  for (auto _ : state) {
    const SE3 body = s.traj.Pose(t);
    for (size_t c = 0; c < renderers.size(); ++c) {
      renderers[c].Render(body * s.rig.cameras[c].T_cam_imu->Inverse(), img.data(), 1.0, threads);
    }
    benchmark::DoNotOptimize(img.data());
    t += 0.05;
  }
  state.counters["frame_sets_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(std::to_string(w) + "x" + std::to_string(h) + " x 4, " + std::to_string(threads) + " threads");
}

void BM_CastOnlyBaseline(benchmark::State& state) {
  const int w = static_cast<int>(state.range(0)), h = static_cast<int>(state.range(1));
  const Setup& s = TheSetup(w, h);
  std::vector<std::vector<Eigen::Vector3d>> rays(4);
  for (int c = 0; c < 4; ++c) {
    for (int v = 0; v < h; ++v) {
      for (int u = 0; u < w; ++u) {
        Eigen::Vector3d r;
        if (s.rig.cameras[c].model->Unproject(Eigen::Vector2d(u, v), &r)) rays[c].push_back(r);
      }
    }
  }
  double t = 10;
  for (auto _ : state) {
    const SE3 body = s.traj.Pose(t);
    double sum = 0;
    for (int c = 0; c < 4; ++c) {
      const SE3 T = body * s.rig.cameras[c].T_cam_imu->Inverse();
      const Eigen::Matrix3d R = T.rotation();
      Hit hit;
      for (const auto& r : rays[c]) {
        if (s.scene.Intersect(T.translation(), R * r, &hit)) sum += hit.distance;
      }
    }
    benchmark::DoNotOptimize(sum);
    t += 0.05;
  }
  state.counters["frame_sets_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(std::to_string(w) + "x" + std::to_string(h) + " x 4, 1 thread, no shading");
}

BENCHMARK(BM_CastOnlyBaseline)->Args({640, 360})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_RenderFrameSet)->Args({640, 360})->Args({1280, 720})->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  const auto runs = omni::bench::RunAndCollect(&argc, argv);
  double base = 0;
  for (const auto& r : runs) {
    if (r.run_name.function_name == "BM_CastOnlyBaseline") base = r.GetAdjustedRealTime();
  }
  std::printf("\n| operation | input | ms / frame set | frame sets / s | x real time (20 Hz) | vs cast-only baseline |\n|---|---|---:|---:|---:|---:|\n");
  for (const auto& r : runs) {
    const double ms = r.GetAdjustedRealTime();
    std::printf("| %s | %s | %.1f | %.1f | %.2f | %.2fx |\n", r.run_name.function_name.substr(3).c_str(), r.report_label.c_str(), ms,
                1000.0 / ms, 1000.0 / ms / 20.0, base > 0 ? ms / base : 0.0);
  }
  return 0;
}
