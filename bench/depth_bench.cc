// Omni-Depth kernel throughput: four virtual stereo pairs per frame set at 320x240 from 640x360
// simulated fisheye images. Stages (remap, disparity, cloud) are timed inside the kernel; the
// frame-set rate uses both cores (pairs in parallel). Baseline in the same run: the same kernel
// on one thread. Fusion: 20 frame sets' points (2 s of the flight, every 0.1 s) fused into a
// new TSDF, per frame set, beside the voxel-centroid fusion of the same points.
#include <benchmark/benchmark.h>

#include "bench_table.h"
#include "omni/depth/depth_estimator.h"
#include "omni/depth/mapping.h"
#include "omni/sim/simulator.h"

namespace {

using namespace omni;

struct Setup {
  Rig rig;
  formats::FrameSet fs;
};

// The rig's four images at time t of the default flight.
formats::FrameSet Render(const Rig& rig, const sim::Scene& scene, const sim::Trajectory& traj, double t) {
  formats::FrameSet fs;
  fs.t_ns = static_cast<int64_t>(t * 1e9);
  for (const auto& c : rig.cameras) {
    formats::CameraImage img;
    img.width = c.model->width(), img.height = c.model->height(), img.step = img.width;
    img.data.resize(static_cast<size_t>(img.width) * img.height);
    sim::Renderer(&scene, c.model.get()).Render(traj.Pose(t) * c.T_cam_imu->Inverse(), img.data.data(), 1.0, 2);
    fs.images.push_back(img);
  }
  return fs;
}

const Setup& TheSetup() {
  static std::unique_ptr<Setup> s;
  if (!s) {
    auto rig = sim::RenderedRig(*LoadRig("hw/omninxt/fisheye_cams.yaml", "hw/omninxt/imu.yaml"), 640, 360);
    auto scene = sim::Scene::Create(sim::SceneOptions{});
    auto traj = sim::Trajectory::Create(sim::TrajectoryOptions{});
    s.reset(new Setup{*rig, Render(*rig, *scene, *traj, 30.0)});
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

// Frame sets along the trajectory, their pairs' body-frame points and poses, computed once.
struct FusionInput {
  struct Set {
    std::vector<std::vector<Eigen::Vector3f>> points;
    std::vector<SE3> T_body_rect;
    SE3 T_world_body;
  };
  std::vector<Set> sets;
};

const FusionInput& TheFusionInput() {
  static std::unique_ptr<FusionInput> in;
  if (!in) {
    in.reset(new FusionInput);
    auto rig = sim::RenderedRig(*LoadRig("hw/omninxt/fisheye_cams.yaml", "hw/omninxt/imu.yaml"), 640, 360);
    auto scene = sim::Scene::Create(sim::SceneOptions{});
    auto traj = sim::Trajectory::Create(sim::TrajectoryOptions{});
    auto e = depth::DepthEstimator::Create(*rig, depth::DepthOptions{});
    for (int k = 0; k < 20; ++k) {
      const double t = 10.0 + 0.1 * k;
      auto f = (*e)->Process(Render(*rig, *scene, *traj, t));
      FusionInput::Set set;
      set.T_world_body = traj->Pose(t);
      for (auto& pr : f->pairs) {
        if (!pr.computed) continue;
        set.points.push_back(std::move(pr.points_body));
        set.T_body_rect.push_back((*e)->pairs()[pr.pair].T_body_rect);
      }
      in->sets.push_back(std::move(set));
    }
  }
  return *in;
}

void Fuse(benchmark::State& state, bool tsdf) {
  const FusionInput& in = TheFusionInput();
  const depth::MappingOptions mo;
  size_t points = 0, out = 0;
  for (auto _ : state) {
    depth::TsdfVolume volume(mo.tsdf);
    depth::VoxelCloud voxels(mo.voxel_m);
    for (const auto& set : in.sets) {
      for (size_t k = 0; k < set.points.size(); ++k) {
        Eigen::Vector3d origin;
        const auto world = depth::PointsInWorld(set.points[k], set.T_body_rect[k], set.T_world_body, mo.max_range_m, &origin);
        points += world.size();
        if (tsdf) {
          volume.Integrate(world, origin);
        } else {
          for (const auto& p : world) voxels.Add(p);
        }
      }
    }
    out = tsdf ? volume.ExtractSurface().points.size() : voxels.Cloud(static_cast<size_t>(mo.min_voxel_points)).points.size();
  }
  state.counters["frame_sets"] = static_cast<double>(in.sets.size());
  state.counters["points_per_frame_set"] = static_cast<double>(points) / (state.iterations() * in.sets.size());
  state.counters["cloud_points"] = static_cast<double>(out);
  state.SetLabel(tsdf ? "20 frame sets into a new TSDF (5 cm, +-25 cm)" : "the same points, voxel centroids (baseline)");
}

void BM_FusionVoxelBaseline(benchmark::State& state) { Fuse(state, false); }
void BM_FusionTsdf(benchmark::State& state) { Fuse(state, true); }

void BM_DepthOneThreadBaseline(benchmark::State& state) { RunKernel(state, 1); }
void BM_DepthFrameSet(benchmark::State& state) { RunKernel(state, 0); }

BENCHMARK(BM_DepthOneThreadBaseline)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_DepthFrameSet)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_FusionVoxelBaseline)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_FusionTsdf)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  const auto runs = omni::bench::RunAndCollect(&argc, argv);
  double base = 0, fusion_base = 0;
  for (const auto& r : runs) {
    if (r.run_name.function_name == "BM_DepthOneThreadBaseline") base = r.GetAdjustedRealTime();
    if (r.run_name.function_name == "BM_FusionVoxelBaseline") fusion_base = r.GetAdjustedRealTime();
  }
  const auto is_fusion = [](const auto& r) { return r.run_name.function_name.rfind("BM_Fusion", 0) == 0; };
  std::printf(
      "\n| kernel | ms / frame set | frame sets / s | remap ms/pair | disparity ms/pair | cloud ms/pair | vs 1-thread baseline |\n"
      "|---|---:|---:|---:|---:|---:|---:|\n");
  for (const auto& r : runs) {
    if (is_fusion(r)) continue;
    const double ms = r.GetAdjustedRealTime();
    auto c = [&](const char* k) { return r.counters.count(k) ? static_cast<double>(r.counters.at(k)) : 0.0; };
    std::printf("| %s | %.1f | %.1f | %.2f | %.2f | %.2f | %.2fx |\n", r.report_label.c_str(), ms, 1000.0 / ms, c("remap_ms_per_pair"),
                c("disparity_ms_per_pair"), c("cloud_ms_per_pair"), base > 0 ? ms / base : 0.0);
  }
  bool header = false;
  for (const auto& r : runs) {
    if (!is_fusion(r)) continue;
    if (!header) {
      std::printf("\n| fusion (one thread) | ms / frame set | points / frame set | cloud points | vs voxel centroids |\n|---|---:|---:|---:|---:|\n");
      header = true;
    }
    const double sets = r.counters.count("frame_sets") ? static_cast<double>(r.counters.at("frame_sets")) : 1.0;
    const double ms = r.GetAdjustedRealTime();
    std::printf("| %s | %.2f | %.0f | %.0f | %.2fx |\n", r.report_label.c_str(), ms / sets, static_cast<double>(r.counters.at("points_per_frame_set")),
                static_cast<double>(r.counters.at("cloud_points")), fusion_base > 0 ? ms / fusion_base : 0.0);
  }
  return 0;
}
