#include "omni/batch/runner.h"

#include <signal.h>
#include <unistd.h>

#include <chrono>
#include <ctime>
#include <filesystem>
#include <set>
#include <sstream>
#include <thread>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "omni/core/file_util.h"
#include "process_internal.h"

namespace omni::batch {
namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

const char* ToString(JobState s) {
  switch (s) {
    case JobState::kNotRun:
      return "not run";
    case JobState::kPending:
      return "pending";
    case JobState::kRunning:
      return "running";
    case JobState::kOk:
      return "ok";
    case JobState::kFailed:
      return "failed";
    case JobState::kCancelled:
      return "cancelled";
  }
  return "?";
}

namespace {

Result<json> ReadJson(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(std::string text, ReadFileToString(path));
  json j = json::parse(text, nullptr, false);
  if (j.is_discarded()) return ParseError(path + ": not valid JSON");
  return j;
}

std::string Hostname() {
  char h[256] = {0};
  gethostname(h, sizeof(h) - 1);
  return h;
}

bool Alive(pid_t pid) { return pid > 0 && (kill(pid, 0) == 0 || errno == EPERM); }

// The last line of a step's log that says what went wrong ("[error] ..." from the logging
// facade, or "Error"/"error" from anything else), else its last line.
std::string LastError(const std::string& log_path) {
  Result<std::string> text = ReadFileToString(log_path);
  if (!text.ok()) return "";
  std::istringstream in(*text);
  std::string line, last, error;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    last = line;
    if (line.find("rror") != std::string::npos) error = line;
  }
  return error.empty() ? last : error;
}

std::string Now() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

JobState StateFromString(const std::string& s) {
  if (s == "ok") return JobState::kOk;
  if (s == "failed") return JobState::kFailed;
  if (s == "cancelled") return JobState::kCancelled;
  return JobState::kNotRun;
}

// Slurm's state names (squeue %T, scontrol JobState, sacct State).
JobState FromSlurm(const std::string& s) {
  if (s == "PENDING" || s == "CONFIGURING" || s == "REQUEUED" || s == "SUSPENDED") return JobState::kPending;
  if (s == "RUNNING" || s == "COMPLETING") return JobState::kRunning;
  if (s.rfind("CANCELLED", 0) == 0) return JobState::kCancelled;
  if (s == "COMPLETED") return JobState::kOk;  // Only meaningful with a result (checked by the caller).
  return JobState::kFailed;                    // FAILED, TIMEOUT, NODE_FAIL, OUT_OF_MEMORY, ...
}

struct Submission {
  std::string job_id;
  std::vector<int> tasks;
};

std::vector<Submission> Submissions(const Plan& plan) {
  std::vector<Submission> out;
  Result<json> j = ReadJson(plan.dir + "/slurm/submissions.json");
  if (!j.ok()) return out;
  for (const auto& s : *j) out.push_back({s.value("job_id", ""), s.value("tasks", std::vector<int>())});
  return out;
}

// Array task -> Slurm state of one submission: squeue for queued and running tasks, scontrol for
// recently finished ones, sacct (where accounting runs) for older ones; the later sources are
// asked only while some of the submission's num_tasks are still unknown.
std::map<int, std::string> SlurmTaskStates(const std::string& job_id, size_t num_tasks) {
  std::map<int, std::string> states;
  if (Result<std::string> q = CaptureProcess({"/usr/bin/env", "squeue", "-h", "-r", "-j", job_id, "-o", "%K %T"}); q.ok()) {
    std::istringstream in(*q);
    std::string task, state;
    while (in >> task >> state) {
      if (task.find_first_not_of("0123456789") == std::string::npos) states[std::stoi(task)] = state;
    }
  }
  if (states.size() >= num_tasks) return states;  // All queued or running: squeue said everything.
  if (Result<std::string> c = CaptureProcess({"/usr/bin/env", "scontrol", "-o", "show", "job", job_id}); c.ok()) {
    std::istringstream in(*c);
    std::string line;
    while (std::getline(in, line)) {
      auto field = [&](const std::string& key) {
        const size_t p = line.find(" " + key + "=");
        if (p == std::string::npos) return std::string();
        const size_t b = p + key.size() + 2, e = line.find(' ', b);
        return line.substr(b, e == std::string::npos ? std::string::npos : e - b);
      };
      const std::string task = field("ArrayTaskId"), state = field("JobState");
      if (!task.empty() && task.find_first_not_of("0123456789") == std::string::npos && !states.count(std::stoi(task))) states[std::stoi(task)] = state;
    }
  }
  if (states.size() >= num_tasks) return states;
  if (Result<std::string> a = CaptureProcess({"/usr/bin/env", "sacct", "-n", "-P", "-X", "-j", job_id, "--format=JobID,State"}); a.ok()) {
    std::istringstream in(*a);
    std::string line;
    while (std::getline(in, line)) {
      const size_t us = line.find('_'), bar = line.find('|');
      if (us == std::string::npos || bar == std::string::npos || bar < us) continue;
      const std::string task = line.substr(us + 1, bar - us - 1);
      std::string state = line.substr(bar + 1);
      state = state.substr(0, state.find(' '));  // "CANCELLED by 0".
      if (!task.empty() && task.find_first_not_of("0123456789") == std::string::npos && !states.count(std::stoi(task))) states[std::stoi(task)] = state;
    }
  }
  return states;
}

}  // namespace

Result<Plan> LoadPlan(const std::string& dir_in) {
  const std::string dir = fs::absolute(dir_in).lexically_normal().string();
  if (!fs::exists(dir + "/plan.json")) return NotFoundError(dir + " is not a sweep folder (no plan.json; make one with omni batch run)");
  OMNI_ASSIGN_OR_RETURN(json j, ReadJson(dir + "/plan.json"));
  Plan p;
  p.dir = dir;
  try {
    p.sweep_path = j.at("sweep").get<std::string>();
    p.name = j.at("name").get<std::string>();
    p.omni_exe = j.at("omni").get<std::string>();
    p.axes = j.at("axes").get<std::vector<std::string>>();
    const json& s = j.at("slurm");
    p.slurm.partition = s.at("partition").get<std::string>();
    p.slurm.time = s.at("time").get<std::string>();
    p.slurm.mem = s.at("mem").get<std::string>();
    p.slurm.cpus_per_task = s.at("cpus_per_task").get<int>();
    p.slurm.max_concurrent = s.at("max_concurrent").get<int>();
    for (const json& jj : j.at("jobs")) {
      PlannedJob pj;
      pj.index = jj.at("index").get<int>();
      pj.name = jj.at("name").get<std::string>();
      pj.dir = dir + "/jobs/" + pj.name;
      pj.log = jj.at("log").get<std::string>();
      pj.param_set = jj.at("param_set").get<int>();
      for (const json& kv : jj.at("params")) pj.params.push_back({kv.at(0).get<std::string>(), kv.at(1).get<std::string>()});
      p.jobs.push_back(pj);
    }
  } catch (const json::exception& e) {
    return ParseError(dir + "/plan.json: " + e.what());
  }
  return p;
}

Result<JobOutcome> ReadOutcome(const PlannedJob& job) {
  JobOutcome o;
  const std::string path = job.dir + "/result.json";
  if (!fs::exists(path)) return o;
  OMNI_ASSIGN_OR_RETURN(json j, ReadJson(path));
  o.state = StateFromString(j.value("status", ""));
  o.error = j.value("error", "");
  o.run_time_s = j.value("run_time_s", 0.0);
  if (j.contains("metrics")) {
    for (const auto& [k, v] : j["metrics"].items()) {
      if (v.is_number()) o.metrics[k] = v.get<double>();
    }
  }
  return o;
}

Result<JobState> RunJob(const std::string& dir, int index, const std::atomic<bool>* cancel) {
  OMNI_ASSIGN_OR_RETURN(Plan plan, LoadPlan(dir));
  if (index < 0 || index >= static_cast<int>(plan.jobs.size())) {
    return InvalidArgumentError(fmt::format("job index {} is not in {} (0..{})", index, plan.dir, plan.jobs.size() - 1));
  }
  const PlannedJob& job = plan.jobs[index];
  OMNI_ASSIGN_OR_RETURN(json spec, ReadJson(job.dir + "/job.json"));
  // A previous result goes first: until this run ends, the job has none.
  std::error_code ec;
  fs::remove(job.dir + "/result.json", ec);
  // So are the evaluations' results: the metrics are this run's only.
  for (const char* m : {"/ate.json", "/rpe.json", "/cloud.json"}) fs::remove(job.dir + m, ec);
  OMNI_RETURN_IF_ERROR(WriteFileAtomically(job.dir + "/running.json", json({{"host", Hostname()}, {"pid", getpid()}, {"started", Now()}}).dump() + "\n"));
  const auto t0 = std::chrono::steady_clock::now();
  json result;
  result["job"] = job.name;
  result["started"] = Now();
  result["host"] = Hostname();
  if (const char* id = std::getenv("SLURM_JOB_ID")) result["slurm_job_id"] = id;
  json steps = json::array();
  JobState state = JobState::kOk;
  std::string error;
  for (const json& c : spec.at("commands")) {
    const std::string step = c.at("step").get<std::string>();
    // After a failure only the other evaluations run (each reads what the earlier steps wrote,
    // not the failed one's result): a failed RPE keeps the job's ATE and cloud figures.
    const bool is_eval = step.rfind("eval", 0) == 0;
    if (state == JobState::kFailed && !is_eval) break;
    const std::vector<std::string> argv = c.at("argv").get<std::vector<std::string>>();
    const std::string log = job.dir + "/" + c.at("log").get<std::string>();
    const auto ts = std::chrono::steady_clock::now();
    Result<int> rc = RunProcess(argv, log, cancel);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - ts).count();
    steps.push_back({{"step", step}, {"exit", rc.ok() ? *rc : -1}, {"seconds", secs}, {"log", log}});
    if (cancel && cancel->load()) {
      state = JobState::kCancelled;
      error = step + " cancelled";
      break;
    }
    if (!rc.ok() || *rc != 0) {
      const std::string why = rc.ok() ? fmt::format("{} exited with {}: {}", step, *rc, LastError(log)) : step + ": " + rc.status().message();
      error += (error.empty() ? "" : "; ") + why;
      state = JobState::kFailed;
      if (!is_eval) break;
    }
  }
  // What the steps that finished wrote, also for a failed job (a failed RPE step keeps the ATE).
  json metrics = json::object();
  if (state != JobState::kCancelled) {
    auto read = [&](const std::string& file, const std::vector<std::pair<std::string, std::vector<std::string>>>& fields) -> Status {
      if (!fs::exists(job.dir + "/" + file)) return Status::Ok();
      OMNI_ASSIGN_OR_RETURN(json m, ReadJson(job.dir + "/" + file));
      for (const auto& [name, path] : fields) {
        const json* v = &m;
        for (const auto& p : path) v = v->contains(p) ? &(*v)[p] : nullptr;
        if (v && v->is_number()) metrics[name] = v->get<double>();
      }
      return Status::Ok();
    };
    Status s = read("ate.json", {{"ate_rmse_m", {"translation", "rmse"}}, {"ate_rot_rmse_deg", {"rotation_deg", "rmse"}}, {"length_m", {"length_m"}}});
    if (s.ok()) s = read("rpe.json", {{"rpe_rmse_m", {"translation", "rmse"}}, {"rpe_rot_rmse_deg", {"rotation_deg", "rmse"}}});
    if (s.ok())
      s = read("cloud.json", {{"cloud_bias_median_m", {"bias", "median"}},
                              {"cloud_accuracy_median_m", {"accuracy", "median"}},
                              {"cloud_completeness", {"completeness", "fraction"}}});
    if (!s.ok()) state = JobState::kFailed, error += (error.empty() ? "" : "; ") + ("results: " + s.message());
  }
  result["status"] = ToString(state);
  result["error"] = error;
  result["run_time_s"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  result["steps"] = steps;
  result["metrics"] = metrics;
  result["finished"] = Now();
  OMNI_RETURN_IF_ERROR(WriteFileAtomically(job.dir + "/result.json", result.dump(2) + "\n"));
  fs::remove(job.dir + "/running.json", ec);
  return state;
}

std::vector<int> PendingJobs(const Plan& plan, bool rerun_failed) {
  // Jobs still queued or running (Slurm, or a live local worker) are not submitted again.
  Result<std::vector<JobOutcome>> states = JobStates(plan);
  std::vector<int> out;
  for (const PlannedJob& j : plan.jobs) {
    Result<JobOutcome> o = ReadOutcome(j);
    const JobState s = o.ok() ? o->state : JobState::kNotRun;
    if (s == JobState::kOk || (s == JobState::kFailed && !rerun_failed)) continue;
    if (states.ok()) {
      const JobState live = (*states)[j.index].state;
      if (live == JobState::kPending || live == JobState::kRunning) continue;
    }
    out.push_back(j.index);
  }
  return out;
}

Result<PoolSummary> RunLocalPool(const Plan& plan, const std::vector<int>& todo, const PoolOptions& o) {
  if (o.workers < 1) return InvalidArgumentError("--jobs must be >= 1");
  PoolSummary sum;
  sum.skipped = static_cast<int>(plan.jobs.size() - todo.size());
  const std::string pid_file = plan.dir + "/pool.pid";
  OMNI_RETURN_IF_ERROR(WriteFileAtomically(pid_file, std::to_string(getpid()) + "\n"));
  std::map<pid_t, int> running;  // pid -> job index.
  size_t next = 0;
  PoolProgress prog;
  prog.total = static_cast<int>(todo.size());
  auto finish = [&](int index) {
    Result<JobOutcome> out = ReadOutcome(plan.jobs[index]);
    const JobState s = out.ok() ? out->state : JobState::kFailed;
    ++sum.ran;
    if (s == JobState::kOk)
      ++sum.ok;
    else if (s == JobState::kCancelled)
      ++sum.cancelled;
    else
      ++sum.failed, ++prog.failed;  // Includes a worker that died without a result.
    ++prog.done;
  };
  Status error;
  while ((next < todo.size() || !running.empty())) {
    const bool cancelled = o.cancel && o.cancel->load();
    while (!cancelled && error.ok() && next < todo.size() && static_cast<int>(running.size()) < o.workers) {
      const PlannedJob& j = plan.jobs[todo[next]];
      Result<pid_t> pid =
          internal::Spawn({plan.omni_exe, "batch", "job", plan.dir, "--index", std::to_string(j.index)}, j.dir + "/job.log", j.dir + "/job.log");
      if (!pid.ok()) {
        error = pid.status();
        break;
      }
      running[*pid] = j.index;
      ++next;
    }
    if (cancelled || !error.ok()) {
      for (auto& [pid, index] : running) {
        internal::Terminate(pid);
        finish(index);
      }
      running.clear();
      break;
    }
    for (auto it = running.begin(); it != running.end();) {
      if (internal::TryWait(it->first)) {
        finish(it->second);
        it = running.erase(it);
      } else {
        ++it;
      }
    }
    prog.running = static_cast<int>(running.size());
    if (o.progress) o.progress(prog);
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  std::error_code ec;
  fs::remove(pid_file, ec);
  OMNI_RETURN_IF_ERROR(error);
  if (o.cancel && o.cancel->load()) {
    return CancelledError(fmt::format("interrupted: {} of {} jobs finished, {} cancelled; run again to resume", sum.ok + sum.failed, todo.size(),
                                      todo.size() - sum.ok - sum.failed));
  }
  return sum;
}

Result<std::string> SubmitSlurm(const Plan& plan, const std::vector<int>& indices) {
  if (indices.empty()) return InvalidArgumentError("nothing to submit");
  std::error_code ec;
  fs::create_directories(plan.dir + "/slurm", ec);
  std::vector<Submission> subs = Submissions(plan);
  std::string list;
  for (int i : indices) list += (list.empty() ? "" : ",") + std::to_string(i);
  const SlurmOptions& s = plan.slurm;
  std::string script = "#!/bin/bash\n";
  script += fmt::format("# omni batch: sweep '{}' ({}), {} of {} jobs; written by omni batch run --slurm\n", plan.name, plan.sweep_path, indices.size(),
                        plan.jobs.size());
  script += "#SBATCH --job-name=omni-" + plan.name + "\n";
  script += "#SBATCH --array=" + list + (s.max_concurrent > 0 ? "%" + std::to_string(s.max_concurrent) : "") + "\n";
  script += "#SBATCH --output=" + plan.dir + "/slurm/%A_%a.out\n";
  if (!s.partition.empty()) script += "#SBATCH --partition=" + s.partition + "\n";
  script += "#SBATCH --time=" + s.time + "\n";
  script += "#SBATCH --mem=" + s.mem + "\n";
  script += "#SBATCH --cpus-per-task=" + std::to_string(s.cpus_per_task) + "\n";
  script += "exec '" + plan.omni_exe + "' batch job '" + plan.dir + "' --index \"$SLURM_ARRAY_TASK_ID\"\n";
  const std::string path = fmt::format("{}/slurm/array_{}.sh", plan.dir, subs.size());
  OMNI_RETURN_IF_ERROR(WriteFileAtomically(path, script));
  OMNI_ASSIGN_OR_RETURN(std::string out, CaptureProcess({"/usr/bin/env", "sbatch", "--parsable", path}));
  std::string id = out.substr(0, out.find_first_of(";\n"));
  if (id.empty() || id.find_first_not_of("0123456789") != std::string::npos) return InternalError("sbatch printed no job id: " + out);
  subs.push_back({id, indices});
  json j = json::array();
  for (const auto& sb : subs) j.push_back({{"job_id", sb.job_id}, {"tasks", sb.tasks}});
  OMNI_RETURN_IF_ERROR(WriteFileAtomically(plan.dir + "/slurm/submissions.json", j.dump(2) + "\n"));
  return id;
}

Result<std::vector<JobOutcome>> JobStates(const Plan& plan) {
  std::vector<JobOutcome> out;
  // Slurm: the latest submission of each task counts.
  std::map<int, std::pair<std::string, std::string>> slurm;  // task -> (job id, state).
  for (const Submission& s : Submissions(plan)) {
    const auto states = SlurmTaskStates(s.job_id, s.tasks.size());
    for (int t : s.tasks) {
      auto it = states.find(t);
      slurm[t] = {s.job_id, it == states.end() ? "" : it->second};
    }
  }
  std::set<int> cancelled;
  if (Result<json> c = ReadJson(plan.dir + "/cancelled.json"); c.ok()) {
    for (const auto& t : c->value("jobs", std::vector<int>())) cancelled.insert(t);
  }
  for (const PlannedJob& j : plan.jobs) {
    OMNI_ASSIGN_OR_RETURN(JobOutcome o, ReadOutcome(j));
    auto sl = slurm.find(j.index);
    if (sl != slurm.end()) o.slurm_state = sl->second.second;
    if (o.state == JobState::kNotRun) {
      if (sl != slurm.end() && !sl->second.second.empty()) {
        const JobState s = FromSlurm(sl->second.second);
        if (s == JobState::kOk) {
          o.state = JobState::kFailed;
          o.error = "Slurm task ended without a result (see " + plan.dir + "/slurm/" + sl->second.first + "_" + std::to_string(j.index) + ".out)";
        } else {
          o.state = s;
          if (s == JobState::kFailed)
            o.error = "Slurm: " + sl->second.second + " (see " + plan.dir + "/slurm/" + sl->second.first + "_" + std::to_string(j.index) + ".out)";
        }
      } else if (fs::exists(j.dir + "/running.json")) {
        Result<json> r = ReadJson(j.dir + "/running.json");
        if (r.ok() && r->value("host", "") == Hostname() && Alive(r->value("pid", 0)))
          o.state = JobState::kRunning;
        else if (cancelled.count(j.index))
          o.state = JobState::kCancelled;
        else
          o.state = JobState::kFailed, o.error = "interrupted (no result; rerun to resume)";
      } else if (cancelled.count(j.index)) {
        o.state = JobState::kCancelled;
      }
    }
    out.push_back(o);
  }
  return out;
}

Result<int> CancelSweep(const Plan& plan) {
  OMNI_ASSIGN_OR_RETURN(std::vector<JobOutcome> states, JobStates(plan));
  std::vector<int> unfinished;
  for (size_t i = 0; i < states.size(); ++i) {
    if (states[i].state == JobState::kPending || states[i].state == JobState::kRunning) unfinished.push_back(static_cast<int>(i));
  }
  // Recorded first: Slurm forgets finished jobs, the record stays.
  json rec = {{"cancelled", Now()}, {"jobs", unfinished}};
  OMNI_RETURN_IF_ERROR(WriteFileAtomically(plan.dir + "/cancelled.json", rec.dump(2) + "\n"));
  for (const Submission& s : Submissions(plan)) {
    Result<std::string> r = CaptureProcess({"/usr/bin/env", "scancel", s.job_id});
    if (!r.ok()) return r.status().WithContext("scancel " + s.job_id);
  }
  if (Result<std::string> pid = ReadFileToString(plan.dir + "/pool.pid"); pid.ok()) {
    const pid_t p = static_cast<pid_t>(std::atoi(pid->c_str()));
    if (Alive(p)) kill(p, SIGTERM);
  }
  return static_cast<int>(unfinished.size());
}

}  // namespace omni::batch
