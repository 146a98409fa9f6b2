// omni batch run SWEEP.yaml --out DIR [--jobs N | --slurm [--wait]] [--rerun-failed]
// omni batch status DIR | cancel DIR | collect DIR | job DIR --index I
#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <functional>
#include <iostream>
#include <thread>

#include <fmt/format.h>

#include "command_table.h"
#include "commands.h"
#include "omni/batch/collect.h"
#include "omni/batch/runner.h"
#include "omni/batch/sweep.h"
#include "omni/core/data_files.h"
#include "omni/core/logging.h"
#include "progress.h"
#include "signals.h"

namespace omni::apps {
namespace {

void PrintStates(const batch::Plan& plan, const std::vector<batch::JobOutcome>& states) {
  std::map<batch::JobState, int> count;
  for (const auto& s : states) ++count[s.state];
  std::string counts;
  for (const auto& [st, n] : count) counts += fmt::format("{}{} {}", counts.empty() ? "" : ", ", n, batch::ToString(st));
  std::cout << fmt::format("{}: {} jobs: {}\n", plan.dir, plan.jobs.size(), counts);
  for (size_t i = 0; i < states.size(); ++i) {
    if (states[i].state == batch::JobState::kOk) continue;
    std::cout << fmt::format("  {:<40} {}{}{}\n", plan.jobs[i].name, batch::ToString(states[i].state),
                             states[i].slurm_state.empty() ? "" : " (slurm " + states[i].slurm_state + ")",
                             states[i].error.empty() ? "" : ": " + states[i].error);
  }
}

using Fail = std::function<void(const Status&)>;

// A failure's message, and its exit code: 130 where it was stopped (Ctrl-C), else 1.
Fail FailWith(int* exit_code) {
  return [exit_code](const Status& s) {
    LogError("{}", s.message());
    *exit_code = s.code() == StatusCode::kCancelled ? kExitInterrupted : kExitError;
  };
}

struct RunArgs {
  std::string sweep, out;
  int jobs = 1;
  bool slurm = false, wait = false, rerun_failed = false, dry_run = false;
  std::string partition, time, mem;
  int cpus_per_task = 0, max_concurrent = -1;
};

// --slurm: one job array over `todo`; with --wait, followed until every task has a result
// (*followed: whether it was, so that the caller reports the states).
Status RunOnSlurm(const RunArgs& ra, const batch::Plan& plan, const std::vector<int>& todo, bool* followed) {
  *followed = false;
  Result<std::string> id = batch::SubmitSlurm(plan, todo);
  if (!id.ok()) return id.status();
  std::cout << fmt::format("submitted Slurm job array {} ({} tasks); omni batch status {}\n", *id, todo.size(), plan.dir);
  if (!ra.wait) return Status::Ok();
  CatchStopSignals();
  ProgressBar bar("batch");
  int unknown_polls = 0;
  while (!StopRequested()) {
    Result<std::vector<batch::JobOutcome>> st = batch::JobStates(plan);
    if (!st.ok()) return st.status();
    int done = 0, active = 0;
    for (int i : todo) {
      const auto state = (*st)[i].state;
      if (state == batch::JobState::kPending || state == batch::JobState::kRunning)
        ++active;
      else if (state != batch::JobState::kNotRun)
        ++done;
    }
    bar.Update(static_cast<double>(done) / todo.size(), fmt::format("{} done, {} queued or running", done, active));
    if (active == 0 && done == static_cast<int>(todo.size())) break;
    // Tasks neither queued, running nor finished for half a minute: Slurm lost them.
    unknown_polls = active == 0 ? unknown_polls + 1 : 0;
    if (unknown_polls > 30) {
      bar.Finish();
      return (FailedPreconditionError(fmt::format("{} tasks are unknown to Slurm and have no result (omni batch status {})", todo.size() - done, plan.dir)));
    }
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
  bar.Finish();
  if (StopRequested()) return CancelledError("stopped waiting (the Slurm jobs go on; omni batch cancel " + plan.dir + " stops them)");
  *followed = true;
  return Status::Ok();
}

// Locally, on --jobs worker processes with a progress bar.
Status RunLocally(const RunArgs& ra, const batch::Plan& plan, const std::vector<int>& todo) {
  CatchStopSignals();
  ProgressBar bar("batch");
  batch::PoolOptions po;
  po.workers = ra.jobs;
  po.cancel = &StopRequested();
  po.progress = [&](const batch::PoolProgress& p) {
    bar.Update(p.total ? static_cast<double>(p.done) / p.total : 1, fmt::format("{}/{} done, {} failed, {} running", p.done, p.total, p.failed, p.running));
  };
  Result<batch::PoolSummary> r = batch::RunLocalPool(plan, todo, po);
  bar.Finish();
  if (!r.ok()) return r.status();
  std::cout << fmt::format("{} jobs ran: {} ok, {} failed ({} skipped as finished)\n", r->ran, r->ok, r->failed, r->skipped);
  return Status::Ok();
}

// omni batch run SWEEP.yaml --out DIR [--jobs N | --slurm [--wait]] [--rerun-failed] [--dry-run]
void AddRun(CLI::App* batch_cmd, int* exit_code) {
  const Fail fail = FailWith(exit_code);
  auto ra = std::make_shared<RunArgs>();
  CLI::App* run = batch_cmd->add_subcommand("run", "Expand a sweep into jobs (log x parameter set) and run them; finished jobs are skipped");
  run->add_option("sweep", ra->sweep, "sweep file (YAML: logs, steps, configs, grid; every key: docs/reference/sweep-schema.md)")->required();
  run->add_option("--out", ra->out, "sweep folder (jobs/, plan.json, results)")->required();
  run->add_option("--jobs,-j", ra->jobs, "local worker processes");
  run->add_flag("--slurm", ra->slurm, "submit one sbatch job array instead of running locally");
  run->add_flag("--wait", ra->wait, "with --slurm: wait until every task has finished");
  run->add_flag("--rerun-failed", ra->rerun_failed, "run failed jobs again (ok jobs are always skipped)");
  run->add_flag("--dry-run", ra->dry_run, "check the sweep and write the plan and job folders, run nothing");
  run->add_option("--partition", ra->partition, "Slurm partition (overrides the sweep's slurm.partition)");
  run->add_option("--time", ra->time, "Slurm time limit per task, e.g. 00:30:00");
  run->add_option("--mem", ra->mem, "Slurm memory per task, e.g. 4G");
  run->add_option("--cpus-per-task", ra->cpus_per_task, "Slurm CPUs per task");
  run->add_option("--max-concurrent", ra->max_concurrent, "Slurm array concurrency limit (%M; 0: none)");
  run->callback([=] {
    Result<batch::Sweep> sweep = batch::LoadSweep(ra->sweep);
    if (!sweep.ok()) return fail(sweep.status());
    if (!ra->partition.empty()) sweep->slurm.partition = ra->partition;
    if (!ra->time.empty()) sweep->slurm.time = ra->time;
    if (!ra->mem.empty()) sweep->slurm.mem = ra->mem;
    if (ra->cpus_per_task > 0) sweep->slurm.cpus_per_task = ra->cpus_per_task;
    if (ra->max_concurrent >= 0) sweep->slurm.max_concurrent = ra->max_concurrent;
    const std::vector<batch::Job> jobs = batch::ExpandJobs(*sweep);
    batch::PlanUpdate update;
    Status s = batch::WritePlan(*sweep, jobs, ra->out, OmniCommandPath(), &update);
    if (!s.ok()) return fail(s);
    if (const std::string changed = update.ToText(); !changed.empty()) std::cout << changed << "\n";
    Result<batch::Plan> plan = batch::LoadPlan(ra->out);
    if (!plan.ok()) return fail(plan.status());
    const std::vector<int> todo = batch::PendingJobs(*plan, ra->rerun_failed);
    const size_t sets = jobs.size() / sweep->logs.size();
    std::cout << fmt::format("sweep {}: {} log{} x {} parameter set{} = {} jobs in {}; {} to run\n", sweep->name, sweep->logs.size(),
                             sweep->logs.size() == 1 ? "" : "s", sets, sets == 1 ? "" : "s", jobs.size(), plan->dir, todo.size());
    if (ra->dry_run || todo.empty()) return;
    bool followed = true;
    s = ra->slurm ? RunOnSlurm(*ra, *plan, todo, &followed) : RunLocally(*ra, *plan, todo);
    if (!s.ok()) return fail(s);
    if (!followed) return;
    Result<std::vector<batch::JobOutcome>> st = batch::JobStates(*plan);
    if (!st.ok()) return fail(st.status());
    PrintStates(*plan, *st);
    for (const auto& o : *st) {
      if (o.state != batch::JobState::kOk) *exit_code = 1;
    }
    if (*exit_code) LogError("some jobs did not succeed (omni batch run --rerun-failed retries them)");
  });
}

// omni batch status|cancel|collect DIR: a sweep folder's plan, then the action.
void AddDirCommands(CLI::App* batch_cmd, int* exit_code) {
  const Fail fail = FailWith(exit_code);
  auto add_dir_command = [&](const char* name, const char* doc, std::function<Status(const batch::Plan&)> action) {
    auto dir = std::make_shared<std::string>();
    CLI::App* c = batch_cmd->add_subcommand(name, doc);
    c->add_option("dir", *dir, "sweep folder")->required();
    c->callback([=] {
      Result<batch::Plan> plan = batch::LoadPlan(*dir);
      const Status s = plan.ok() ? action(*plan) : plan.status();
      if (!s.ok()) fail(s);
    });
  };
  add_dir_command("status", "Every job's state (result files, squeue / scontrol / sacct)", [](const batch::Plan& plan) -> Status {
    OMNI_ASSIGN_OR_RETURN(std::vector<batch::JobOutcome> st, batch::JobStates(plan));
    PrintStates(plan, st);
    return Status::Ok();
  });
  add_dir_command("cancel", "Cancel a sweep's Slurm jobs or local pool; unfinished jobs are reported as cancelled", [](const batch::Plan& plan) -> Status {
    OMNI_ASSIGN_OR_RETURN(int n, batch::CancelSweep(plan));
    std::cout << fmt::format("cancelled {} unfinished jobs of {}\n", n, plan.dir);
    return Status::Ok();
  });
  add_dir_command("collect", "Every job's results in one table: results.md, results.csv, report.html", [](const batch::Plan& plan) -> Status {
    OMNI_ASSIGN_OR_RETURN(batch::CollectSummary c, batch::Collect(plan));
    std::cout << c.markdown
              << fmt::format("\n{} jobs: {} ok, {} failed, {} other\nwrote {}, {}, {}\n", c.jobs, c.ok, c.failed, c.other, c.markdown_path, c.csv_path,
                             c.html_path);
    return Status::Ok();
  });
}

// omni batch job DIR --index I
void AddJob(CLI::App* batch_cmd, int* exit_code) {
  const Fail fail = FailWith(exit_code);
  struct JobArgs {
    std::string dir;
    int index = -1;
  };
  auto ja = std::make_shared<JobArgs>();
  CLI::App* job = batch_cmd->add_subcommand("job", "Run one job of a planned sweep (what local workers and Slurm array tasks run)");
  job->add_option("dir", ja->dir, "sweep folder")->required();
  job->add_option("--index", ja->index, "job index (Slurm: $SLURM_ARRAY_TASK_ID)")->required();
  job->callback([=] {
    CatchStopSignals();
    Result<batch::JobState> st = batch::RunJob(ja->dir, ja->index, &StopRequested());
    if (!st.ok()) return fail(st.status());
    if (*st == batch::JobState::kCancelled)
      *exit_code = kExitInterrupted;
    else if (*st != batch::JobState::kOk)
      *exit_code = 1;
  });
}

}  // namespace

void RegisterBatchCommands(CLI::App& app, int* exit_code) {
  CLI::App* batch_cmd = app.add_subcommand("batch", std::string(CommandSummary("batch")));
  batch_cmd->require_subcommand(1);
  AddRun(batch_cmd, exit_code);
  AddDirCommands(batch_cmd, exit_code);
  AddJob(batch_cmd, exit_code);
}

}  // namespace omni::apps
