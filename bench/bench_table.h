#pragma once
// A Google Benchmark reporter that prints the usual console output and also keeps every run, so a
// benchmark's main can end with a Markdown table of ratios against a baseline measured in the
// same run (the machines are shared and noisy: only ratios within one run are meaningful).

#include <benchmark/benchmark.h>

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

}  // namespace omni::bench
