#pragma once
// A Google Benchmark reporter that prints the usual console output and also keeps every run, so a
// benchmark's main can end with a Markdown table of ratios against a baseline measured in the
// same run (the machines are shared and noisy: only ratios within one run are meaningful).

#include <benchmark/benchmark.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

namespace omni::bench {

class CollectingReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) {
      if (r.run_type == Run::RT_Iteration && r.iterations > 0 && !r.error_occurred) collected.push_back(r);
    }
  }
  std::vector<Run> collected;
};

// Runs the benchmarks selected on the command line and returns what ran.
inline std::vector<benchmark::BenchmarkReporter::Run> RunAndCollect(int* argc, char** argv) {
  benchmark::Initialize(argc, argv);
  CollectingReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  return reporter.collected;
}

// A camera-like mono8 image: smooth shading, edges and sensor noise (compresses like real frames,
// neither like zeros nor like white noise).
inline std::vector<uint8_t> CameraLikeImage(int width, int height, int cam, int frame) {
  std::vector<uint8_t> img(static_cast<size_t>(width) * height);
  std::mt19937 rng(cam * 1000 + frame);
  std::normal_distribution<float> noise(0.f, 2.f);
  for (int v = 0; v < height; ++v) {
    for (int u = 0; u < width; ++u) {
      const float shade = 90.f + 60.f * std::sin(0.01f * (u + 7 * frame)) * std::cos(0.013f * v);
      const float edges = ((u / 64 + v / 48 + cam) % 3 == 0) ? 40.f : 0.f;
      img[static_cast<size_t>(v) * width + u] = static_cast<uint8_t>(std::clamp(shade + edges + noise(rng), 0.f, 255.f));
    }
  }
  return img;
}

}  // namespace omni::bench
