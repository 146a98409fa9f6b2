#pragma once
// Running a planned sweep (see sweep.h): one job at a time (`omni batch job`, what local workers
// and Slurm array tasks run), a local pool of worker processes, a Slurm job array, job states,
// cancellation.
//
// A job's outcome is DIR/jobs/NAME/result.json, written atomically (temporary file + rename)
// only when the job ends: status ok, failed (with the failing step's error) or cancelled. A job
// without one never finished, so an interrupted run leaves nothing that looks complete. Reruns
// skip ok jobs, and failed ones unless asked to retry them.
#include <atomic>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include "omni/batch/sweep.h"
#include "omni/core/status.h"

namespace omni::batch {

enum class JobState { kNotRun, kPending, kRunning, kOk, kFailed, kCancelled };
const char* ToString(JobState s);

struct PlannedJob {
  int index = 0;
  std::string name, dir;  // dir: absolute.
  std::string log;
  std::vector<std::pair<std::string, std::string>> params;
  int param_set = 0;
};

struct Plan {
  std::string dir, sweep_path, name, omni_exe;
  std::vector<std::string> axes;  // Grid axis names.
  SlurmOptions slurm;
  std::vector<PlannedJob> jobs;
};

Result<Plan> LoadPlan(const std::string& dir);

struct JobOutcome {
  JobState state = JobState::kNotRun;
  std::string error;        // Failed: the failing step and its message.
  double run_time_s = 0;
  std::map<std::string, double> metrics;  // ate_rmse_m, rpe_rmse_m, cloud_bias_median_m, ...
  std::string slurm_state;  // As Slurm reports it, where it does.
};

// Reads result.json (kNotRun when absent).
Result<JobOutcome> ReadOutcome(const PlannedJob& job);

// Runs job `index`'s steps as child processes (each one's output in STEP.log), then writes its
// result.json. `cancel` (may be null) is polled: when set, the running step gets SIGTERM and the
// job ends cancelled. Returns the job's state (a failed step is a result, not an error).
Result<JobState> RunJob(const std::string& dir, int index, const std::atomic<bool>* cancel);

struct PoolProgress {
  int done = 0, total = 0, failed = 0, running = 0;
};
struct PoolOptions {
  int workers = 1;
  const std::atomic<bool>* cancel = nullptr;  // Set: workers get SIGTERM, the pool returns.
  std::function<void(const PoolProgress&)> progress;
};
struct PoolSummary {
  int ran = 0, skipped = 0, ok = 0, failed = 0, cancelled = 0;
};
// The jobs still to run: not ok (failed ones only with rerun_failed), and not queued or running.
std::vector<int> PendingJobs(const Plan& plan, bool rerun_failed);
// Runs the jobs `todo` (PendingJobs) in `workers` processes of `omni batch job` at a time.
Result<PoolSummary> RunLocalPool(const Plan& plan, const std::vector<int>& todo, const PoolOptions& options);

// Submits the pending jobs as one sbatch job array (--array=i,j,k%M); returns the Slurm job id.
// The array script and the submission record are kept under DIR/slurm/.
Result<std::string> SubmitSlurm(const Plan& plan, const std::vector<int>& indices);
// Every job's state: result.json where present, else what Slurm (squeue, scontrol, sacct)
// says about its array task, else a cancellation record, else not run.
Result<std::vector<JobOutcome>> JobStates(const Plan& plan);
// scancel on every submission of DIR, and the unfinished tasks recorded as cancelled; a local
// pool (DIR/pool.pid) gets SIGTERM.
Result<int> CancelSweep(const Plan& plan);

// Runs argv (argv[0] a path) with stdout and stderr to `log_path`; polls `cancel`. Returns the
// exit code (128 + signal when killed).
Result<int> RunProcess(const std::vector<std::string>& argv, const std::string& log_path, const std::atomic<bool>* cancel);
// Runs argv and returns its stdout (for sbatch, squeue, scontrol); errors carry its stderr.
Result<std::string> CaptureProcess(const std::vector<std::string>& argv);

}  // namespace omni::batch
