#include "omni/batch/collect.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <map>

#include <fmt/format.h>

#include "omni/core/file_util.h"
#include "omni/evaluation/svg.h"

namespace omni::batch {
namespace fs = std::filesystem;

namespace {

struct Column {
  const char* key;    // Metric name in result.json.
  const char* title;  // Table header.
  const char* fmt;    // Cell format.
};
const Column kMetrics[] = {
    {"ate_rmse_m", "ATE RMSE (m)", "{:.4f}"},
    {"rpe_rmse_m", "RPE RMSE (m)", "{:.4f}"},
    {"cloud_bias_median_m", "cloud bias median (m)", "{:+.4f}"},
    {"cloud_accuracy_median_m", "cloud accuracy median (m)", "{:.4f}"},
};

std::string Cell(const JobOutcome& o, const Column& c) {
  auto it = o.metrics.find(c.key);
  return it == o.metrics.end() ? "" : fmt::format(fmt::runtime(c.fmt), it->second);
}

std::string CsvField(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

std::string MdCell(std::string s) {
  for (size_t p = s.find('|'); p != std::string::npos; p = s.find('|', p + 2)) s.replace(p, 1, "\\|");
  return s;
}

std::string ParamsText(const PlannedJob& j) {
  std::string s;
  for (const auto& [k, v] : j.params) s += (s.empty() ? "" : " ") + k + "=" + v;
  return s.empty() ? "(defaults)" : s;
}

bool IsNumber(const std::string& s, double* v) {
  try {
    size_t n = 0;
    *v = std::stod(s, &n);
    return n == s.size();
  } catch (...) {
    return false;
  }
}

}  // namespace

namespace {

// Parameter sets with their mean metric over the logs, best first; sets with a failed or missing
// job rank after the complete ones.
struct SetStats {
  int set = 0;
  std::string params;
  int ok = 0, total = 0;
  double sum = 0;
  double mean() const { return ok ? sum / ok : std::numeric_limits<double>::infinity(); }
};

std::vector<SetStats> RankSets(const Plan& plan, const std::vector<JobOutcome>& outs, const std::string& rank_key) {
  std::map<int, SetStats> sets;
  for (size_t i = 0; i < plan.jobs.size(); ++i) {
    SetStats& s = sets[plan.jobs[i].param_set];
    s.set = plan.jobs[i].param_set;
    s.params = ParamsText(plan.jobs[i]);
    ++s.total;
    auto it = outs[i].metrics.find(rank_key);
    if (outs[i].state == JobState::kOk && it != outs[i].metrics.end()) ++s.ok, s.sum += it->second;
  }
  std::vector<SetStats> ranked;
  for (auto& [k, s] : sets) ranked.push_back(s);
  std::stable_sort(ranked.begin(), ranked.end(), [](const SetStats& a, const SetStats& b) {
    const bool ca = a.ok == a.total, cb = b.ok == b.total;
    if (ca != cb) return ca;
    return a.mean() < b.mean();
  });
  return ranked;
}

// The CSV (every metric, run time last: it differs between runs, the metrics do not) and the
// Markdown table (the metrics some job has), one row per job; the state counts into *sum.
void JobTables(const Plan& plan, const std::vector<JobOutcome>& outs, const std::vector<const Column*>& cols, CollectSummary* sum, std::string* csv) {
  *csv = "log,param_set";
  for (const auto& a : plan.axes) *csv += "," + CsvField(a);
  *csv += ",state";
  for (const Column& c : kMetrics) *csv += std::string(",") + c.key;
  *csv += ",error,run_time_s\n";
  std::string& md = sum->markdown;
  md = "| log | parameters | state |";
  std::string rule = "|---|---|---|";
  for (const Column* c : cols) md += std::string(" ") + c->title + " |", rule += "---:|";
  md += " run time (s) |\n" + rule + "---:|\n";
  for (size_t i = 0; i < plan.jobs.size(); ++i) {
    const PlannedJob& j = plan.jobs[i];
    const JobOutcome& o = outs[i];
    if (o.state == JobState::kOk)
      ++sum->ok;
    else if (o.state == JobState::kFailed)
      ++sum->failed;
    else
      ++sum->other;
    const std::string stem = fs::path(j.log).stem().string();
    const std::string run_time = o.state == JobState::kOk ? fmt::format("{:.1f}", o.run_time_s) : std::string();
    *csv += CsvField(stem) + ",p" + std::to_string(j.param_set);
    for (const auto& [k, v] : j.params) *csv += "," + CsvField(v);
    *csv += std::string(",") + ToString(o.state);
    for (const Column& c : kMetrics) *csv += "," + Cell(o, c);
    *csv += "," + CsvField(o.error) + "," + run_time + "\n";
    md += "| " + MdCell(stem) + " | " + MdCell(ParamsText(j)) + " | " + ToString(o.state) + (o.error.empty() ? "" : ": " + MdCell(o.error)) + " |";
    for (const Column* c : cols) md += " " + Cell(o, *c) + " |";
    md += " " + run_time + " |\n";
  }
}

// One plot for grid axis a: the metric per log against the axis value, and the mean ("" when no
// job of the axis has the metric).
std::string AxisPlot(const Plan& plan, const std::vector<JobOutcome>& outs, const std::string& rank_key, size_t a) {
  using evaluation::HtmlEscape;
  static const char* palette[] = {"#4a7fb5", "#d0703c", "#5a9e4b", "#9b59b6", "#c0392b", "#16a085", "#7f8c8d", "#b8860b"};
  std::vector<std::string> values;
  for (const auto& j : plan.jobs) {
    if (std::find(values.begin(), values.end(), j.params[a].second) == values.end()) values.push_back(j.params[a].second);
  }
  bool numeric = true;
  for (const auto& v : values) {
    double d;
    numeric = numeric && IsNumber(v, &d);
  }
  auto x_of = [&](const std::string& v) {
    double d = 0;
    if (numeric && IsNumber(v, &d)) return d;
    return static_cast<double>(std::find(values.begin(), values.end(), v) - values.begin());
  };
  std::map<std::string, evaluation::Series> per_log;
  std::map<double, std::pair<double, int>> mean;
  for (size_t i = 0; i < plan.jobs.size(); ++i) {
    auto it = outs[i].metrics.find(rank_key);
    if (outs[i].state != JobState::kOk || it == outs[i].metrics.end()) continue;
    const std::string stem = fs::path(plan.jobs[i].log).stem().string();
    evaluation::Series& s = per_log[stem];
    s.name = stem;
    s.points = true;
    s.x.push_back(x_of(plan.jobs[i].params[a].second));
    s.y.push_back(it->second);
    auto& m = mean[s.x.back()];
    m.first += it->second, ++m.second;
  }
  if (per_log.empty()) return "";
  std::vector<evaluation::Series> series;
  int c = 0;
  for (auto& [stem, s] : per_log) s.color = palette[c++ % 8], series.push_back(s);
  evaluation::Series m;
  m.name = "mean over logs";
  m.color = "#222";
  for (const auto& [x, v] : mean) m.x.push_back(x), m.y.push_back(v.first / v.second);
  series.push_back(m);
  evaluation::PlotOptions po;
  po.title = rank_key + " against " + plan.axes[a];
  po.x_label = plan.axes[a] + (numeric ? "" : " (value index)");
  po.y_label = rank_key;
  std::string html = "<h2>" + HtmlEscape(plan.axes[a]) + "</h2>\n" + evaluation::LinePlotSvg(series, po) + "\n";
  if (!numeric) {
    html += "<p>";
    for (size_t k = 0; k < values.size(); ++k) html += (k ? ", " : "") + std::to_string(k) + " = " + HtmlEscape(values[k]);
    html += "</p>\n";
  }
  return html;
}

std::string HtmlReport(const Plan& plan, const std::vector<JobOutcome>& outs, const std::vector<const Column*>& cols, const CollectSummary& sum,
                       const std::string& rank_key) {
  using evaluation::HtmlEscape;
  std::string html = "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>omni batch: " + HtmlEscape(plan.name) +
                     "</title>\n<style>body{font-family:sans-serif;margin:2em;max-width:1100px}table{border-collapse:collapse;margin:1em 0}"
                     "td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}td:first-child,th:first-child,td.l{text-align:left}"
                     ".failed{color:#b00}.best{background:#e8f4e8}</style></head><body>\n";
  html += "<h1>Sweep " + HtmlEscape(plan.name) + "</h1>\n<p>" + HtmlEscape(plan.sweep_path) + ": " + std::to_string(sum.jobs) + " jobs, " +
          std::to_string(sum.ok) + " ok, " + std::to_string(sum.failed) + " failed, " + std::to_string(sum.other) + " other.</p>\n";
  html += "<h2>Parameter sets ranked by mean " + HtmlEscape(rank_key) + "</h2>\n<table><tr><th>rank</th><th>set</th><th class=l>parameters</th><th>mean " +
          HtmlEscape(rank_key) + "</th><th>jobs ok</th></tr>\n";
  const std::vector<SetStats> ranked = RankSets(plan, outs, rank_key);
  for (size_t r = 0; r < ranked.size(); ++r) {
    const SetStats& s = ranked[r];
    html += std::string("<tr") + (r == 0 ? " class=best" : "") + "><td>" + std::to_string(r + 1) + "</td><td>p" + std::to_string(s.set) + "</td><td class=l>" +
            HtmlEscape(s.params) + "</td><td>" + (s.ok ? fmt::format("{:.4f}", s.mean()) : "-") + "</td><td>" + fmt::format("{}/{}", s.ok, s.total) +
            "</td></tr>\n";
  }
  html += "</table>\n";
  for (size_t a = 0; a < plan.axes.size(); ++a) html += AxisPlot(plan, outs, rank_key, a);
  html += "<h2>All jobs</h2>\n<table><tr><th>job</th><th class=l>parameters</th><th>state</th>";
  for (const Column* c : cols) html += std::string("<th>") + c->title + "</th>";
  html += "<th>run time (s)</th></tr>\n";
  for (size_t i = 0; i < plan.jobs.size(); ++i) {
    const JobOutcome& o = outs[i];
    html += "<tr><td>" + HtmlEscape(plan.jobs[i].name) + "</td><td class=l>" + HtmlEscape(ParamsText(plan.jobs[i])) + "</td><td class=\"l" +
            (o.state == JobState::kOk ? "" : " failed") + "\">" + ToString(o.state) + (o.error.empty() ? "" : ": " + HtmlEscape(o.error)) + "</td>";
    for (const Column* c : cols) html += "<td>" + Cell(o, *c) + "</td>";
    html += "<td>" + (o.state == JobState::kOk ? fmt::format("{:.1f}", o.run_time_s) : std::string()) + "</td></tr>\n";
  }
  html += "</table>\n</body></html>\n";
  return html;
}

}  // namespace

Result<CollectSummary> Collect(const Plan& plan) {
  OMNI_ASSIGN_OR_RETURN(std::vector<JobOutcome> outs, JobStates(plan));
  CollectSummary sum;
  sum.jobs = static_cast<int>(plan.jobs.size());
  // Which metric columns any job has.
  std::vector<const Column*> cols;
  for (const Column& c : kMetrics) {
    if (std::any_of(outs.begin(), outs.end(), [&](const JobOutcome& o) { return o.metrics.count(c.key) > 0; })) cols.push_back(&c);
  }
  std::string csv;
  JobTables(plan, outs, cols, &sum, &csv);
  // Sets ranked by mean ATE over the logs, or the cloud accuracy when no job has an ATE.
  const std::string rank_key =
      std::any_of(outs.begin(), outs.end(), [](const JobOutcome& o) { return o.metrics.count("ate_rmse_m") > 0; }) ? "ate_rmse_m" : "cloud_accuracy_median_m";
  const std::string html = HtmlReport(plan, outs, cols, sum, rank_key);
  sum.csv_path = plan.dir + "/results.csv";
  sum.markdown_path = plan.dir + "/results.md";
  sum.html_path = plan.dir + "/report.html";
  OMNI_RETURN_IF_ERROR(WriteFileAtomically(sum.csv_path, csv));
  OMNI_RETURN_IF_ERROR(WriteFileAtomically(sum.markdown_path, sum.markdown));
  OMNI_RETURN_IF_ERROR(WriteFileAtomically(sum.html_path, html));
  return sum;
}

}  // namespace omni::batch
