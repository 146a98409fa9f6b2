// Sweep files: expansion into jobs, option keys resolved against the documented options, and bad
// sweeps rejected before anything is written or run; one job run end to end through the real
// `omni` binary (a failing step and a successful one) and the collected table.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "omni/batch/collect.h"
#include "omni/batch/runner.h"
#include "omni/batch/sweep.h"
#include "omni/core/file_util.h"
#include "test_data.h"

namespace omni::batch {
namespace {
namespace fs = std::filesystem;

class SweepTest : public ::testing::Test {
 public:  // RunFirstJob writes its sweep files.
  void SetUp() override {
    dir_ = testing::MakeTempDir();
    // Stand-in logs and ground truth (LoadSweep checks they exist, not what they hold).
    for (const char* n : {"a", "b"}) {
      Write(std::string(n) + ".mcap", "not read by these tests");
      Write(std::string(n) + ".gt.tum", "1.0 0 0 0 0 0 0 1\n");
    }
  }
  void Write(const std::string& name, const std::string& text) { std::ofstream(dir_ + "/" + name) << text; }
  std::string Sweep(const std::string& body) {
    Write("sweep.yaml", body);
    return dir_ + "/sweep.yaml";
  }
  std::string dir_;
};

constexpr char kLogs[] =
    "logs:\n"
    "  - log: '*.mcap'\n"
    "    ground_truth: '{dir}/{stem}.gt.tum'\n";

TEST_F(SweepTest, ExpandsLogsTimesTheGrid) {
  auto s = LoadSweep(Sweep(std::string(kLogs) + "steps: [vio, eval]\n"
                                                "grid:\n"
                                                "  vio.max_features: [50, 100]\n"         // A unique leaf name.
                                                "  vio.estimator.window: [8, 10, 12]\n"   // A full path.
                                                "  vio.cameras: ['0,1', '0,1,2,3']\n"));  // A step argument.
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_EQ(s->logs.size(), 2u);
  EXPECT_EQ(s->logs[0].ground_truth, dir_ + "/a.gt.tum");
  ASSERT_EQ(s->grid.size(), 3u);
  EXPECT_EQ(s->grid[0].key, "frontend.max_features");
  EXPECT_FALSE(s->grid[0].is_argument);
  EXPECT_TRUE(s->grid[2].is_argument);
  const auto jobs = ExpandJobs(*s);
  ASSERT_EQ(jobs.size(), 2u * 2 * 3 * 2);
  // The first axis varies slowest; every combination appears once per log.
  EXPECT_EQ(jobs[0].params[0].second, "50");
  EXPECT_EQ(jobs[11].params[0].second, "100");
  EXPECT_EQ(jobs[1].params[2].second, "0,1,2,3");
  EXPECT_EQ(jobs[12].name, "012_b_p0");
  std::set<std::string> combos;
  for (int i = 0; i < 12; ++i) combos.insert(jobs[i].params[0].second + jobs[i].params[1].second + jobs[i].params[2].second);
  EXPECT_EQ(combos.size(), 12u);

  // The plan: merged configs carry the overrides, commands name them.
  const std::string out = dir_ + "/out";
  ASSERT_TRUE(WritePlan(*s, jobs, out, "/usr/bin/omni").ok());
  auto cfg = ReadFileToString(out + "/jobs/" + jobs[5].name + "/vio.yaml");
  ASSERT_TRUE(cfg.ok());
  EXPECT_NE(cfg->find("max_features: 50"), std::string::npos) << *cfg;
  EXPECT_NE(cfg->find("window: 12"), std::string::npos) << *cfg;
  auto job = ReadFileToString(out + "/jobs/" + jobs[5].name + "/job.json");
  ASSERT_TRUE(job.ok());
  const auto j = nlohmann::json::parse(*job);
  EXPECT_EQ(j["commands"][0]["argv"][1], "vio");
  const auto argv = j["commands"][0]["argv"].get<std::vector<std::string>>();
  EXPECT_NE(std::find(argv.begin(), argv.end(), "0,1,2,3"), argv.end());
  auto plan = LoadPlan(out);
  ASSERT_TRUE(plan.ok()) << plan.status().ToString();
  EXPECT_EQ(plan->jobs.size(), jobs.size());
  EXPECT_EQ(PendingJobs(*plan, false).size(), jobs.size());
  // The same sweep again resumes, changing nothing.
  PlanUpdate same;
  EXPECT_TRUE(WritePlan(*s, jobs, out, "/usr/bin/omni", &same).ok());
  EXPECT_TRUE(same.existed);
  EXPECT_EQ(same.unchanged, static_cast<int>(jobs.size()));
  EXPECT_EQ(same.ToText(), "");
  // Every job finished; then the sweep is edited (the last axis' second value): the 12 jobs that
  // use it lose their results and run again, the other 12 keep theirs.
  for (const Job& job : jobs) {
    std::ofstream(out + "/jobs/" + job.name + "/result.json") << R"({"status": "ok", "metrics": {"ate_rmse_m": 0.01}})";
  }
  auto plan_done = LoadPlan(out);
  ASSERT_TRUE(plan_done.ok());
  EXPECT_EQ(PendingJobs(*plan_done, false).size(), 0u);
  auto s2 = LoadSweep(Sweep(std::string(kLogs) + "steps: [vio, eval]\n"
                                                 "grid:\n"
                                                 "  vio.max_features: [50, 100]\n"
                                                 "  vio.estimator.window: [8, 10, 12]\n"
                                                 "  vio.cameras: ['0,1', '0,2']\n"));
  ASSERT_TRUE(s2.ok()) << s2.status().ToString();
  PlanUpdate up;
  ASSERT_TRUE(WritePlan(*s2, ExpandJobs(*s2), out, "/usr/bin/omni", &up).ok());
  EXPECT_EQ(up.unchanged, 12);
  EXPECT_EQ(up.changed, 12);
  EXPECT_EQ(up.added + up.removed, 0);
  EXPECT_NE(up.ToText().find("12 jobs kept"), std::string::npos) << up.ToText();
  auto plan2 = LoadPlan(out);
  ASSERT_TRUE(plan2.ok());
  const std::vector<int> todo = PendingJobs(*plan2, false);
  ASSERT_EQ(todo.size(), 12u);
  for (int i : todo) EXPECT_EQ(jobs[i].params[2].second, "0,1,2,3") << jobs[i].name;  // Exactly the edited ones.
  auto edited = ReadFileToString(out + "/jobs/" + jobs[1].name + "/job.json");
  ASSERT_TRUE(edited.ok());
  EXPECT_NE(edited->find("\"0,2\""), std::string::npos);
  EXPECT_TRUE(fs::exists(out + "/jobs/" + jobs[0].name + "/result.json"));
  // A folder whose plan.json is not a plan is refused, and left as it was.
  fs::create_directories(dir_ + "/notaplan");
  std::ofstream(dir_ + "/notaplan/plan.json") << "[1, 2]";
  Status d = WritePlan(*s, jobs, dir_ + "/notaplan", "/usr/bin/omni");
  EXPECT_EQ(d.code(), StatusCode::kFailedPrecondition);
  EXPECT_NE(d.message().find("not a sweep plan"), std::string::npos) << d.message();
  EXPECT_FALSE(fs::exists(dir_ + "/notaplan/jobs"));
}

TEST_F(SweepTest, BadSweepsFailBeforeAnythingRuns) {
  struct Case {
    std::string body, expect;
  };
  const std::string steps = "steps: [vio, eval]\n";
  const std::vector<Case> cases = {
      {std::string(kLogs) + steps + "grid:\n  vio.frontend.no_such_option: [1]\n", "unknown option 'vio.frontend.no_such_option'"},
      {std::string(kLogs) + steps + "grid:\n  vio.max_features: []\n", "is empty"},
      {std::string(kLogs) + steps + "grid:\n  depth.backend: [sgbm]\n", "no depth step"},
      {std::string(kLogs) + steps + "grid:\n  vio.huber: [1]\n", "unknown option"},
      {std::string(kLogs) + steps + "grid:\n  max_features: [1]\n", "must start with a step"},
      {"logs:\n  - log: missing_*.mcap\n" + steps, "no log matches 'missing_*.mcap'"},
      {"logs:\n  - log: a.mcap\n    ground_truth: nowhere.tum\n" + steps, "ground_truth of"},
      {"logs:\n  - log: a.mcap\n" + steps, "nothing to evaluate"},
      {std::string(kLogs) + "steps: [eval, vio]\n", "order vio, depth, eval"},
      {std::string(kLogs) + "steps: [vio, fly]\n", "unknown step 'fly'"},
      {std::string(kLogs) + steps + "gird:\n  vio.max_features: [1]\n", "gird"},
      {std::string(kLogs) + steps + "vio: {config: nope.yaml}\n", "nope.yaml"},
      // Six axes of ten values: a million jobs from 300 bytes (found by the options fuzzer).
      {std::string(kLogs) + steps +
           "grid:\n  vio.max_features: [1,2,3,4,5,6,7,8,9,10]\n  vio.min_distance_px: [1,2,3,4,5,6,7,8,9,10]\n"
           "  vio.lk_window_px: [1,2,3,4,5,6,7,8,9,10]\n  vio.lk_levels: [1,2,3,4,5,6,7,8,9,10]\n  vio.window: [1,2,3,4,5,6,7,8,9,10]\n"
           "  vio.max_iterations: [1,2,3,4,5,6,7,8,9,10]\n",
       "more than 10000 jobs"},
      {std::string(kLogs) + steps + "grid:\n  ? [vio.max_features]\n  : [1]\n", "not an option name"},
      {std::string(kLogs) + steps + "grid:\n  vio.cameras: [{a: 1}]\n", "are scalars"},
  };
  for (const Case& c : cases) {
    auto s = LoadSweep(Sweep(c.body));
    ASSERT_FALSE(s.ok()) << c.body;
    EXPECT_NE(s.status().message().find(c.expect), std::string::npos) << "got: " << s.status().message() << "\nfor:\n" << c.body;
    EXPECT_NE(s.status().message().find("sweep.yaml"), std::string::npos) << s.status().message();
  }
  // A value the option rejects is caught when the plan is made, before any job folder exists.
  auto s = LoadSweep(Sweep(std::string(kLogs) + steps + "grid:\n  vio.max_features: [100, 2]\n"));
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  Status w = WritePlan(*s, ExpandJobs(*s), dir_ + "/out_bad", "/usr/bin/omni");
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.message().find("max_features"), std::string::npos) << w.message();
  EXPECT_NE(w.message().find("_p1"), std::string::npos) << w.message();  // Names the job.
  EXPECT_FALSE(fs::exists(dir_ + "/out_bad/plan.json"));
  EXPECT_FALSE(fs::exists(dir_ + "/out_bad/jobs/000_a_p0/job.json"));
  auto t = LoadSweep(Sweep(std::string(kLogs) + steps + "grid:\n  vio.max_features: [lots]\n"));
  ASSERT_TRUE(t.ok());
  EXPECT_FALSE(WritePlan(*t, ExpandJobs(*t), dir_ + "/out_bad2", "/usr/bin/omni").ok());
}

// The sweep `body` planned into `out` and its first job run through the real binary: the job's
// plan and outcome.
void RunFirstJob(SweepTest* t, const std::string& body, const std::string& out, Result<Plan>* plan, Result<JobOutcome>* outcome) {
  auto s = LoadSweep(t->Sweep(body));
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  ASSERT_TRUE(WritePlan(*s, ExpandJobs(*s), out, OMNI_BINARY).ok());
  auto st = RunJob(out, 0, nullptr);
  ASSERT_TRUE(st.ok()) << st.status().ToString();
  *plan = LoadPlan(out);
  ASSERT_TRUE(plan->ok());
  *outcome = ReadOutcome((*plan)->jobs[0]);
  ASSERT_TRUE(outcome->ok());
  EXPECT_EQ((*outcome)->state, *st);
}

// One job through the real binary: a vio step on a file that is not a log fails, the job is
// recorded as failed with the step's message, and collect reports it.
TEST_F(SweepTest, FailedStepIsRecordedWithItsError) {
  const std::string out = dir_ + "/run";
  Result<Plan> plan = NotFoundError("");
  Result<JobOutcome> o = NotFoundError("");
  RunFirstJob(this, "logs:\n  - log: a.mcap\n    ground_truth: a.gt.tum\nsteps: [vio, eval]\n", out, &plan, &o);
  ASSERT_TRUE(o.ok());
  EXPECT_EQ(o->state, JobState::kFailed);
  EXPECT_NE(o->error.find("vio exited with 1"), std::string::npos) << o->error;
  EXPECT_NE(o->error.find("a.mcap"), std::string::npos) << o->error;
  EXPECT_FALSE(fs::exists(plan->jobs[0].dir + "/running.json"));
  EXPECT_TRUE(PendingJobs(*plan, false).empty());
  EXPECT_EQ(PendingJobs(*plan, true).size(), 1u);
  auto c = Collect(*plan);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  EXPECT_EQ(c->failed, 1);
  EXPECT_NE(c->markdown.find("failed: vio exited with 1"), std::string::npos) << c->markdown;
  auto csv = ReadFileToString(out + "/results.csv");
  ASSERT_TRUE(csv.ok());
  EXPECT_NE(csv->find("a,p0,failed"), std::string::npos) << *csv;
  EXPECT_TRUE(fs::exists(out + "/report.html"));
  EXPECT_FALSE(LoadPlan(dir_ + "/nowhere").ok());
  EXPECT_FALSE(RunJob(out, 5, nullptr).ok());  // No such job.
}

// A failed evaluation step keeps what the others measured: an RPE delta longer than half the
// flight fails the eval_rpe step (its message says which delta would fit), and the job's ATE is
// still in its metrics.
TEST_F(SweepTest, AFailedRpeKeepsTheJobsAte) {
  std::string output;
  ASSERT_EQ(testing::RunCommand(std::string(OMNI_BINARY) + " sim --duration 5 --resolution 320x180 --out " + dir_ + "/r.mcap --gt-tum " + dir_ + "/r.gt.tum",
                                &output),
            0)
      << output;
  Result<Plan> plan = NotFoundError("");
  Result<JobOutcome> o = NotFoundError("");
  RunFirstJob(this, "logs:\n  - log: r.mcap\n    ground_truth: r.gt.tum\nsteps: [vio, eval]\neval: {align: posyaw, rpe_delta_m: 50}\n", dir_ + "/rpe_run",
              &plan, &o);
  ASSERT_TRUE(o.ok());
  EXPECT_EQ(o->state, JobState::kFailed);
  EXPECT_NE(o->error.find("eval_rpe exited with 1"), std::string::npos) << o->error;
  EXPECT_NE(o->error.find("twice the delta"), std::string::npos) << o->error;
  ASSERT_EQ(o->metrics.count("ate_rmse_m"), 1u) << o->error;
  EXPECT_GT(o->metrics.at("ate_rmse_m"), 0.0);
  EXPECT_LT(o->metrics.at("ate_rmse_m"), 0.05);
  EXPECT_EQ(o->metrics.count("rpe_rmse_m"), 0u);
}

}  // namespace
}  // namespace omni::batch
