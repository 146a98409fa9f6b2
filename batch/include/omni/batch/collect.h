#pragma once
// Every job's results of a sweep in one table (per log x parameter set: ATE RMSE, RPE, cloud
// bias, run time, state), written as Markdown, CSV and a self-contained HTML report that ranks
// the parameter sets and plots ATE per parameter value.
#include <string>

#include "omni/batch/runner.h"
#include "omni/core/status.h"

namespace omni::batch {

struct CollectSummary {
  int jobs = 0, ok = 0, failed = 0, other = 0;
  std::string markdown;  // The table.
  std::string csv_path, markdown_path, html_path;
};

// Writes DIR/results.csv, DIR/results.md and DIR/report.html.
Result<CollectSummary> Collect(const Plan& plan);

}  // namespace omni::batch
