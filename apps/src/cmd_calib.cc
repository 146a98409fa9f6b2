// omni calib show FILE
// omni calib extract LOG --out CAMCHAIN.yaml [--imu IMU.yaml]
// omni calib run LOG --target T.yaml [--imu IMU.yaml] [--models ...] [--cameras ...] --out DIR [--from STAGE]
// omni calib detect LOG --target T.yaml --out DIR
// omni calib report DIR
#include "args.h"
#include "command_table.h"
#include "commands.h"
#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/core/rig.h"
#include "omni/formats/log.h"

#ifndef OMNI_CALIB_FILES_ONLY  // omni-calib-files: show and extract, without OpenCV and Ceres.
#include <glog/logging.h>

#include "omni/calibration/report.h"
#include "omni/calibration/rig_calibration.h"
#include "omni/calibration/rig_comparison.h"
#include "omni/calibration/target_print.h"
#include "progress.h"
#endif

#include <fmt/format.h>

#include <array>
#include <cmath>
#include <filesystem>
#include <functional>
#include <iostream>
#include <sstream>
#include <thread>

namespace omni::apps {
#ifndef OMNI_CALIB_FILES_ONLY
namespace {

struct CalibArgs {
  std::string log, target, imu, out, models = "omni-radtan", cameras, from;
  int threads = 0, every = 1;
  bool no_completion = false, no_time_offset = false, hold_intrinsics = false;
};

void AddCalibOptions(CLI::App* cmd, CalibArgs* a, bool full) {
  cmd->add_option("LOG", a->log, "OmniKit log (.mcap) of the target, e.g. from omni record or omni sim --scenario calibration")->required();
  cmd->add_option("--target", a->target, "Kalibr target YAML (aprilgrid or checkerboard) or Basalt aprilgrid JSON")->required();
  cmd->add_option("--out", a->out, "output folder (each stage's result; reused by later runs)")->required();
  cmd->add_option("--cameras", a->cameras, "rig cameras to calibrate, comma-separated (default: all)");
  cmd->add_option("--threads", a->threads, "threads of the detection and of the solves (0: all cores; 1: results reproducible to the bit)")
      ->capture_default_str();
  cmd->add_option("--every", a->every, "detect on every n-th frame set")->capture_default_str();
  cmd->add_flag("--no-grid-completion", a->no_completion, "only tags found by the candidate search (no tags predicted from their neighbours)");
  if (!full) return;
  cmd->add_option("--imu", a->imu, "Kalibr IMU noise YAML: calibrate the cameras to the IMU too (the log must have /imu0)");
  cmd->add_option("--models", a->models,
                  "camera model for all cameras, or one per camera, comma-separated: omni-radtan, ds, eucm, pinhole-equi, pinhole-radtan")
      ->capture_default_str();
  cmd->add_flag("--no-time-offset", a->no_time_offset,
                "hold the camera-IMU time offset at 0 (Kalibr's --no-time-calibration; a warning where the cross-correlation disagrees)");
  cmd->add_flag("--hold-intrinsics", a->hold_intrinsics, "keep each camera's intrinsics from the intrinsics stage in the joint extrinsics adjustment");
  cmd->add_option("--from", a->from, "rerun from this stage: detect, intrinsics, extrinsics or imu (the earlier ones are read back)");
}

Result<std::vector<std::string>> SplitList(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

Result<calibration::RigCalibrationOptions> ToOptions(const CalibArgs& a) {
  calibration::RigCalibrationOptions o;
  o.detect.threads = a.threads;
  // The solves too: Ceres sums a cost over its threads in the order they finish, so two threads
  // give results that differ in the last bits from run to run; one thread gives the same bits.
  const int solver_threads = a.threads > 0 ? a.threads : std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  o.intrinsics.threads = o.extrinsics.threads = o.imu.threads = solver_threads;
  o.detect.every_nth = a.every;
  o.detect.detector.complete_grid = !a.no_completion;
  o.imu.estimate_time_offset = !a.no_time_offset;
  o.extrinsics.refine_intrinsics = !a.hold_intrinsics;
  OMNI_ASSIGN_OR_RETURN(std::vector<std::string> cams, SplitList(a.cameras));
  for (const std::string& c : cams) {
    char* end = nullptr;
    const long v = std::strtol(c.c_str(), &end, 10);
    if (end != c.c_str() + c.size() || v < 0 || v > 64) return InvalidArgumentError("--cameras: '" + c + "' is not a camera index");
    o.detect.cameras.push_back(static_cast<int>(v));
  }
  OMNI_ASSIGN_OR_RETURN(std::vector<std::string> models, SplitList(a.models));
  o.models.clear();
  for (const std::string& m : models) {
    Result<CameraModelType> t = CameraModelTypeFromString(m);
    if (!t.ok()) return t.status().WithContext("--models");
    o.models.push_back(*t);
  }
  o.imu_file = a.imu;
  if (!a.from.empty()) {
    Result<calibration::CalibStage> s = calibration::CalibStageFromString(a.from);
    if (!s.ok()) return s.status().WithContext("--from");
    o.from = *s;
  }
  return o;
}

// The target file and the options of a run or detect command.
Status LoadTargetAndOptions(const CalibArgs& a, calibration::CalibrationTarget* target, calibration::RigCalibrationOptions* options) {
  OMNI_ASSIGN_OR_RETURN(*target, calibration::CalibrationTarget::Load(a.target));
  OMNI_ASSIGN_OR_RETURN(*options, ToOptions(a));
  return Status::Ok();
}

}  // namespace
#endif

namespace {

// omni calib show FILE [--imu IMU.yaml]
void AddShow(CLI::App* calib, int* exit_code) {
  CLI::App* show = calib->add_subcommand("show",
                                         "Print a readable summary of a calibration file (Kalibr camchain or IMU YAML, Basalt JSON, "
                                         "camodocal, EuRoC sensor.yaml): models, resolutions, baselines, field-of-view overlaps");
  auto file = std::make_shared<std::string>();
  auto imu = std::make_shared<std::string>();
  show->add_option("FILE", *file, "calibration file")->required();
  show->add_option("--imu", *imu, "Kalibr IMU noise YAML to show with the cameras");
  show->callback([=] {
    Result<Rig> rig = LoadCalibration(*file);
    if (!rig.ok()) {
      LogError("{}", rig.status().message());
      *exit_code = 1;
      return;
    }
    if (!imu->empty()) {
      Result<ImuNoise> noise = LoadKalibrImu(*imu);
      if (!noise.ok()) {
        LogError("{}", noise.status().message());
        *exit_code = 1;
        return;
      }
      rig->imu = *noise;
    }
    std::cout << *file << ": " << DescribeRig(*rig);
  });
}

// omni calib extract LOG --out CAMCHAIN.yaml [--imu IMU.yaml]
void AddExtract(CLI::App* calib, int* exit_code) {
  CLI::App* extract = calib->add_subcommand("extract",
                                            "Write the calibration a log carries as Kalibr files (camchain, IMU noise): to edit, "
                                            "or to pass to Kalibr tools and omni vio --camchain");
  struct ExtractArgs {
    std::string log, camchain, imu;
  };
  auto e = std::make_shared<ExtractArgs>();
  extract->add_option("LOG", e->log, "OmniKit log (.mcap)")->required();
  extract->add_option("--out", e->camchain, "Kalibr camchain YAML to write")->required();
  extract->add_option("--imu", e->imu, "Kalibr IMU noise YAML to write");
  extract->callback([=] {
    auto fail = [&](const Status& s) {
      LogError("{}", s.message());
      *exit_code = 1;
    };
    auto reader = formats::LogReader::Open(e->log);
    if (!reader.ok()) return fail(reader.status());
    const Result<Rig>& rig = (*reader)->rig();
    if (!rig.ok()) return fail(rig.status().WithContext(e->log));
    if (!e->imu.empty() && !rig->imu) return fail(NotFoundError(e->log + ": the log has no IMU noise parameters"));
    if (Status s = SaveKalibrCamchain(*rig, e->camchain); !s.ok()) return fail(s);
    if (!e->imu.empty()) {
      if (Status s = SaveKalibrImu(*rig->imu, e->imu); !s.ok()) return fail(s);
    }
    std::cout << e->camchain << ": " << rig->num_cameras() << " cameras" << (e->imu.empty() ? "" : ", " + e->imu + ": IMU noise") << "\n";
  });
}

#ifndef OMNI_CALIB_FILES_ONLY
// The commands that report a failure and set exit code 1.
std::function<void(const Status&)> FailWith(int* exit_code) {
  return [exit_code](const Status& s) {
    LogError("{}", s.message());
    *exit_code = 1;
  };
}

// omni calib run LOG --target T --out DIR ...
void AddRun(CLI::App* calib, int* exit_code) {
  const auto fail_with = FailWith(exit_code);
  CLI::App* run =
      calib->add_subcommand("run",
                            "Calibrate the rig from a recording of a target: detection, intrinsics, camera-camera extrinsics and (with --imu) cameras to IMU, "
                            "each stage's result in --out; writes camchain.yaml / camchain-imucam.yaml and report.html");
  auto r = std::make_shared<CalibArgs>();
  AddCalibOptions(run, r.get(), true);
  run->callback([=] {
    auto target = std::make_unique<calibration::CalibrationTarget>();
    auto o = std::make_unique<calibration::RigCalibrationOptions>();
    if (Status st = LoadTargetAndOptions(*r, target.get(), o.get()); !st.ok()) return fail_with(st);
    std::unique_ptr<ProgressBar> bar;
    std::string stage;
    o->progress = [&](const std::string& name, int64_t done, int64_t total) {
      if (name != stage) bar = std::make_unique<ProgressBar>("calib " + name), stage = name;
      bar->Update(total > 0 ? static_cast<double>(done) / total : 0.0);
    };
    Result<calibration::RigCalibrationSummary> s = calibration::CalibrateRig(r->log, *target, r->out, *o);
    bar.reset();
    if (!s.ok()) {
      fail_with(s.status());
      LogError("the stages that finished are kept in {} (omni calib run ... --from STAGE reruns from one)", r->out);
      return;
    }
    Result<calibration::ReportSummary> rep = calibration::WriteCalibrationReport(r->out);
    std::cout << s->report;
    std::string ran, reused;
    for (const std::string& x : s->ran) ran += (ran.empty() ? "" : ", ") + x;
    for (const std::string& x : s->reused) reused += (reused.empty() ? "" : ", ") + x;
    std::cout << "stages run: " << (ran.empty() ? "none" : ran) << (reused.empty() ? "" : "; read back: " + reused) << "\n";
    std::cout << r->out << "/" << (r->imu.empty() ? "camchain.yaml" : "camchain-imucam.yaml") << ": the calibrated rig\n";
    if (rep.ok()) {
      std::cout << rep->html_path << ": the report\n";
    } else {
      LogWarning("report: {}", rep.status().message());
    }
  });
}

// omni calib detect LOG --target T --out DIR
void AddDetect(CLI::App* calib, int* exit_code) {
  const auto fail_with = FailWith(exit_code);
  CLI::App* detect = calib->add_subcommand("detect",
                                           "Detect the target in every camera image of a log (the calibration's first stage) and "
                                           "write detections.json and a coverage report");
  auto d = std::make_shared<CalibArgs>();
  AddCalibOptions(detect, d.get(), false);
  detect->callback([=] {
    auto target = std::make_unique<calibration::CalibrationTarget>();
    auto o = std::make_unique<calibration::RigCalibrationOptions>();
    if (Status st = LoadTargetAndOptions(*d, target.get(), o.get()); !st.ok()) return fail_with(st);
    ProgressBar bar("calib detect");
    o->detect.progress = [&](int64_t done, int64_t total) { bar.Update(total > 0 ? static_cast<double>(done) / total : 0.0); };
    Result<calibration::RecordingDetections> det = calibration::DetectInLog(d->log, *target, o->detect);
    bar.Finish();
    if (!det.ok()) return fail_with(det.status());
    std::error_code ec;
    std::filesystem::create_directories(d->out, ec);
    if (Status st = det->Save(d->out + "/detections.json"); !st.ok()) return fail_with(st);
    if (Status st = target->SaveKalibr(d->out + "/target.yaml"); !st.ok()) return fail_with(st);
    Result<calibration::ReportSummary> rep = calibration::WriteCalibrationReport(d->out);
    std::cout << det->Summary() << d->out << "/detections.json\n";
    if (rep.ok()) std::cout << rep->html_path << ": coverage of each camera\n";
  });
}

// omni calib compare REFERENCE OTHER [--json F] [--fail-px|mm|deg|ms X]
void AddCompare(CLI::App* calib, int* exit_code) {
  const auto fail_with = FailWith(exit_code);
  CLI::App* compare = calib->add_subcommand("compare",
                                            "How far apart two calibrations of one rig are: projections, T_cn_cnm1, T_cam_imu, time shift "
                                            "(e.g. a calibration against the simulator's truth from omni calib extract)");
  auto cmp = std::make_shared<std::array<std::string, 2>>();
  auto max_deg = std::make_shared<double>(100.0);
  compare->add_option("REFERENCE", (*cmp)[0], "calibration file (any format omni calib show reads)")->required();
  compare->add_option("OTHER", (*cmp)[1], "calibration file to compare")->required();
  compare->add_option("--max-angle", *max_deg, "compare projections within this angle of the optical axis, deg")->capture_default_str();
  struct CompareLimits {
    std::string json;
    double px = NAN, mm = NAN, deg = NAN, ms = NAN;
  };
  auto lim = std::make_shared<CompareLimits>();
  compare->add_option("--json", lim->json, "write the figures as JSON (per camera)");
  compare->add_option("--fail-px", lim->px, "exit 2 where a camera's projections differ by more than this, px (largest)");
  compare->add_option("--fail-mm", lim->mm, "exit 2 where T_cn_cnm1 or T_cam_imu differ by more than this, mm");
  compare->add_option("--fail-deg", lim->deg, "exit 2 where T_cn_cnm1 or T_cam_imu differ by more than this, deg");
  compare->add_option("--fail-ms", lim->ms, "exit 2 where the time shifts differ by more than this, ms");
  compare->footer("Exit code: 0 within every --fail-* threshold given (or none given), 2 some figure beyond one (each named), 1 error.");
  compare->callback([=] {
    Result<Rig> a = LoadCalibration((*cmp)[0]);
    if (!a.ok()) return fail_with(a.status());
    Result<Rig> b = LoadCalibration((*cmp)[1]);
    if (!b.ok()) return fail_with(b.status());
    Result<calibration::RigComparison> c = calibration::CompareRigCalibrations(*a, *b, *max_deg * M_PI / 180);
    if (!c.ok()) return fail_with(c.status());
    std::cout << c->ToText();
    if (!lim->json.empty()) {
      if (Status st = WriteFileAtomically(lim->json, c->ToJson()); !st.ok()) return fail_with(st);
    }
    // NaN limits (not given) and NaN figures (not in both rigs) never fail.
    std::vector<std::string> over;
    auto check = [&](int cam, const char* what, double v, double limit, const char* unit) {
      if (v > limit) over.push_back(fmt::format("cam{}: {} {:.4g} {} > {:.4g}", cam, what, v, unit, limit));
    };
    for (const calibration::CameraComparison& cc : c->cameras) {
      check(cc.camera, "projections", cc.projection_max_px, lim->px, "px");
      check(cc.camera, "T_cn_cnm1", cc.chain_mm, lim->mm, "mm");
      check(cc.camera, "T_cn_cnm1", cc.chain_deg, lim->deg, "deg");
      check(cc.camera, "T_cam_imu", cc.imu_mm, lim->mm, "mm");
      check(cc.camera, "T_cam_imu", cc.imu_deg, lim->deg, "deg");
      check(cc.camera, "time shift", std::abs(cc.time_shift_ms), lim->ms, "ms");
    }
    for (const std::string& o : over) LogWarning("beyond the threshold: {}", o);
    if (!over.empty()) *exit_code = kExitProblems;
  });
}

// omni calib target [--target T] --out F.svg|pdf
void AddTarget(CLI::App* calib, int* exit_code) {
  const auto fail_with = FailWith(exit_code);
  CLI::App* print = calib->add_subcommand("target",
                                          "Write a calibration target to print, true to scale (SVG or PDF, as Kalibr's "
                                          "kalibr_create_target_pdf): the grid, a margin and a caption with the size to check");
  struct TargetArgs {
    std::string target = "hw/targets/aprilgrid_6x6.yaml", out;
    double margin = 0.02;
  };
  auto ta = std::make_shared<TargetArgs>();
  print->add_option("--target", ta->target, "Kalibr target YAML or Basalt aprilgrid JSON (shipped: hw/targets/aprilgrid_6x6.yaml, aprilgrid_a4.yaml)")
      ->capture_default_str();
  print->add_option("--out", ta->out, "the file to print: .svg or .pdf")->required();
  print->add_option("--margin", ta->margin, "white margin around the grid, m")->capture_default_str();
  print->callback([=] {
    Result<calibration::CalibrationTarget> t = calibration::CalibrationTarget::Load(ta->target);
    if (!t.ok()) return fail_with(t.status());
    const std::string ext = std::filesystem::path(ta->out).extension().string();
    Result<std::string> doc = ext == ".svg"   ? calibration::TargetSvg(*t, ta->margin)
                              : ext == ".pdf" ? calibration::TargetPdf(*t, ta->margin)
                                              : Result<std::string>(InvalidArgumentError("--out " + ta->out + ": give a .svg or .pdf file"));
    if (!doc.ok()) return fail_with(doc.status());
    if (Status st = WriteFileAtomically(ta->out, *doc); !st.ok()) return fail_with(st);
    Result<calibration::TargetPage> page = calibration::TargetPageOf(*t, ta->margin);
    std::cout << ta->out << ": " << t->Summary() << "\n";
    if (page.ok()) {
      std::cout << fmt::format("page {:.0f} x {:.0f} mm: print at 100% (no fit to page), glue flat to a rigid board, and check that ",
                               1e3 * (page->x1 - page->x0), 1e3 * (page->y1 - page->y0))
                << (t->type == calibration::TargetType::kAprilGrid ? fmt::format("a tag's black edge measures {:.1f} mm", 1e3 * t->tag_size_m)
                                                                   : fmt::format("a square measures {:.1f} mm", 1e3 * t->col_spacing_m))
                << " (else put what you measured in the target file)\n";
    }
  });
}

// omni calib report DIR
void AddReport(CLI::App* calib, int* exit_code) {
  const auto fail_with = FailWith(exit_code);
  CLI::App* report = calib->add_subcommand("report", "Write report.html for a calibration folder (coverage, residuals, dropped views, extrinsics)");
  auto dir = std::make_shared<std::string>();
  report->add_option("DIR", *dir, "the --out folder of omni calib run or detect")->required();
  report->callback([=] {
    Result<calibration::ReportSummary> rep = calibration::WriteCalibrationReport(*dir);
    if (!rep.ok()) return fail_with(rep.status());
    std::cout << rep->text << rep->html_path << "\n";
  });
}

#endif

}  // namespace

void RegisterCalibCommands(CLI::App& app, int* exit_code) {
  CLI::App* calib = app.add_subcommand("calib", std::string(CommandSummary("calib")));
  calib->require_subcommand(1);
  AddShow(calib, exit_code);
  AddExtract(calib, exit_code);
#ifndef OMNI_CALIB_FILES_ONLY
  // Ceres warns through glog of every trust-region step that leaves a camera model's domain ("Step
  // failed to evaluate": expected, the solver shrinks its step); the stages report their own outcome.
  FLAGS_minloglevel = google::GLOG_ERROR;
  AddRun(calib, exit_code);
  AddDetect(calib, exit_code);
  AddCompare(calib, exit_code);
  AddTarget(calib, exit_code);
  AddReport(calib, exit_code);
#endif
}

}  // namespace omni::apps
