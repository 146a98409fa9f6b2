#include "omni/batch/sweep.h"

#include <glob.h>
#include <unistd.h>

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <set>

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>

#include "omni/core/file_util.h"
#include "omni/core/options.h"
#include "omni/core/options_schema.h"
#include "omni/depth/batch_depth.h"
#include "omni/vio/batch_vio.h"

namespace omni::batch {
namespace fs = std::filesystem;
using json = nlohmann::ordered_json;

namespace {

const std::vector<std::string> kSteps = {"vio", "depth", "eval"};
constexpr size_t kMaxJobs = 10000;  // Each job is a folder and a process (Slurm's default MaxArraySize is 1001).

std::string Substitute(std::string s, const std::string& dir, const std::string& stem) {
  for (const auto& [key, value] : {std::pair<std::string, std::string>{"{dir}", dir}, {"{stem}", stem}}) {
    for (size_t pos = s.find(key); pos != std::string::npos; pos = s.find(key, pos + value.size())) s.replace(pos, key.size(), value);
  }
  return s;
}

Result<std::vector<std::string>> Glob(const std::string& pattern) {
  glob_t g{};
  const int rc = glob(pattern.c_str(), 0, nullptr, &g);
  std::vector<std::string> out;
  if (rc == 0) {
    for (size_t i = 0; i < g.gl_pathc; ++i) out.emplace_back(g.gl_pathv[i]);
  }
  globfree(&g);
  if (rc != 0 && rc != GLOB_NOMATCH) return IoError("glob '" + pattern + "' failed");
  std::sort(out.begin(), out.end());
  return out;
}

std::string YamlText(const YAML::Node& n) {
  YAML::Emitter e;
  e.SetMapFormat(YAML::Flow);
  e.SetSeqFormat(YAML::Flow);
  e << n;
  return e.c_str();
}

// Sets root[a][b][c] = value for the path "a.b.c", creating maps on the way.
void SetPath(YAML::Node node, const std::vector<std::string>& parts, size_t i, const YAML::Node& value) {
  if (i + 1 == parts.size()) {
    node[parts[i]] = value;
    return;
  }
  if (!node[parts[i]].IsMap()) node[parts[i]] = YAML::Node(YAML::NodeType::Map);
  SetPath(node[parts[i]], parts, i + 1, value);
}

std::vector<std::string> Split(const std::string& s, char sep) {
  std::vector<std::string> out;
  size_t start = 0;
  for (size_t pos; (pos = s.find(sep, start)) != std::string::npos; start = pos + 1) out.push_back(s.substr(start, pos - start));
  out.push_back(s.substr(start));
  return out;
}

// The config keys of a step, and its command-line arguments a grid may vary.
std::vector<std::string> ConfigKeys(const std::string& step) {
  if (step == "vio") return OptionKeys(vio::VioConfig{});
  if (step == "depth") return OptionKeys(depth::DepthConfig{});
  return {};
}
std::vector<std::string> ArgumentKeys(const std::string& step) {
  if (step == "vio") return {"cameras"};
  if (step == "depth") return {"every"};
  return {};
}

// Resolves "vio.max_features" to the axis (step vio, key frontend.max_features).
Result<GridAxis> ResolveAxis(const std::string& name, const Sweep& sweep, const std::string& where) {
  GridAxis a;
  a.name = name;
  const size_t dot = name.find('.');
  if (dot == std::string::npos) return InvalidArgumentError(where + ": grid key '" + name + "' must start with a step (vio. or depth.)");
  a.step = name.substr(0, dot);
  const std::string rest = name.substr(dot + 1);
  if (a.step != "vio" && a.step != "depth") return InvalidArgumentError(where + ": grid key '" + name + "': only vio and depth options can vary");
  if (!sweep.HasStep(a.step)) return InvalidArgumentError(where + ": grid key '" + name + "' but the sweep has no " + a.step + " step");
  const auto args = ArgumentKeys(a.step);
  if (std::find(args.begin(), args.end(), rest) != args.end()) {
    a.key = rest;
    a.is_argument = true;
    return a;
  }
  const auto keys = ConfigKeys(a.step);
  if (std::find(keys.begin(), keys.end(), rest) != keys.end()) {
    a.key = rest;
    return a;
  }
  std::vector<std::string> leaf;
  for (const auto& k : keys) {
    if (k.size() > rest.size() && k.compare(k.size() - rest.size(), rest.size(), rest) == 0 && k[k.size() - rest.size() - 1] == '.') leaf.push_back(k);
  }
  if (leaf.size() == 1) {
    a.key = leaf[0];
    return a;
  }
  if (leaf.size() > 1) {
    std::string list;
    for (const auto& k : leaf) list += (list.empty() ? "" : ", ") + a.step + "." + k;
    return InvalidArgumentError(where + ": grid key '" + name + "' is ambiguous: " + list);
  }
  return InvalidArgumentError(where + ": unknown option '" + name + "' (see omni " + a.step + " --dump-config)");
}

std::string Quote(const std::string& s) {
  if (!s.empty() && s.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-./,=:+") == std::string::npos) return s;
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

}  // namespace

bool Sweep::HasStep(const std::string& s) const { return std::find(steps.begin(), steps.end(), s) != steps.end(); }

namespace {

// The steps known, once each, in the order vio, depth, eval; the numbers in range.
Status CheckSteps(const Sweep& s, const YamlReader& r, const YamlReader& depth) {
  if (s.steps.empty()) return InvalidArgumentError(r.Where("steps") + ": steps is empty (vio, depth, eval)");
  for (size_t i = 0; i < s.steps.size(); ++i) {
    auto it = std::find(kSteps.begin(), kSteps.end(), s.steps[i]);
    if (it == kSteps.end()) return InvalidArgumentError(r.Where("steps") + ": unknown step '" + s.steps[i] + "' (vio, depth, eval)");
    if (std::count(s.steps.begin(), s.steps.end(), s.steps[i]) > 1) return InvalidArgumentError(r.Where("steps") + ": step '" + s.steps[i] + "' twice");
    if (i > 0 && std::find(kSteps.begin(), kSteps.end(), s.steps[i - 1]) > it)
      return InvalidArgumentError(r.Where("steps") + ": steps run in the order vio, depth, eval");
  }
  if (s.depth_every < 1) return InvalidArgumentError(depth.Where("every") + ": depth.every must be >= 1");
  if (s.slurm.cpus_per_task < 1 || s.slurm.max_concurrent < 0)
    return InvalidArgumentError(r.Where("slurm") + ": slurm.cpus_per_task must be >= 1, max_concurrent >= 0");

  return Status::Ok();
}

// The base configs (relative to the sweep file): they must load (and validate) as they are.
Status LoadBaseConfigs(const std::string& path, const fs::path& base, Sweep* s_out) {
  Sweep& s = *s_out;
  if (!s.vio_config.empty()) {
    s.vio_config = ResolveRelativeTo(base.string(), s.vio_config);
    vio::VioConfig c;
    OMNI_RETURN_IF_ERROR(LoadOptionsYaml(s.vio_config, &c).WithContext(path + ": vio.config"));
  }
  if (!s.depth_config.empty()) {
    s.depth_config = ResolveRelativeTo(base.string(), s.depth_config);
    depth::DepthConfig c;
    OMNI_RETURN_IF_ERROR(LoadOptionsYaml(s.depth_config, &c).WithContext(path + ": depth.config"));
  }

  return Status::Ok();
}

// The logs (glob patterns relative to the sweep file), each with the ground truth its steps need;
// two logs may not share a name (their job folders are named after them).
Status ReadSweepLogs(const YAML::Node& logs, const std::string& path, const fs::path& base, const YamlReader& r, Sweep* s_out) {
  Sweep& s = *s_out;
  if (!logs || !logs.IsSequence() || logs.size() == 0) return InvalidArgumentError(r.Where("logs") + ": logs must be a non-empty list");
  for (size_t i = 0; i < logs.size(); ++i) {
    const YAML::Node& e = logs[i];
    YamlReader lr(e.IsMap() ? e : YAML::Node(), path, fmt::format("logs[{}]", i));
    if (!e.IsMap()) return InvalidArgumentError(fmt::format("{}: logs[{}] must be a map with log, ground_truth, ...", path, i));
    std::string pattern, gt, cloud_gt;
    lr.Require("log", &pattern);
    lr.Read("ground_truth", &gt);
    lr.Read("cloud_ground_truth", &cloud_gt);
    OMNI_RETURN_IF_ERROR(lr.Finish());
    OMNI_ASSIGN_OR_RETURN(std::vector<std::string> matches, Glob(ResolveRelativeTo(base.string(), pattern)));
    if (matches.empty()) return NotFoundError(lr.Where("log") + ": no log matches '" + pattern + "'");
    for (const std::string& m : matches) {
      SweepLog l;
      l.log = m;
      const fs::path mp(m);
      auto resolve = [&](const std::string& t, const char* what, std::string* out) -> Status {
        if (t.empty()) return Status::Ok();
        *out = ResolveRelativeTo(base.string(), Substitute(t, mp.parent_path().string(), mp.stem().string()));
        std::error_code ec;  // A name too long for the file system is "not found", not an exception.
        if (!fs::exists(*out, ec))
          return NotFoundError(lr.Where(what) + ": " + what + " of " + m + " not found: " + *out + (ec ? " (" + ec.message() + ")" : ""));
        return Status::Ok();
      };
      OMNI_RETURN_IF_ERROR(resolve(gt, "ground_truth", &l.ground_truth));
      OMNI_RETURN_IF_ERROR(resolve(cloud_gt, "cloud_ground_truth", &l.cloud_ground_truth));
      if (s.HasStep("depth") && !s.HasStep("vio") && l.ground_truth.empty()) {
        return InvalidArgumentError(lr.Where("log") + ": " + m + ": the depth step needs poses: a vio step or a ground_truth");
      }
      if (s.HasStep("eval") && !(s.HasStep("vio") && !l.ground_truth.empty()) && !(s.HasStep("depth") && !l.cloud_ground_truth.empty())) {
        return InvalidArgumentError(lr.Where("log") + ": " + m + ": nothing to evaluate (vio needs ground_truth, depth needs cloud_ground_truth)");
      }
      if (s.HasStep("eval") && s.HasStep("vio") && s.HasStep("depth") && !l.cloud_ground_truth.empty() && l.ground_truth.empty()) {
        return InvalidArgumentError(lr.Where("log") + ": " + m +
                                    ": the cloud of VIO poses is evaluated through the trajectory's alignment: give ground_truth too");
      }
      s.logs.push_back(l);
    }
  }
  std::set<std::string> stems;
  for (const auto& l : s.logs) {
    if (!stems.insert(fs::path(l.log).stem().string()).second)
      return InvalidArgumentError(path + ": two logs are named " + fs::path(l.log).stem().string() + " (job folders are named after the log)");
  }

  return Status::Ok();
}

// The grid: option -> list of values, each option once.
Status ReadGrid(const YAML::Node& grid, const std::string& path, const YamlReader& r, Sweep* s_out) {
  Sweep& s = *s_out;
  if (grid && !grid.IsNull()) {
    if (!grid.IsMap()) return InvalidArgumentError(r.Where("grid") + ": grid must be a map of option -> list of values");
    for (const auto& kv : grid) {
      const std::string where = fmt::format("{}:{}", path, kv.first.Mark().line + 1);
      if (!kv.first.IsScalar()) return InvalidArgumentError(where + ": a grid key is a list or map, not an option name");
      const std::string name = kv.first.as<std::string>();
      OMNI_ASSIGN_OR_RETURN(GridAxis a, ResolveAxis(name, s, where));
      if (!kv.second.IsSequence()) return InvalidArgumentError(where + ": grid '" + name + "' must be a list of values");
      if (kv.second.size() == 0) return InvalidArgumentError(where + ": grid '" + name + "' is empty (give at least one value)");
      for (const auto& v : kv.second) {
        if (a.is_argument && !v.IsScalar()) return InvalidArgumentError(where + ": grid '" + name + "': the values of a command-line argument are scalars");
        a.values.push_back(YamlText(v));
      }
      for (const auto& other : s.grid) {
        if (other.step == a.step && other.key == a.key) return InvalidArgumentError(where + ": grid '" + name + "' repeats '" + other.name + "'");
      }
      s.grid.push_back(a);
    }
  }
  return Status::Ok();
}

// The job count, saturated: a grid of a few dozen short lists multiplies past any machine.
Status CheckJobCount(const Sweep& s, const std::string& path) {
  size_t jobs = s.logs.size();
  for (const auto& a : s.grid) jobs = jobs > kMaxJobs / a.values.size() ? kMaxJobs + 1 : jobs * a.values.size();
  if (jobs > kMaxJobs) {
    return InvalidArgumentError(fmt::format("{}: the sweep expands to more than {} jobs ({} logs x {} grid axes); split it or shorten the grid's lists", path,
                                            kMaxJobs, s.logs.size(), s.grid.size()));
  }
  return Status::Ok();
}

}  // namespace

Result<Sweep> LoadSweep(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(YAML::Node root, LoadYamlFile(path));
  if (!root.IsMap()) return ParseError(path + ": a sweep file is a YAML map (name, logs, steps, grid, ...)");
  Sweep s;
  s.path = fs::absolute(path).lexically_normal().string();
  const fs::path base = fs::path(s.path).parent_path();
  YamlReader r(root, path);
  s.name = fs::path(path).stem().string();
  r.Read("name", &s.name);
  r.Require("steps", &s.steps);
  YamlReader vio = r.Child("vio");
  vio.Read("config", &s.vio_config);
  vio.Read("cameras", &s.vio_cameras);
  YamlReader depth = r.Child("depth");
  depth.Read("config", &s.depth_config);
  depth.Read("every", &s.depth_every);
  YamlReader eval = r.Child("eval");
  eval.Read("align", &s.eval_align);
  eval.Read("rpe_delta_m", &s.rpe_delta_m);
  YamlReader slurm = r.Child("slurm");
  slurm.Read("partition", &s.slurm.partition);
  slurm.Read("time", &s.slurm.time);
  slurm.Read("mem", &s.slurm.mem);
  slurm.Read("cpus_per_task", &s.slurm.cpus_per_task);
  slurm.Read("max_concurrent", &s.slurm.max_concurrent);
  const YAML::Node logs = r.Raw("logs");
  const YAML::Node grid = r.Raw("grid");
  for (YamlReader* c : {&vio, &depth, &eval, &slurm}) OMNI_RETURN_IF_ERROR(c->Finish());
  OMNI_RETURN_IF_ERROR(r.Finish());

  OMNI_RETURN_IF_ERROR(CheckSteps(s, r, depth));
  OMNI_RETURN_IF_ERROR(LoadBaseConfigs(path, base, &s));
  OMNI_RETURN_IF_ERROR(ReadSweepLogs(logs, path, base, r, &s));
  OMNI_RETURN_IF_ERROR(ReadGrid(grid, path, r, &s));
  OMNI_RETURN_IF_ERROR(CheckJobCount(s, path));
  return s;
}

std::vector<Job> ExpandJobs(const Sweep& sweep) {
  int combos = 1;
  for (const auto& a : sweep.grid) combos *= static_cast<int>(a.values.size());
  std::vector<Job> jobs;
  for (size_t l = 0; l < sweep.logs.size(); ++l) {
    for (int c = 0; c < combos; ++c) {
      Job j;
      j.index = static_cast<int>(jobs.size());
      j.log_index = static_cast<int>(l);
      j.param_set = c;
      int rest = c;
      std::vector<size_t> pick(sweep.grid.size());
      for (size_t k = sweep.grid.size(); k-- > 0;) {
        pick[k] = rest % sweep.grid[k].values.size();
        rest /= static_cast<int>(sweep.grid[k].values.size());
      }
      for (size_t k = 0; k < sweep.grid.size(); ++k) j.params.push_back({sweep.grid[k].name, sweep.grid[k].values[pick[k]]});
      j.name = fmt::format("{:03d}_{}_p{}", j.index, fs::path(sweep.logs[l].log).stem().string(), c);
      jobs.push_back(j);
    }
  }
  return jobs;
}

namespace {

// The merged config of one step for one job (YAML text), checked against the options.
template <typename Config>
Result<std::string> MergedConfig(const std::string& base, const std::string& step, const Sweep& sweep, const Job& job) {
  YAML::Node root(YAML::NodeType::Map);
  if (!base.empty()) {
    OMNI_ASSIGN_OR_RETURN(root, LoadYamlFile(base));
    if (root.IsNull()) root = YAML::Node(YAML::NodeType::Map);
  }
  for (size_t k = 0; k < sweep.grid.size(); ++k) {
    const GridAxis& a = sweep.grid[k];
    if (a.step != step || a.is_argument) continue;
    SetPath(root, Split(a.key, '.'), 0, YAML::Load(job.params[k].second));
  }
  YAML::Emitter e;
  e << root;
  const std::string text = "# " + step + " config of sweep job " + job.name + " (base: " + (base.empty() ? "defaults" : base) + ")\n" + e.c_str() + "\n";
  // LoadOptionsYaml reads files: the check goes through a temporary one.
  char tmpl[] = "/tmp/omni_sweep_configXXXXXX";
  const int fd = mkstemp(tmpl);
  if (fd < 0) return IoError("cannot create a temporary file");
  close(fd);
  Status s = WriteFileAtomically(tmpl, text);
  Config c;
  if (s.ok()) s = LoadOptionsYaml(tmpl, &c);
  unlink(tmpl);
  if (!s.ok()) {
    // Name the job and the sweep rather than the temporary file.
    std::string m = s.message();
    for (size_t p = m.find(tmpl); p != std::string::npos; p = m.find(tmpl)) m.replace(p, std::strlen(tmpl), step + " config");
    return InvalidArgumentError(sweep.path + ": job " + job.name + ": " + m);
  }
  return text;
}

// FNV-1a, 64 bit: a stable fingerprint of a job's commands and configs.
uint64_t Fingerprint(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

}  // namespace

std::string PlanUpdate::ToText() const {
  if (!existed || (changed == 0 && added == 0 && removed == 0)) return "";
  std::string s = fmt::format("the sweep changed since the last run: {} job{} kept with their results, {} changed and {} new (to run)", unchanged,
                              unchanged == 1 ? "" : "s", changed, added);
  if (removed > 0) s += fmt::format(", {} no longer in the sweep (their folders are kept)", removed);
  return s;
}

namespace {

using PlanFiles = std::vector<std::pair<fs::path, std::string>>;

// Job j's commands (vio, depth, the evaluations its steps and ground truth allow), their config
// files added to *files and their text to *configs (the fingerprint's).
Result<json> JobCommands(const Sweep& sweep, const Job& j, const fs::path& jd, const std::string& omni_exe, PlanFiles* files, std::string* configs) {
  const SweepLog& log = sweep.logs[j.log_index];
  auto arg = [&](const std::string& step, const std::string& key, const std::string& fallback) {
    for (size_t k = 0; k < sweep.grid.size(); ++k) {
      if (sweep.grid[k].step == step && sweep.grid[k].is_argument && sweep.grid[k].key == key) return YAML::Load(j.params[k].second).as<std::string>();
    }
    return fallback;
  };
  json cmds = json::array();
  auto add = [&](const std::string& step, std::vector<std::string> argv) { cmds.push_back({{"step", step}, {"argv", argv}, {"log", step + ".log"}}); };
  const std::string vio_tum = (jd / "vio.tum").string();
  if (sweep.HasStep("vio")) {
    OMNI_ASSIGN_OR_RETURN(std::string cfg, MergedConfig<vio::VioConfig>(sweep.vio_config, "vio", sweep, j));
    files->push_back({jd / "vio.yaml", cfg});
    *configs += cfg;
    std::vector<std::string> argv = {omni_exe, "vio", log.log, "--config", (jd / "vio.yaml").string(), "--out", vio_tum};
    const std::string cams = arg("vio", "cameras", sweep.vio_cameras);
    if (!cams.empty()) argv.insert(argv.end(), {"--cameras", cams});
    add("vio", argv);
  }
  const std::string cloud = (jd / "cloud.ply").string();
  if (sweep.HasStep("depth")) {
    OMNI_ASSIGN_OR_RETURN(std::string cfg, MergedConfig<depth::DepthConfig>(sweep.depth_config, "depth", sweep, j));
    files->push_back({jd / "depth.yaml", cfg});
    *configs += cfg;
    const std::string every = arg("depth", "every", std::to_string(sweep.depth_every));
    add("depth", {omni_exe, "depth", log.log, "--config", (jd / "depth.yaml").string(), "--poses", sweep.HasStep("vio") ? vio_tum : log.ground_truth,
                  "--out-cloud", cloud, "--every", every});
  }
  if (sweep.HasStep("eval")) {
    const std::string stem = fs::path(log.log).stem().string(), method = fmt::format("p{}", j.param_set);
    if (sweep.HasStep("vio") && !log.ground_truth.empty()) {
      add("eval_ate", {omni_exe, "eval", "ate", "--ref", log.ground_truth, "--est", vio_tum, "--align", sweep.eval_align, "--sequence", stem, "--method",
                       method, "--json", (jd / "ate.json").string()});
      add("eval_rpe", {omni_exe, "eval", "rpe", "--ref", log.ground_truth, "--est", vio_tum, "--delta", fmt::format("{}", sweep.rpe_delta_m), "--delta-unit",
                       "m", "--sequence", stem, "--method", method, "--json", (jd / "rpe.json").string()});
    }
    if (sweep.HasStep("depth") && !log.cloud_ground_truth.empty()) {
      std::vector<std::string> argv = {omni_exe, "eval", "cloud", "--ref", log.cloud_ground_truth, "--est", cloud, "--json", (jd / "cloud.json").string()};
      // A cloud made with VIO poses lies in the VIO's world frame: the trajectory's 4-DoF
      // alignment (position and yaw; VIO knows gravity) maps it into the ground truth's. (The
      // SE3 alignment of a short flight leaves degrees of tilt: decimetres at 5 m.)
      if (sweep.HasStep("vio")) {
        add("eval_align", {omni_exe, "eval", "ate", "--ref", log.ground_truth, "--est", vio_tum, "--align", "posyaw", "--json", (jd / "align.json").string()});
        argv.insert(argv.end(), {"--align-with", (jd / "align.json").string()});
      }
      add("eval_cloud", argv);
    }
  }
  return cmds;
}

// The script of job j's commands, each one's output in its STEP.log.
std::string CommandsScript(const Job& j, const json& cmds, const fs::path& jd) {
  std::string sh = "#!/usr/bin/env bash\n# Sweep job " + j.name + ": the commands `omni batch job` runs (each one's output in STEP.log).\nset -euo pipefail\n";
  for (const auto& c : cmds) {
    std::string line;
    for (const auto& a : c["argv"]) line += (line.empty() ? "" : " ") + Quote(a.get<std::string>());
    sh += line + " > " + Quote((jd / c["log"].get<std::string>()).string()) + " 2>&1\n";
  }
  return sh;
}

// Against the plan already in the folder (if any): the jobs that are the same (name and
// fingerprint) resume, the others lose their results before anything is written.
Result<PlanUpdate> UpdateAgainstOldPlan(const fs::path& dir, const fs::path& plan_path, const json& plan) {
  PlanUpdate up;
  std::error_code ec;
  if (fs::exists(plan_path)) {
    up.existed = true;
    OMNI_ASSIGN_OR_RETURN(std::string old_text, ReadFileToString(plan_path.string()));
    json old = json::parse(old_text, nullptr, false);
    if (old.is_discarded() || !old.contains("jobs") || !old["jobs"].is_array()) {
      return FailedPreconditionError(plan_path.string() + " is not a sweep plan (damaged, or not written by omni batch): use another --out");
    }
    std::map<std::string, std::string> old_fingerprints;
    for (const json& j : old["jobs"]) {
      if (j.is_object() && j.contains("name") && j["name"].is_string()) old_fingerprints[j["name"].get<std::string>()] = j.value("fingerprint", "");
    }
    std::set<std::string> names;
    for (const json& j : plan["jobs"]) {
      const std::string name = j["name"].get<std::string>();
      names.insert(name);
      const auto it = old_fingerprints.find(name);
      if (it != old_fingerprints.end() && it->second == j["fingerprint"].get<std::string>()) {
        ++up.unchanged;
        continue;
      }
      ++(it == old_fingerprints.end() ? up.added : up.changed);
      for (const char* stale : {"result.json", "running.json"}) fs::remove(dir / "jobs" / name / stale, ec);
    }
    for (const auto& [name, fp] : old_fingerprints) up.removed += names.count(name) == 0;
  }
  return up;
}

}  // namespace

Status WritePlan(const Sweep& sweep, const std::vector<Job>& jobs, const std::string& dir_in, const std::string& omni_exe, PlanUpdate* update) {
  const fs::path dir = fs::absolute(dir_in).lexically_normal();
  json plan;
  plan["version"] = 1;
  plan["sweep"] = sweep.path;
  plan["name"] = sweep.name;
  plan["omni"] = omni_exe;
  plan["axes"] = json::array();
  for (const auto& a : sweep.grid) plan["axes"].push_back(a.name);
  plan["slurm"] = {{"partition", sweep.slurm.partition},
                   {"time", sweep.slurm.time},
                   {"mem", sweep.slurm.mem},
                   {"cpus_per_task", sweep.slurm.cpus_per_task},
                   {"max_concurrent", sweep.slurm.max_concurrent}};
  plan["jobs"] = json::array();
  // Every file of every job, built (and checked) before anything is written.
  PlanFiles files;
  for (const Job& j : jobs) {
    const SweepLog& log = sweep.logs[j.log_index];
    const fs::path jd = dir / "jobs" / j.name;
    std::string configs;
    OMNI_ASSIGN_OR_RETURN(const json cmds, JobCommands(sweep, j, jd, omni_exe, &files, &configs));
    json params = json::array();
    for (const auto& [k, v] : j.params) params.push_back({k, v});
    const json jf = {
        {"index", j.index},         {"name", j.name},   {"log", log.log},  {"ground_truth", log.ground_truth}, {"cloud_ground_truth", log.cloud_ground_truth},
        {"param_set", j.param_set}, {"params", params}, {"commands", cmds}};
    files.push_back({jd / "job.json", jf.dump(2) + "\n"});
    files.push_back({jd / "commands.sh", CommandsScript(j, cmds, jd)});
    // The fingerprint covers the commands and the merged configs: a changed sweep is another plan.
    plan["jobs"].push_back({{"index", j.index},
                            {"name", j.name},
                            {"log", log.log},
                            {"param_set", j.param_set},
                            {"params", params},
                            {"fingerprint", fmt::format("{:016x}", Fingerprint(jf.dump() + configs))}});
  }
  const fs::path plan_path = dir / "plan.json";
  OMNI_ASSIGN_OR_RETURN(const PlanUpdate up, UpdateAgainstOldPlan(dir, plan_path, plan));
  if (update) *update = up;
  std::error_code ec;
  for (const auto& [path, text] : files) {
    fs::create_directories(path.parent_path(), ec);
    if (ec) return IoError("cannot create " + path.parent_path().string() + ": " + ec.message());
    OMNI_RETURN_IF_ERROR(WriteFileAtomically(path.string(), text));
    if (path.filename() == "commands.sh")
      fs::permissions(path, fs::perms::owner_exec | fs::perms::group_exec | fs::perms::others_exec, fs::perm_options::add, ec);
  }
  return WriteFileAtomically(plan_path.string(), plan.dump(2) + "\n");
}

}  // namespace omni::batch
