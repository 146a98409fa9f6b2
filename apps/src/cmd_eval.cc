// omni eval ate|rpe|table
#include <fmt/format.h>
#include <future>
#include <iostream>

#include "command_table.h"
#include "commands.h"
#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/evaluation/cloud_metrics.h"
#include "omni/evaluation/trajectory_eval.h"
#include "omni/formats/log.h"
#include "omni/formats/pointcloud_io.h"

namespace omni::apps {
namespace {

struct EvalArgs {
  std::string ref, est, ref_topic = formats::kMocapTopic, est_topic = formats::kVioOdometryTopic, ref_times, est_times;
  std::string ref_frame, est_frame, child_frame, ref_child_frame, est_child_frame;
  std::string align = "se3";
  double t_max_diff = 0.01, t_offset = 0.0;
  int n_to_align = -1;
  double delta = 1.0;
  std::string delta_unit = "m";
  std::string json, report, sequence, method;
};

void AddTrajectoryOptions(CLI::App* cmd, EvalArgs* a) {
  cmd->add_option("--ref", a->ref,
                  "reference: TUM, EuRoC ground-truth CSV, KITTI poses, mocap CSV, a log or any MCAP, a ROS 1 bag, or a ROS 2 bag (folder or .db3)")
      ->required();
  cmd->add_option("--est", a->est, "estimate: same formats")->required();
  cmd->add_option("--ref-times", a->ref_times, "stamps (seconds, one a line) when --ref is a KITTI pose file (evo --timestamps)");
  cmd->add_option("--est-times", a->est_times, "stamps when --est is a KITTI pose file (without: poses pair by index)");
  cmd->add_option("--ref-topic", a->ref_topic, "pose/odometry/transform topic (or /tf) when --ref is a log or a bag")->capture_default_str();
  cmd->add_option("--est-topic", a->est_topic, "the same when --est is a log or a bag")->capture_default_str();
  cmd->add_option("--ref-frame", a->ref_frame, "tf: the parent frame of the reference's transforms (evo: /tf:PARENT.CHILD)");
  cmd->add_option("--est-frame", a->est_frame, "tf: the parent frame of the estimate's transforms");
  cmd->add_option("--child-frame", a->child_frame, "tf: the child frame (both, unless --ref-child-frame / --est-child-frame)");
  cmd->add_option("--ref-child-frame", a->ref_child_frame, "tf: the reference's child frame");
  cmd->add_option("--est-child-frame", a->est_child_frame, "tf: the estimate's child frame");
  cmd->add_option("--align", a->align,
                  "se3 (evo --align: the default, to compare with evo), posyaw (position + yaw: what VIO cannot observe, for VIO estimates), sim3 "
                  "(--align --correct_scale), origin (the first pose), none; an alignment the path cannot determine is warned of")
      ->capture_default_str();
  cmd->add_option("--n-to-align", a->n_to_align, "align on the first N pairs only (evo --n_to_align)");
  cmd->add_option("--t-max-diff", a->t_max_diff, "largest stamp difference of a pair, s (evo --t_max_diff)")->capture_default_str();
  cmd->add_option("--t-offset", a->t_offset, "added to the estimate's stamps, s (evo --t_offset)")->capture_default_str();
  cmd->add_option("--json", a->json, "write the result as JSON");
  cmd->add_option("--report", a->report, "write a self-contained HTML report");
  cmd->add_option("--sequence", a->sequence, "sequence name for `omni eval table` (default: the reference file name)");
  cmd->add_option("--method", a->method, "method name for `omni eval table` (default: the estimate file name)");
}

int RunTrajectory(const EvalArgs& a, bool relative) {
  evaluation::TrajectoryEvalOptions o;
  o.relative = relative;
  o.association.max_diff_s = a.t_max_diff;
  o.association.offset_s = a.t_offset;
  o.n_to_align = a.n_to_align;
  o.delta = a.delta;
  o.ref_path = a.ref;
  o.est_path = a.est;
  auto stem = [](const std::string& p) {
    const size_t s = p.find_last_of('/');
    std::string name = s == std::string::npos ? p : p.substr(s + 1);
    return name.substr(0, name.find_last_of('.'));
  };
  o.sequence = a.sequence.empty() ? stem(a.ref) : a.sequence;
  o.method = a.method.empty() ? stem(a.est) : a.method;
  Status s = Status::Ok();
  auto align = evaluation::AlignmentFromString(a.align);
  auto unit = evaluation::DeltaUnitFromString(a.delta_unit);
  if (!align.ok()) s = align.status().WithContext("--align");
  if (s.ok() && !unit.ok()) s = unit.status().WithContext("--delta-unit");
  const evaluation::TrajectorySource ref_src{a.ref_topic, a.ref_frame, a.ref_child_frame.empty() ? a.child_frame : a.ref_child_frame, a.ref_times};
  const evaluation::TrajectorySource est_src{a.est_topic, a.est_frame, a.est_child_frame.empty() ? a.child_frame : a.est_child_frame, a.est_times};
  // The two files are read at once, one on another core (the reference's error is the one told).
  std::future<Result<evaluation::LoadedTrajectory>> est_read;
  if (s.ok()) est_read = std::async(std::launch::async, [&] { return evaluation::LoadTrajectory(a.est, est_src); });
  Result<evaluation::LoadedTrajectory> ref = s.ok() ? evaluation::LoadTrajectory(a.ref, ref_src) : s;
  Result<evaluation::LoadedTrajectory> est = s.ok() ? est_read.get() : s;
  if (s.ok() && !ref.ok()) s = ref.status();
  if (s.ok() && !est.ok()) s = est.status();
  if (!s.ok()) {
    LogError("{}", s.message());
    return 1;
  }
  o.alignment = *align;
  o.delta_unit = *unit;

  Result<evaluation::TrajectoryEvalResult> r = evaluation::EvaluateTrajectory(*ref, *est, o);
  if (!r.ok()) {
    LogError("{}", r.status().message());
    return 1;
  }
  std::cout << r->ToText();
  if (!a.json.empty()) s = WriteFileAtomically(a.json, r->ToJson());
  if (s.ok() && !a.report.empty()) s = WriteFileAtomically(a.report, r->ToHtml());
  if (!s.ok()) {
    LogError("{}", s.message());
    return 1;
  }
  return 0;
}

}  // namespace

void RegisterEvalCommands(CLI::App& app, int* exit_code) {
  CLI::App* eval = app.add_subcommand("eval", std::string(CommandSummary("eval")));
  eval->require_subcommand(1);
  auto ate_args = std::make_shared<EvalArgs>();
  CLI::App* ate = eval->add_subcommand("ate", "Absolute trajectory (pose) error, as evo_ape");
  AddTrajectoryOptions(ate, ate_args.get());
  ate->callback([=] { *exit_code = RunTrajectory(*ate_args, false); });

  auto rpe_args = std::make_shared<EvalArgs>();
  CLI::App* rpe = eval->add_subcommand("rpe", "Relative pose error, as evo_rpe (consecutive pairs)");
  AddTrajectoryOptions(rpe, rpe_args.get());
  rpe->add_option("--delta", rpe_args->delta, "pair spacing")->capture_default_str();
  rpe->add_option("--delta-unit", rpe_args->delta_unit, "frames, m or s")->capture_default_str();
  rpe->callback([=] { *exit_code = RunTrajectory(*rpe_args, true); });

#ifndef OMNI_EVAL_TRAJECTORY_ONLY  // omni-eval-trajectory: without the cloud evaluation and its PCL.
  struct CloudArgs {
    std::string ref, est, json, report, colored, align_with;
    std::vector<double> box;
    evaluation::CloudEvalOptions o;
  };
  auto ca = std::make_shared<CloudArgs>();
  CLI::App* cloud = eval->add_subcommand("cloud", "Estimated cloud against a reference: accuracy, completeness, signed point-to-plane bias");
  cloud->add_option("--ref", ca->ref, "reference cloud (.ply, .pcd or .las): LiDAR or simulator ground truth")->required();
  cloud->add_option("--est", ca->est, "estimated cloud (.ply, .pcd or .las)")->required();
  cloud->add_flag("--icp", ca->o.icp, "refine the estimate onto the reference with ICP first");
  cloud->add_option("--max-dist", ca->o.max_dist_m, "estimated points farther from the reference are outliers, m")->capture_default_str();
  cloud->add_option("--threshold", ca->o.threshold_m, "completeness threshold, m")->capture_default_str();
  cloud->add_option("--range", ca->o.max_range_m, "crop both clouds to this distance from the origin, m (0: off)")->capture_default_str();
  cloud->add_option("--box", ca->box, "crop both clouds to a box: xmin,ymin,zmin,xmax,ymax,zmax (m)")->delimiter(',')->expected(6);
  cloud->add_option("--align-with", ca->align_with,
                    "an `omni eval ate --json` result: its alignment (T_ref_est, scale) maps the estimate first "
                    "(a cloud made with VIO poses into the reference's frame)");
  cloud->add_option("--json", ca->json, "write the result as JSON");
  cloud->add_option("--report", ca->report, "write a self-contained HTML report");
  cloud->add_option("--colored", ca->colored, "write the estimate coloured by error (.ply, with an error_m field)");
  cloud->callback([=] {
    ca->o.ref_path = ca->ref;
    ca->o.est_path = ca->est;
    if (ca->box.size() == 6) {
      ca->o.use_box = true;
      ca->o.box_min = Eigen::Vector3d(ca->box[0], ca->box[1], ca->box[2]);
      ca->o.box_max = Eigen::Vector3d(ca->box[3], ca->box[4], ca->box[5]);
    }
    formats::PointCloudFileInfo ref_info, est_info;
    Result<formats::PointCloud> ref = formats::ReadPointCloud(ca->ref, &ref_info);
    Result<formats::PointCloud> est = ref.ok() ? formats::ReadPointCloud(ca->est, &est_info) : ref.status();
    for (const auto* info : {&ref_info, &est_info}) {
      const std::string& path = info == &ref_info ? ca->ref : ca->est;
      if (info->dropped_invalid) LogInfo("{}: {} points without coordinates (NaN: an organized cloud's holes) left out", path, info->dropped_invalid);
      for (const std::string& w : info->warnings) LogWarning("{}", w);
    }
    if (est.ok() && !ca->align_with.empty()) {
      evaluation::AlignmentJsonInfo info;
      Result<evaluation::AlignmentResult> a = evaluation::ReadAlignmentJson(ca->align_with, &info);
      if (a.ok()) {
        evaluation::ApplyAlignment(*a, &*est);
        ca->o.alignment = fmt::format("{} of {} ({} against {}, scale {:.6f})", info.align.empty() ? "the alignment" : info.align, ca->align_with,
                                      info.est.empty() ? "?" : info.est, info.ref.empty() ? "?" : info.ref, a->scale);
        for (const std::string& w : info.warnings) ca->o.warnings.push_back(ca->align_with + " carries a warning: " + w);
      } else {
        est = a.status();
      }
    }
    Result<evaluation::CloudEvalResult> r = est.ok() ? evaluation::EvaluateCloud(*ref, *est, ca->o) : est.status();
    Status s = r.ok() ? Status::Ok() : r.status();
    if (s.ok()) std::cout << r->ToText();
    if (s.ok() && !ca->json.empty()) s = WriteFileAtomically(ca->json, r->ToJson());
    if (s.ok() && !ca->report.empty()) s = WriteFileAtomically(ca->report, r->ToHtml());
    if (s.ok() && !ca->colored.empty()) s = formats::WritePly(ca->colored, r->ColoredByError());
    if (!s.ok()) {
      LogError("{}", s.message());
      *exit_code = 1;
    }
  });

#endif

  auto files = std::make_shared<std::vector<std::string>>();
  auto csv = std::make_shared<bool>(false);
  auto markdown = std::make_shared<bool>(false);
  CLI::App* table = eval->add_subcommand("table", "Results of several runs in one table (sequence, method, ATE RMSE, length)");
  table->add_option("RESULT", *files, "result JSONs of omni eval ate / rpe")->required();
  table->add_flag("--csv", *csv, "CSV instead of Markdown");
  table->add_flag("--markdown", *markdown, "Markdown (the default)");
  table->callback([=] {
    Result<std::string> t = evaluation::ResultsTable(*files, *csv);
    if (!t.ok()) {
      LogError("{}", t.status().message());
      *exit_code = 1;
      return;
    }
    std::cout << *t;
  });
}

}  // namespace omni::apps
