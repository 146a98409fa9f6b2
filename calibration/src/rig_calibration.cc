#include "omni/calibration/rig_calibration.h"
#include "omni/core/data_files.h"

#include <fmt/format.h>
#include <sys/stat.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <optional>

#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/formats/log.h"

namespace omni::calibration {
namespace {

constexpr CalibStage kStages[] = {CalibStage::kDetect, CalibStage::kIntrinsics, CalibStage::kExtrinsics, CalibStage::kImu};

bool Exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

// What a stage was made from, recorded in its file: a stage reruns when this differs.
std::string IntrinsicsInputs(const RecordingDetections& d, const RigCalibrationOptions& o) {
  std::string models;
  for (CameraModelType m : o.models) models += std::string(ToString(m)) + " ";
  const IntrinsicsOptions& i = o.intrinsics;
  return fmt::format("{} {} {} {} | models {}| huber {} min_corners {} max_views {} drop {} {} outlier {} iterations {} refine {}", d.log_size, d.log_mtime_ns,
                     d.target, d.detector, models, i.huber_px, i.min_corners, i.max_views, i.drop_view_rms_px, i.drop_view_factor, i.outlier_corner_px,
                     i.max_iterations, o.refine_undistorted);
}
std::string ExtrinsicsInputs(const std::string& intrinsics_json, const ExtrinsicsOptions& o) {
  return fmt::format("{} | frames {} shared {} view_rms {} huber {} refine {} outlier {} iterations {}", std::hash<std::string>()(intrinsics_json),
                     o.max_frame_sets, o.min_shared_views, o.max_view_rms_px, o.huber_px, o.refine_intrinsics, o.outlier_corner_px, o.max_iterations);
}
std::string ImuInputs(const std::string& extrinsics_json, const std::string& imu_file_text, const ImuCalibrationOptions& o) {
  return fmt::format("{} {} | offset {} estimated {} knots {} rate {} huber {} sigma {} outlier {} iterations {}", std::hash<std::string>()(extrinsics_json),
                     std::hash<std::string>()(imu_file_text), o.max_time_offset_s, o.estimate_time_offset, o.knot_spacing_s, o.camera_rate_hz, o.huber_px,
                     o.corner_sigma_px, o.outlier_corner_px, o.max_iterations);
}

nlohmann::json ModelJson(const CameraModel& m) {
  return {{"model", ToString(m.type())},
          {"width", m.width()},
          {"height", m.height()},
          {"params", std::vector<double>(m.params().data(), m.params().data() + m.num_params())}};
}
Result<std::unique_ptr<CameraModel>> ModelFromJson(const nlohmann::json& j, const std::string& file) {
  try {
    OMNI_ASSIGN_OR_RETURN(CameraModelType type, CameraModelTypeFromString(j.at("model").get<std::string>()));
    const std::vector<double> p = j.at("params").get<std::vector<double>>();
    return CameraModel::Create(type, Eigen::Map<const Eigen::VectorXd>(p.data(), static_cast<Eigen::Index>(p.size())), j.at("width").get<int>(),
                               j.at("height").get<int>());
  } catch (const nlohmann::json::exception& e) {
    return ParseError(fmt::format("{}: {}", file, e.what()));
  }
}
nlohmann::json StatsJson(const ErrorStats& e) { return {{"count", e.count}, {"rms", e.rms}, {"mean", e.mean}, {"median", e.median}, {"max", e.max}}; }

nlohmann::json ImuErrorsJson(const ImuCalibrationResult::Errors& e) {
  return {{"corner_px", StatsJson(e.corner_px)}, {"gyro_rad_s", StatsJson(e.gyro)}, {"accel_m_s2", StatsJson(e.accel)}};
}

nlohmann::json PoseJson(const SE3& T) {
  const Eigen::Matrix4d M = T.Matrix();
  std::vector<double> v;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) v.push_back(M(r, c));
  return v;
}
Result<SE3> PoseFromJson(const nlohmann::json& j) {
  if (!j.is_array() || j.size() != 16) return ParseError("a pose must be 16 numbers (row-major 4x4)");
  Eigen::Matrix4d M;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) M(r, c) = j[r * 4 + c].get<double>();
  return SE3::FromMatrix(M, 1e-6);
}

std::vector<const CameraModel*> Pointers(const std::vector<std::unique_ptr<CameraModel>>& models) {
  std::vector<const CameraModel*> out;
  for (const auto& m : models) out.push_back(m.get());
  return out;
}

// Reads a stage file when it exists and was made from `inputs`.
std::optional<nlohmann::json> ReadStage(const std::string& path, const std::string& inputs) {
  if (!Exists(path)) return std::nullopt;
  Result<std::string> text = ReadFileToString(path);
  if (!text.ok()) return std::nullopt;
  nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  if (j.is_discarded() || j.value("inputs", "") != inputs) return std::nullopt;
  return j;
}

}  // namespace

const char* ToString(CalibStage s) {
  switch (s) {
    case CalibStage::kDetect:
      return "detect";
    case CalibStage::kIntrinsics:
      return "intrinsics";
    case CalibStage::kExtrinsics:
      return "extrinsics";
    case CalibStage::kImu:
      return "imu";
  }
  return "?";
}

Result<CalibStage> CalibStageFromString(const std::string& name) {
  for (CalibStage s : kStages)
    if (name == ToString(s)) return s;
  return InvalidArgumentError("unknown stage '" + name + "' (detect, intrinsics, extrinsics or imu)");
}

Status RigCalibrationOptions::Validate() const {
  OMNI_RETURN_IF_ERROR(detect.Validate());
  OMNI_RETURN_IF_ERROR(extrinsics.Validate());
  OMNI_RETURN_IF_ERROR(imu.Validate());
  if (models.empty()) return InvalidArgumentError("at least one camera model");
  for (CameraModelType m : models) {
    IntrinsicsOptions io = intrinsics;
    io.model = m;
    OMNI_RETURN_IF_ERROR(io.Validate());
  }
  return Status::Ok();
}

namespace {

// What the stages hand on: the detections (refined by the intrinsics stage), the camera models
// (refined by the extrinsics), the camera poses, and each stage's JSON (the next one's input key).
struct CalibrationState {
  RecordingDetections det;
  std::vector<std::unique_ptr<CameraModel>> models;
  std::vector<SE3> T_cam_cam0;
  std::string intrinsics_json, extrinsics_json;
  std::optional<ImuNoise> noise;  // With --imu: its noise figures and the file's text (the imu stage's input key).
  std::string imu_text;
};

// The calibration's environment: where it writes, what it was told, what it reports.
struct StageContext {
  const std::string& log;
  const CalibrationTarget& target;
  const std::string& out;
  const RigCalibrationOptions& o;
  RigCalibrationSummary* summary;
  bool Forced(CalibStage s) const { return o.from && static_cast<int>(*o.from) <= static_cast<int>(s); }
};

// Saves detections and goes on with what the file holds (corners to 1e-4 px): a rerun that reads
// the file back then gives the same bits as this run.
Result<RecordingDetections> SaveAndReadBack(const RecordingDetections& d, const std::string& path) {
  OMNI_RETURN_IF_ERROR(d.Save(path));
  return RecordingDetections::Load(path);
}

// The one rule of every stage after detection: its file is read back when it was made from
// `inputs` (and the stage is not forced, and `reusable`), else the stage runs (and writes it).
template <typename Read, typename Run>
Status RunOrReuse(const StageContext& c, CalibStage stage, const std::string& path, const std::string& inputs, bool reusable, Read read, Run run) {
  std::optional<nlohmann::json> j = c.Forced(stage) || !reusable ? std::nullopt : ReadStage(path, inputs);
  if (j) {
    OMNI_RETURN_IF_ERROR(read(*j));
    c.summary->reused.push_back(ToString(stage));
    return Status::Ok();
  }
  OMNI_RETURN_IF_ERROR(run());
  c.summary->ran.push_back(ToString(stage));
  return Status::Ok();
}

// The IMU noise file and the log's IMU, checked before any work (a missing IMU is not found after
// an hour of detection).
Status CheckImuInputs(const StageContext& c, CalibrationState* st) {
  if (c.o.imu_file.empty()) return Status::Ok();
  // Read once: its text is the imu stage's input key, its figures the noise.
  OMNI_ASSIGN_OR_RETURN(const std::string imu_path, ResolveDataFile(c.o.imu_file));  // hw/omninxt/imu.yaml from any folder.
  OMNI_ASSIGN_OR_RETURN(st->imu_text, ReadFileToString(imu_path));
  OMNI_ASSIGN_OR_RETURN(st->noise, ParseKalibrImu(st->imu_text, imu_path));
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<formats::LogReader> reader, formats::LogReader::Open(c.log));
  bool has_imu = false;
  for (const auto& [id, ch] : reader->mcap().channels()) has_imu = has_imu || ch.topic == formats::kImuTopic;
  if (!has_imu) return NotFoundError(fmt::format("{}: the log has no {} topic, which --imu needs", c.log, formats::kImuTopic));
  return Status::Ok();
}

// detect: the cached detections where they match the log, the target and the detector options.
Status DetectStage(const StageContext& c, CalibrationState* st) {
  const std::string det_path = c.out + "/detections.json";
  Result<RecordingDetections> cached =
      c.Forced(CalibStage::kDetect) ? Result<RecordingDetections>(NotFoundError("forced")) : LoadMatchingDetections(det_path, c.log, c.target, c.o.detect);
  if (cached.ok()) {
    st->det = std::move(*cached);
    c.summary->reused.push_back("detect");
  } else {
    DetectOptions d = c.o.detect;
    if (c.o.progress) d.progress = [&](int64_t done, int64_t total) { c.o.progress("detect", done, total); };
    OMNI_ASSIGN_OR_RETURN(RecordingDetections found, DetectInLog(c.log, c.target, d));
    OMNI_ASSIGN_OR_RETURN(st->det, SaveAndReadBack(found, det_path));
    c.summary->ran.push_back("detect");
  }
  c.summary->report += "detect: " + std::to_string(st->det.t_ns.size()) + " frame sets\n" + st->det.Summary();
  const RecordingDetections& det = st->det;
  for (size_t e = 0; e < det.cameras.size(); ++e) {
    int seen = 0;
    for (const TargetObservation& v : det.views[e]) seen += !v.empty();
    if (seen == 0) {
      const double span_s = det.t_ns.size() > 1 ? (det.t_ns.back() - det.t_ns.front()) * 1e-9 : 0.0;
      return NotFoundError(
          fmt::format("{}: cam{} never sees the target ({}) in its {:.0f} s. Record again, longer: hold the rig ~0.5 m from the target and turn it "
                      "slowly through 360 deg so that every camera faces the target for ~10 s and each neighbouring pair sees it together "
                      "(about 60 s for four cameras), rocking it about every axis; omni calib detect shows what each camera saw",
                      c.log, det.cameras[e], c.target.Summary(), span_s));
    }
  }
  if (c.o.models.size() != 1 && c.o.models.size() != det.cameras.size()) {
    return InvalidArgumentError(fmt::format("{} camera models for {} cameras: give one for all or one per camera", c.o.models.size(), det.cameras.size()));
  }
  return Status::Ok();
}

// Every camera's intrinsics from `from` (`initial`: one start per camera, or none), into
// doc["cameras"] and *models; the stage file is written after every camera (a later camera's
// failure keeps the earlier ones' results).
Status CalibrateAllIntrinsics(const StageContext& c, const RecordingDetections& from, const std::vector<std::unique_ptr<CameraModel>>* initial,
                              const std::string& pass, const std::string& intr_path, nlohmann::json* doc, std::vector<std::unique_ptr<CameraModel>>* models) {
  (*doc)["cameras"] = nlohmann::json::array();
  std::vector<std::unique_ptr<CameraModel>> fitted;
  for (size_t e = 0; e < from.cameras.size(); ++e) {
    if (c.o.progress) c.o.progress("intrinsics" + pass, static_cast<int64_t>(e), static_cast<int64_t>(from.cameras.size()));
    CameraViews v;
    v.width = from.widths[e];
    v.height = from.heights[e];
    v.t_ns = from.t_ns;
    v.views = from.views[e];
    IntrinsicsOptions io = c.o.intrinsics;
    io.model = c.o.models.size() == 1 ? c.o.models[0] : c.o.models[e];
    if (initial) io.initial = std::shared_ptr<const CameraModel>((*initial)[e]->Clone());
    Result<IntrinsicsResult> r = CalibrateIntrinsics(c.target, v, io);
    if (!r.ok()) return r.status().WithContext(fmt::format("cam{} intrinsics", from.cameras[e]));
    nlohmann::json cj = ModelJson(*r->model);
    cj["camera"] = from.cameras[e];
    cj["rms_px"] = r->rms_px;
    cj["corners"] = r->corners;
    cj["used_views"] = r->used_views;
    cj["dropped_views"] = r->dropped_views;
    cj["outlier_corners"] = r->outlier_corners;
    cj["errors_px"] = {{"before", StatsJson(r->before)}, {"after", StatsJson(r->after)}};
    nlohmann::json views = nlohmann::json::array();
    for (const ViewFit& f : r->views) {
      if (f.corners == 0) continue;
      views.push_back(
          {{"t_ns", f.t_ns}, {"corners", f.corners}, {"rms_px", std::isfinite(f.rms_px) ? f.rms_px : -1.0}, {"used", f.used}, {"why_not", f.why_not}});
    }
    cj["views"] = views;
    (*doc)["cameras"].push_back(cj);
    c.summary->report += fmt::format("intrinsics{} cam{}: {}\n", pass, from.cameras[e], r->BriefReport());
    fitted.push_back(std::move(r->model));
    OMNI_RETURN_IF_ERROR(WriteFileAtomically(intr_path, doc->dump(1)));
  }
  *models = std::move(fitted);
  return Status::Ok();
}

// intrinsics: every camera from the detections; then (refine_undistorted) every corner refined in
// an undistorted view and the intrinsics again; then the outlier corners left out of what the
// later stages read (detections_refined.json).
Status IntrinsicsStage(const StageContext& c, CalibrationState* st) {
  const std::string intr_path = c.out + "/intrinsics.json", refined_path = c.out + "/detections_refined.json";
  const std::string inputs = IntrinsicsInputs(st->det, c.o);
  const auto read = [&](const nlohmann::json& j) -> Status {
    for (const nlohmann::json& cam : j.at("cameras")) {
      OMNI_ASSIGN_OR_RETURN(std::unique_ptr<CameraModel> m, ModelFromJson(cam, intr_path));
      st->models.push_back(std::move(m));
    }
    OMNI_ASSIGN_OR_RETURN(st->det, RecordingDetections::Load(refined_path));
    st->intrinsics_json = j.dump();
    return Status::Ok();
  };
  const auto run = [&]() -> Status {
    nlohmann::json doc = {{"inputs", inputs}, {"cameras", nlohmann::json::array()}};
    OMNI_RETURN_IF_ERROR(CalibrateAllIntrinsics(c, st->det, nullptr, "", intr_path, &doc, &st->models));
    if (c.o.refine_undistorted) {
      std::function<void(int64_t, int64_t)> progress;
      if (c.o.progress) progress = [&](int64_t done, int64_t total) { c.o.progress("refine corners", done, total); };
      OMNI_ASSIGN_OR_RETURN(RecordingDetections refined,
                            RefineDetectionsInLog(c.log, c.target, st->det, Pointers(st->models), c.o.detect.every_nth, c.o.detect.threads, progress));
      OMNI_ASSIGN_OR_RETURN(st->det, SaveAndReadBack(refined, refined_path));
      const std::vector<std::unique_ptr<CameraModel>> pass1 = std::move(st->models);
      OMNI_RETURN_IF_ERROR(CalibrateAllIntrinsics(c, st->det, &pass1, " (undistorted corners)", intr_path, &doc, &st->models));
    }
    // Outlier corners (against the final intrinsics, in every view, not only the views the
    // intrinsics sampled) are not used by the later stages either; the saved detections are the
    // ones they read on a rerun (with or without the undistorted refinement).
    const std::vector<int> outliers = LeaveOutOutlierCorners(c.target, Pointers(st->models), &st->det, c.o.intrinsics.outlier_corner_px, c.o.detect.threads);
    for (size_t e = 0; e < outliers.size(); ++e) {
      c.summary->report += fmt::format("outlier corners cam{}: {} left out of {} frame sets\n", st->det.cameras[e], outliers[e], st->det.t_ns.size());
    }
    OMNI_ASSIGN_OR_RETURN(st->det, SaveAndReadBack(st->det, refined_path));
    st->intrinsics_json = doc.dump();
    return Status::Ok();
  };
  return RunOrReuse(c, CalibStage::kIntrinsics, intr_path, inputs, Exists(refined_path), read, run);
}

// extrinsics (two cameras or more): the camera poses and the jointly refined models.
Status ExtrinsicsStage(const StageContext& c, CalibrationState* st) {
  st->T_cam_cam0.assign(st->det.cameras.size(), SE3());
  if (st->det.cameras.size() < 2) return Status::Ok();
  const std::string extr_path = c.out + "/extrinsics.json";
  const std::string inputs = ExtrinsicsInputs(st->intrinsics_json, c.o.extrinsics);
  const auto read = [&](const nlohmann::json& j) -> Status {
    st->models.clear();
    for (const nlohmann::json& cam : j.at("cameras")) {
      OMNI_ASSIGN_OR_RETURN(std::unique_ptr<CameraModel> m, ModelFromJson(cam, extr_path));
      st->models.push_back(std::move(m));
      OMNI_ASSIGN_OR_RETURN(st->T_cam_cam0[st->models.size() - 1], PoseFromJson(cam.at("T_cam_cam0")));
    }
    st->extrinsics_json = j.dump();
    return Status::Ok();
  };
  const auto run = [&]() -> Status {
    if (c.o.progress) c.o.progress("extrinsics", 0, 1);
    OMNI_ASSIGN_OR_RETURN(ExtrinsicsResult x, CalibrateExtrinsics(c.target, st->det, Pointers(st->models), c.o.extrinsics));
    nlohmann::json doc = {{"inputs", inputs},
                          {"rms_px", x.rms_px},
                          {"frame_sets", x.frame_sets_used},
                          {"errors_px", {{"before", StatsJson(x.before)}, {"after", StatsJson(x.after)}}},
                          {"outlier_corners", x.outlier_corners},
                          {"cameras", nlohmann::json::array()},
                          {"links", nlohmann::json::array()}};
    for (size_t e = 0; e < st->det.cameras.size(); ++e) {
      nlohmann::json cam = ModelJson(*x.models[e]);
      cam["camera"] = st->det.cameras[e];
      cam["T_cam_cam0"] = PoseJson(x.T_cam_cam0[e]);
      cam["rms_px"] = x.camera_rms_px[e];
      cam["corners"] = x.camera_corners[e];
      // What the file holds (a rotation through its matrix is not exact in the last bits): a rerun
      // from a later stage reads the same pose, so it gives the same bits as this run.
      OMNI_ASSIGN_OR_RETURN(st->T_cam_cam0[e], PoseFromJson(cam["T_cam_cam0"]));
      doc["cameras"].push_back(cam);
    }
    for (const CameraLink& l : x.links) {
      doc["links"].push_back({{"a", l.a},
                              {"b", l.b},
                              {"shared_views", l.shared_views},
                              {"rotation_spread_deg", l.rotation_spread_deg},
                              {"translation_spread_m", l.translation_spread_m}});
    }
    st->models = std::move(x.models);
    OMNI_RETURN_IF_ERROR(WriteFileAtomically(extr_path, doc.dump(1)));
    c.summary->report += "extrinsics: " + x.BriefReport();
    st->extrinsics_json = doc.dump();
    return Status::Ok();
  };
  return RunOrReuse(c, CalibStage::kExtrinsics, extr_path, inputs, true, read, run);
}

// The rig so far: the models, Kalibr's chain T_cn_cnm1, cam_overlaps from the shared views;
// camchain.yaml for two cameras or more.
Result<Rig> AssembleRig(const StageContext& c, const CalibrationState& st) {
  const RecordingDetections& det = st.det;
  std::vector<std::vector<int>> overlaps(det.cameras.size());
  for (size_t a = 0; a < det.cameras.size(); ++a) {
    for (size_t b = 0; b < det.cameras.size(); ++b) {
      if (a == b) continue;
      int shared = 0;
      for (size_t f = 0; f < det.t_ns.size(); ++f) shared += det.views[a][f].ids.size() >= kMinPoseCorners && det.views[b][f].ids.size() >= kMinPoseCorners;
      if (shared >= c.o.extrinsics.min_shared_views) overlaps[a].push_back(static_cast<int>(b));
    }
  }
  Rig rig;
  for (size_t e = 0; e < det.cameras.size(); ++e) {
    RigCamera cam;
    cam.overlaps = overlaps[e];
    cam.name = "cam" + std::to_string(det.cameras[e]);
    cam.model = std::shared_ptr<const CameraModel>(st.models[e]->Clone());
    cam.rostopic = formats::CameraTopic(det.cameras[e]);
    if (e > 0 && det.cameras.size() >= 2) cam.T_cn_cnm1 = st.T_cam_cam0[e] * st.T_cam_cam0[e - 1].Inverse();
    rig.cameras.push_back(cam);
  }
  if (det.cameras.size() >= 2) OMNI_RETURN_IF_ERROR(SaveKalibrCamchain(rig, c.out + "/camchain.yaml"));
  return rig;
}

// imu (with --imu): T_cam_imu and the time offset on *rig, camchain-imucam.yaml.
Status ImuStage(const StageContext& c, const CalibrationState& st, Rig* rig) {
  if (!st.noise) return Status::Ok();
  const std::string imu_path = c.out + "/imu.json";
  const std::string inputs = ImuInputs(st.extrinsics_json, st.imu_text, c.o.imu);
  SE3 T_cam0_imu;
  double offset = 0;
  const auto read = [&](const nlohmann::json& j) -> Status {
    OMNI_ASSIGN_OR_RETURN(T_cam0_imu, PoseFromJson(j.at("T_cam0_imu")));
    offset = j.at("time_offset_s").get<double>();
    return Status::Ok();
  };
  const auto run = [&]() -> Status {
    if (c.o.progress) c.o.progress("imu", 0, 1);
    std::vector<formats::ImuSample> samples;
    OMNI_ASSIGN_OR_RETURN(std::unique_ptr<formats::LogReader> reader, formats::LogReader::Open(c.log));
    formats::LogReader::Callbacks cb;
    cb.on_imu = [&](const formats::ImuSample& s) {
      samples.push_back(s);
      return Status::Ok();
    };
    OMNI_RETURN_IF_ERROR(reader->Read(cb));
    OMNI_ASSIGN_OR_RETURN(ImuCalibrationResult r, CalibrateImu(c.target, st.det, Pointers(st.models), st.T_cam_cam0, samples, *st.noise, c.o.imu));
    offset = r.time_offset_s;
    nlohmann::json doc = {{"inputs", inputs},
                          {"T_cam0_imu", PoseJson(r.T_cam0_imu)},
                          {"time_offset_s", r.time_offset_s},
                          {"initial_time_offset_s", r.initial_time_offset_s},
                          {"gravity_target", {r.gravity_target.x(), r.gravity_target.y(), r.gravity_target.z()}},
                          {"gyro_bias", {r.gyro_bias.x(), r.gyro_bias.y(), r.gyro_bias.z()}},
                          {"accel_bias", {r.accel_bias.x(), r.accel_bias.y(), r.accel_bias.z()}},
                          {"reprojection_rms_px", r.reprojection_rms_px},
                          {"gyro_rms", r.gyro_rms},
                          {"accel_rms", r.accel_rms},
                          {"time_offset_estimated", c.o.imu.estimate_time_offset},
                          {"corner_sigma_px", c.o.imu.corner_sigma_px},
                          {"frame_interval_s", r.frame_interval_s},
                          {"errors", {{"before", ImuErrorsJson(r.before)}, {"after", ImuErrorsJson(r.after)}}},
                          {"outlier_corners", r.outlier_corners},
                          {"warnings", r.warnings}};
    if (r.has_covariance) {
      doc["std"] = {{"T_cam0_imu_translation_m", {r.translation_std_m.x(), r.translation_std_m.y(), r.translation_std_m.z()}},
                    {"T_cam0_imu_rotation_deg", {r.rotation_std_deg.x(), r.rotation_std_deg.y(), r.rotation_std_deg.z()}},
                    {"time_offset_s", r.time_offset_std_s}};
    }
    OMNI_ASSIGN_OR_RETURN(T_cam0_imu, PoseFromJson(doc["T_cam0_imu"]));  // As a reuse reads it (above).
    OMNI_RETURN_IF_ERROR(WriteFileAtomically(imu_path, doc.dump(1)));
    c.summary->report += "imu: " + r.BriefReport();
    return Status::Ok();
  };
  OMNI_RETURN_IF_ERROR(RunOrReuse(c, CalibStage::kImu, imu_path, inputs, true, read, run));
  for (size_t e = 0; e < st.det.cameras.size(); ++e) {
    rig->cameras[e].T_cam_imu = st.T_cam_cam0[e] * T_cam0_imu;
    rig->cameras[e].timeshift_cam_imu_s = offset;
  }
  rig->imu = st.noise;
  return SaveKalibrCamchain(*rig, c.out + "/camchain-imucam.yaml");
}

}  // namespace

Result<RigCalibrationSummary> CalibrateRig(const std::string& log, const CalibrationTarget& target, const std::string& out, const RigCalibrationOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) return IoError(fmt::format("{}: cannot create the output folder: {}", out, ec.message()));
  RigCalibrationSummary summary;
  OMNI_RETURN_IF_ERROR(target.SaveKalibr(out + "/target.yaml"));  // For the report.
  const StageContext c{log, target, out, o, &summary};
  CalibrationState st;
  OMNI_RETURN_IF_ERROR(CheckImuInputs(c, &st));
  OMNI_RETURN_IF_ERROR(DetectStage(c, &st));
  OMNI_RETURN_IF_ERROR(IntrinsicsStage(c, &st));
  OMNI_RETURN_IF_ERROR(ExtrinsicsStage(c, &st));
  OMNI_ASSIGN_OR_RETURN(Rig rig, AssembleRig(c, st));
  OMNI_RETURN_IF_ERROR(ImuStage(c, st, &rig));
  summary.rig = std::move(rig);
  return summary;
}

}  // namespace omni::calibration
