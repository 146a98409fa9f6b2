// Omni-Depth kernel throughput: four virtual stereo pairs per frame set at 320x240 from 640x360
// simulated fisheye images. Stages (remap, disparity, cloud) are timed inside the kernel; the
// frame-set rate uses both cores (pairs in parallel). Baseline in the same run: the same kernel
// on one thread.
#include <benchmark/benchmark.h>

#include "bench_table.h"
#include "omni/depth/depth_estimator.h"
#include "omni/sim/simulator.h"

namespace {

using namespace omni;

struct Setup {
  Rig rig;
  formats::FrameSet fs;
};

const Setup& TheSetup() {
  static std::unique_ptr<Setup> s;
  if (!s) {
    auto rig = sim::RenderedRig(*LoadRig("hw/omninxt/fisheye_cams.yaml", "hw/omninxt/imu.yaml"), 640, 360);
    auto scene = sim::Scene::Create(sim::SceneOptions{});
    auto traj = sim::Trajectory::Create(sim::TrajectoryOptions{});
    s.reset(new Setup{*rig, {}});
    s->fs.t_ns = 30'000'000'000;
    for (const auto& c : rig->cameras) {
      formats::CameraImage img;
      img.width = c.model->width(), img.height = c.model->height(), img.step = img.width;
      img.data.resize(static_cast<size_t>(img.width) * img.height);
      sim::Renderer(&*scene, c.model.get()).Render(traj->Pose(30.0) * c.T_cam_imu->Inverse(), img.data.data(), 1.0, 2);
      s->fs.images.push_back(img);
    }
  }
  return *s;
}

void RunKernel(benchmark::State& state, int threads) {
  const Setup& s = TheSetup();
  depth::DepthOptions o;
  o.threads = threads;
  auto e = depth::DepthEstimator::Create(s.rig, o);
  double remap = 0, disp = 0, cloud = 0;
  int n = 0;
  for (auto _ : state) {
    auto f = (*e)->Process(s.fs);
    for (const auto& p : f->pairs) remap += p.remap_ms, disp += p.disparity_ms, cloud += p.cloud_ms;
    ++n;
  }
  state.counters["remap_ms_per_pair"] = remap / n / 4;
  state.counters["disparity_ms_per_pair"] = disp / n / 4;
  state.counters["cloud_ms_per_pair"] = cloud / n / 4;
  state.counters["frame_sets_per_s"] = benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(std::string("4 pairs 320x240 sgbm, ") + (threads == 1 ? "pairs in sequence" : "pairs in parallel"));
}

void BM_DepthOneThreadBaseline(benchmark::State& state) { RunKernel(state, 1); }
void BM_DepthFrameSet(benchmark::State& state) { RunKernel(state, 0); }

BENCHMARK(BM_DepthOneThreadBaseline)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_DepthFrameSet)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  const auto runs = omni::bench::RunAndCollect(&argc, argv);
  double base = 0;
  for (const auto& r : runs) {
    if (r.run_name.function_name == "BM_DepthOneThreadBaseline") base = r.GetAdjustedRealTime();
  }
  std::printf("\n| kernel | ms / frame set | frame sets / s | remap ms/pair | disparity ms/pair | cloud ms/pair | vs 1-thread baseline |\n"
              "|---|---:|---:|---:|---:|---:|---:|\n");
  for (const auto& r : runs) {
    const double ms = r.GetAdjustedRealTime();
    auto c = [&](const char* k) { return r.counters.count(k) ? static_cast<double>(r.counters.at(k)) : 0.0; };
    std::printf("| %s | %.1f | %.1f | %.2f | %.2f | %.2f | %.2fx |\n", r.report_label.c_str(), ms, 1000.0 / ms, c("remap_ms_per_pair"),
                c("disparity_ms_per_pair"), c("cloud_ms_per_pair"), base > 0 ? ms / base : 0.0);
  }
  return 0;
}
