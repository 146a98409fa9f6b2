#pragma once
// Parameter sweeps: a sweep file names logs (paths or globs, each with its ground truth), steps
// (vio, depth, eval), a base config per step and a grid of option overrides. It expands to one
// job per log x parameter combination; each job gets a folder with its merged configs and the
// exact command lines it runs. Everything is checked before anything runs: unknown option keys,
// empty grids, missing logs or configs, values the options reject.
//
//   name: window_sweep                  # optional, names the Slurm jobs
//   logs:
//     - log: flights/*.mcap             # path or glob, relative to the sweep file
//       ground_truth: "{dir}/{stem}.gt.tum"   # {dir}, {stem}: the log's folder and name
//       cloud_ground_truth: "{dir}/{stem}.ply"  # optional: for `eval` of the depth cloud
//   steps: [vio, eval]                  # any of vio, depth, eval, in this order
//   vio:   {config: vio.yaml, cameras: "0,1,2,3"}
//   depth: {config: depth.yaml, every: 2}
//   eval:  {align: se3, rpe_delta_m: 1.0}
//   grid:
//     vio.frontend.max_features: [50, 100]   # any documented option (see --dump-config);
//     vio.max_features: [50, 100]            # a leaf name that is unique is enough;
//     vio.cameras: ["0,1", "0,1,2,3"]        # and the step arguments cameras / every.
//   slurm: {partition: debug, time: "01:00:00", mem: 4G, cpus_per_task: 1, max_concurrent: 8}
#include <string>
#include <utility>
#include <vector>

#include "omni/core/status.h"

namespace omni::batch {

struct SweepLog {
  std::string log;                 // Absolute path.
  std::string ground_truth;        // Absolute; empty: none (no trajectory evaluation).
  std::string cloud_ground_truth;  // Absolute; empty: none (no cloud evaluation).
};

struct SlurmOptions {
  std::string partition;  // Empty: the cluster's default.
  std::string time = "01:00:00";
  std::string mem = "4G";
  int cpus_per_task = 1;
  int max_concurrent = 0;  // --array=...%M; 0: no limit.
};

// One override: a step ("vio", "depth"), a key (a config path such as "frontend.max_features",
// or a step argument: "cameras", "every") and its values as YAML text.
struct GridAxis {
  std::string step;
  std::string key;
  bool is_argument = false;         // A command-line argument rather than a config option.
  std::string name;                 // As written in the sweep ("vio.max_features").
  std::vector<std::string> values;  // YAML scalars / flow text.
};

struct Sweep {
  std::string path;  // The sweep file (absolute).
  std::string name;
  std::vector<SweepLog> logs;
  std::vector<std::string> steps;        // "vio", "depth", "eval".
  std::string vio_config, depth_config;  // Base configs (absolute; empty: defaults).
  std::string vio_cameras;               // Empty: all.
  int depth_every = 1;
  std::string eval_align = "se3";
  double rpe_delta_m = 1.0;
  std::vector<GridAxis> grid;
  SlurmOptions slurm;
  bool HasStep(const std::string& s) const;
};

struct Job {
  int index = 0;
  std::string name;  // Folder name: "007_flight3_p2".
  int log_index = 0;
  int param_set = 0;                                        // Index into the grid's combinations.
  std::vector<std::pair<std::string, std::string>> params;  // Axis name -> value (YAML text).
};

// Reads and checks a sweep file (every log, config and grid key).
Result<Sweep> LoadSweep(const std::string& path);

// Logs x the grid's cartesian product (the first axis varies slowest).
std::vector<Job> ExpandJobs(const Sweep& sweep);

// What WritePlan did to an existing DIR's plan: jobs the same as before (name and fingerprint:
// commands and merged configs) keep their results; changed or new ones lose theirs (they run
// again); jobs of the old plan that the sweep no longer has keep their folders, out of the plan.
struct PlanUpdate {
  bool existed = false;
  int unchanged = 0, changed = 0, added = 0, removed = 0;
  std::string ToText() const;  // "" for a new plan or an unchanged one.
};

// Writes DIR/plan.json and each job's folder (merged configs, job.json with the command lines,
// commands.sh), checking every merged config against the options. Over an existing DIR (the sweep
// rerun, possibly edited) the jobs whose inputs changed are reset (PlanUpdate), the others resume.
// `omni_exe`: the omni executable the jobs run.
Status WritePlan(const Sweep& sweep, const std::vector<Job>& jobs, const std::string& dir, const std::string& omni_exe, PlanUpdate* update = nullptr);

}  // namespace omni::batch
