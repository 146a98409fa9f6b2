#include "omni/calibration/rig_calibration.h"
#include "omni/core/data_files.h"

#include <fmt/format.h>
#include <sys/stat.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <filesystem>
#include <fstream>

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
  return fmt::format("{} | frames {} shared {} view_rms {} huber {} refine {} iterations {}", std::hash<std::string>()(intrinsics_json), o.max_frame_sets,
                     o.min_shared_views, o.max_view_rms_px, o.huber_px, o.refine_intrinsics, o.max_iterations);
}
std::string ImuInputs(const std::string& extrinsics_json, const std::string& imu_file_text, const ImuCalibrationOptions& o) {
  return fmt::format("{} {} | offset {} knots {} rate {} huber {} iterations {}", std::hash<std::string>()(extrinsics_json),
                     std::hash<std::string>()(imu_file_text), o.max_time_offset_s, o.knot_spacing_s, o.camera_rate_hz, o.huber_px, o.max_iterations);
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

Result<RigCalibrationSummary> CalibrateRig(const std::string& log, const CalibrationTarget& target, const std::string& out, const RigCalibrationOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  std::error_code ec;
  std::filesystem::create_directories(out, ec);
  if (ec) return IoError(fmt::format("{}: cannot create the output folder: {}", out, ec.message()));
  RigCalibrationSummary summary;
  OMNI_RETURN_IF_ERROR(target.SaveKalibr(out + "/target.yaml"));  // For the report.
  auto forced = [&](CalibStage s) { return o.from && static_cast<int>(*o.from) <= static_cast<int>(s); };
  // The IMU noise file and the log's IMU are checked before any work (a missing IMU is not found
  // after an hour of detection).
  std::optional<ImuNoise> noise;
  std::string imu_text;
  if (!o.imu_file.empty()) {
    OMNI_ASSIGN_OR_RETURN(ImuNoise n, LoadKalibrImu(o.imu_file));
    noise = n;
    OMNI_ASSIGN_OR_RETURN(const std::string imu_path, ResolveDataFile(o.imu_file));  // hw/omninxt/imu.yaml from any folder.
    OMNI_ASSIGN_OR_RETURN(imu_text, ReadFileToString(imu_path));
    OMNI_ASSIGN_OR_RETURN(std::unique_ptr<formats::LogReader> reader, formats::LogReader::Open(log));
    bool has_imu = false;
    for (const auto& [id, ch] : reader->mcap().channels()) has_imu = has_imu || ch.topic == formats::kImuTopic;
    if (!has_imu) return NotFoundError(fmt::format("{}: the log has no {} topic, which --imu needs", log, formats::kImuTopic));
  }

  // detect
  const std::string det_path = out + "/detections.json";
  RecordingDetections det;
  {
    Result<RecordingDetections> cached =
        forced(CalibStage::kDetect) ? Result<RecordingDetections>(NotFoundError("forced")) : LoadMatchingDetections(det_path, log, target, o.detect);
    if (cached.ok()) {
      det = std::move(*cached);
      summary.reused.push_back("detect");
    } else {
      DetectOptions d = o.detect;
      if (o.progress) d.progress = [&](int64_t done, int64_t total) { o.progress("detect", done, total); };
      OMNI_ASSIGN_OR_RETURN(det, DetectInLog(log, target, d));
      OMNI_RETURN_IF_ERROR(det.Save(det_path));
      summary.ran.push_back("detect");
    }
    summary.report += "detect: " + std::to_string(det.t_ns.size()) + " frame sets\n" + det.Summary();
  }
  for (size_t e = 0; e < det.cameras.size(); ++e) {
    int seen = 0;
    for (const TargetObservation& v : det.views[e]) seen += !v.empty();
    if (seen == 0) {
      const double span_s = det.t_ns.size() > 1 ? (det.t_ns.back() - det.t_ns.front()) * 1e-9 : 0.0;
      return NotFoundError(
          fmt::format("{}: cam{} never sees the target ({}) in its {:.0f} s. Record again, longer: hold the rig ~0.5 m from the target and turn it "
                      "slowly through 360 deg so that every camera faces the target for ~10 s and each neighbouring pair sees it together "
                      "(about 60 s for four cameras), rocking it about every axis; omni calib detect shows what each camera saw",
                      log, det.cameras[e], target.Summary(), span_s));
    }
  }
  if (o.models.size() != 1 && o.models.size() != det.cameras.size()) {
    return InvalidArgumentError(fmt::format("{} camera models for {} cameras: give one for all or one per camera", o.models.size(), det.cameras.size()));
  }

  // intrinsics
  const std::string intr_path = out + "/intrinsics.json", refined_path = out + "/detections_refined.json";
  std::vector<std::unique_ptr<CameraModel>> models;
  std::string intrinsics_json;
  {
    const std::string inputs = IntrinsicsInputs(det, o);
    std::optional<nlohmann::json> j = forced(CalibStage::kIntrinsics) ? std::nullopt : ReadStage(intr_path, inputs);
    if (j && !Exists(refined_path)) j.reset();
    if (j) {
      for (const nlohmann::json& c : j->at("cameras")) {
        OMNI_ASSIGN_OR_RETURN(std::unique_ptr<CameraModel> m, ModelFromJson(c, intr_path));
        models.push_back(std::move(m));
      }
      OMNI_ASSIGN_OR_RETURN(det, RecordingDetections::Load(refined_path));
      summary.reused.push_back("intrinsics");
      intrinsics_json = j->dump();
    } else {
      nlohmann::json doc = {{"inputs", inputs}, {"cameras", nlohmann::json::array()}};
      // Per camera from the given detections; `initial` (one per camera, or none) starts each.
      auto calibrate_all = [&](const RecordingDetections& from, const std::vector<std::unique_ptr<CameraModel>>* initial, const std::string& pass) -> Status {
        doc["cameras"] = nlohmann::json::array();
        std::vector<std::unique_ptr<CameraModel>> fitted;
        for (size_t e = 0; e < from.cameras.size(); ++e) {
          if (o.progress) o.progress("intrinsics" + pass, static_cast<int64_t>(e), static_cast<int64_t>(from.cameras.size()));
          CameraViews v;
          v.width = from.widths[e];
          v.height = from.heights[e];
          v.t_ns = from.t_ns;
          v.views = from.views[e];
          IntrinsicsOptions io = o.intrinsics;
          io.model = o.models.size() == 1 ? o.models[0] : o.models[e];
          if (initial) io.initial = std::shared_ptr<const CameraModel>((*initial)[e]->Clone());
          Result<IntrinsicsResult> r = CalibrateIntrinsics(target, v, io);
          if (!r.ok()) return r.status().WithContext(fmt::format("cam{} intrinsics", from.cameras[e]));
          nlohmann::json c = ModelJson(*r->model);
          c["camera"] = from.cameras[e];
          c["rms_px"] = r->rms_px;
          c["corners"] = r->corners;
          c["used_views"] = r->used_views;
          c["dropped_views"] = r->dropped_views;
          c["outlier_corners"] = r->outlier_corners;
          nlohmann::json views = nlohmann::json::array();
          for (const ViewFit& f : r->views) {
            if (f.corners == 0) continue;
            views.push_back(
                {{"t_ns", f.t_ns}, {"corners", f.corners}, {"rms_px", std::isfinite(f.rms_px) ? f.rms_px : -1.0}, {"used", f.used}, {"why_not", f.why_not}});
          }
          c["views"] = views;
          doc["cameras"].push_back(c);
          summary.report += fmt::format("intrinsics{} cam{}: {}\n", pass, from.cameras[e], r->BriefReport());
          fitted.push_back(std::move(r->model));
          // Written after every camera: a later camera's failure keeps the earlier ones' results.
          OMNI_RETURN_IF_ERROR(WriteFileAtomically(intr_path, doc.dump(1)));
        }
        models = std::move(fitted);
        return Status::Ok();
      };
      OMNI_RETURN_IF_ERROR(calibrate_all(det, nullptr, ""));
      if (o.refine_undistorted) {
        std::function<void(int64_t, int64_t)> progress;
        if (o.progress) progress = [&](int64_t done, int64_t total) { o.progress("refine corners", done, total); };
        OMNI_ASSIGN_OR_RETURN(RecordingDetections refined,
                              RefineDetectionsInLog(log, target, det, Pointers(models), o.detect.every_nth, o.detect.threads, progress));
        OMNI_RETURN_IF_ERROR(refined.Save(refined_path));
        det = std::move(refined);
        const std::vector<std::unique_ptr<CameraModel>> pass1 = std::move(models);
        OMNI_RETURN_IF_ERROR(calibrate_all(det, &pass1, " (undistorted corners)"));
      }
      // Outlier corners (against the final intrinsics, in every view, not only the views the
      // intrinsics sampled) are not used by the later stages either; the saved detections are the
      // ones they read on a rerun (with or without the undistorted refinement).
      const std::vector<int> outliers = LeaveOutOutlierCorners(target, Pointers(models), &det, o.intrinsics.outlier_corner_px, o.detect.threads);
      for (size_t e = 0; e < outliers.size(); ++e) {
        summary.report += fmt::format("outlier corners cam{}: {} left out of {} frame sets\n", det.cameras[e], outliers[e], det.t_ns.size());
      }
      OMNI_RETURN_IF_ERROR(det.Save(refined_path));
      summary.ran.push_back("intrinsics");
      intrinsics_json = doc.dump();
    }
  }
  std::vector<const CameraModel*> ptrs = Pointers(models);

  // extrinsics
  const std::string extr_path = out + "/extrinsics.json";
  std::vector<SE3> T_cam_cam0(det.cameras.size());
  std::string extrinsics_json;
  Rig rig;
  if (det.cameras.size() >= 2) {
    const std::string inputs = ExtrinsicsInputs(intrinsics_json, o.extrinsics);
    std::optional<nlohmann::json> j = forced(CalibStage::kExtrinsics) ? std::nullopt : ReadStage(extr_path, inputs);
    if (j) {
      models.clear();
      for (const nlohmann::json& c : j->at("cameras")) {
        OMNI_ASSIGN_OR_RETURN(std::unique_ptr<CameraModel> m, ModelFromJson(c, extr_path));
        models.push_back(std::move(m));
        OMNI_ASSIGN_OR_RETURN(T_cam_cam0[models.size() - 1], PoseFromJson(c.at("T_cam_cam0")));
      }
      summary.reused.push_back("extrinsics");
      extrinsics_json = j->dump();
    } else {
      if (o.progress) o.progress("extrinsics", 0, 1);
      OMNI_ASSIGN_OR_RETURN(ExtrinsicsResult x, CalibrateExtrinsics(target, det, ptrs, o.extrinsics));
      nlohmann::json doc = {{"inputs", inputs},
                            {"rms_px", x.rms_px},
                            {"frame_sets", x.frame_sets_used},
                            {"cameras", nlohmann::json::array()},
                            {"links", nlohmann::json::array()}};
      for (size_t e = 0; e < det.cameras.size(); ++e) {
        nlohmann::json c = ModelJson(*x.models[e]);
        c["camera"] = det.cameras[e];
        c["T_cam_cam0"] = PoseJson(x.T_cam_cam0[e]);
        c["rms_px"] = x.camera_rms_px[e];
        c["corners"] = x.camera_corners[e];
        doc["cameras"].push_back(c);
        T_cam_cam0[e] = x.T_cam_cam0[e];
      }
      for (const CameraLink& l : x.links) {
        doc["links"].push_back({{"a", l.a},
                                {"b", l.b},
                                {"shared_views", l.shared_views},
                                {"rotation_spread_deg", l.rotation_spread_deg},
                                {"translation_spread_m", l.translation_spread_m}});
      }
      models = std::move(x.models);
      OMNI_RETURN_IF_ERROR(WriteFileAtomically(extr_path, doc.dump(1)));
      summary.ran.push_back("extrinsics");
      summary.report += "extrinsics: " + x.BriefReport();
      extrinsics_json = doc.dump();
    }
    ptrs = Pointers(models);
  }
  // The rig so far: Kalibr's chain T_cn_cnm1, cam_overlaps from the shared views.
  std::vector<std::vector<int>> overlaps(det.cameras.size());
  for (size_t a = 0; a < det.cameras.size(); ++a) {
    for (size_t b = 0; b < det.cameras.size(); ++b) {
      if (a == b) continue;
      int shared = 0;
      for (size_t f = 0; f < det.t_ns.size(); ++f) shared += det.views[a][f].ids.size() >= 12 && det.views[b][f].ids.size() >= 12;
      if (shared >= o.extrinsics.min_shared_views) overlaps[a].push_back(static_cast<int>(b));
    }
  }
  for (size_t e = 0; e < det.cameras.size(); ++e) {
    RigCamera c;
    c.overlaps = overlaps[e];
    c.name = "cam" + std::to_string(det.cameras[e]);
    c.model = std::shared_ptr<const CameraModel>(models[e]->Clone());
    c.rostopic = formats::CameraTopic(det.cameras[e]);
    if (e > 0 && det.cameras.size() >= 2) c.T_cn_cnm1 = T_cam_cam0[e] * T_cam_cam0[e - 1].Inverse();
    rig.cameras.push_back(c);
  }
  if (det.cameras.size() >= 2) OMNI_RETURN_IF_ERROR(SaveKalibrCamchain(rig, out + "/camchain.yaml"));

  // imu
  if (noise) {
    const std::string imu_path = out + "/imu.json";
    const std::string inputs = ImuInputs(extrinsics_json, imu_text, o.imu);
    std::optional<nlohmann::json> j = forced(CalibStage::kImu) ? std::nullopt : ReadStage(imu_path, inputs);
    SE3 T_cam0_imu;
    double offset = 0;
    if (j) {
      OMNI_ASSIGN_OR_RETURN(T_cam0_imu, PoseFromJson(j->at("T_cam0_imu")));
      offset = j->at("time_offset_s").get<double>();
      summary.reused.push_back("imu");
    } else {
      if (o.progress) o.progress("imu", 0, 1);
      std::vector<formats::ImuSample> samples;
      OMNI_ASSIGN_OR_RETURN(std::unique_ptr<formats::LogReader> reader, formats::LogReader::Open(log));
      formats::LogReader::Callbacks cb;
      cb.on_imu = [&](const formats::ImuSample& s) {
        samples.push_back(s);
        return Status::Ok();
      };
      OMNI_RETURN_IF_ERROR(reader->Read(cb));
      OMNI_ASSIGN_OR_RETURN(ImuCalibrationResult r, CalibrateImu(target, det, ptrs, T_cam_cam0, samples, *noise, o.imu));
      T_cam0_imu = r.T_cam0_imu;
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
                            {"accel_rms", r.accel_rms}};
      OMNI_RETURN_IF_ERROR(WriteFileAtomically(imu_path, doc.dump(1)));
      summary.ran.push_back("imu");
      summary.report += "imu: " + r.BriefReport();
    }
    for (size_t e = 0; e < det.cameras.size(); ++e) {
      rig.cameras[e].T_cam_imu = T_cam_cam0[e] * T_cam0_imu;
      rig.cameras[e].timeshift_cam_imu_s = offset;
    }
    rig.imu = noise;
    OMNI_RETURN_IF_ERROR(SaveKalibrCamchain(rig, out + "/camchain-imucam.yaml"));
  }
  summary.rig = std::move(rig);
  return summary;
}

}  // namespace omni::calibration
