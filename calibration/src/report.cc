#include "omni/calibration/report.h"

#include <fmt/format.h>
#include <sys/stat.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>
#include <tuple>
#include <vector>

#include "omni/calibration/detections.h"
#include "omni/calibration/error_stats.h"
#include "omni/calibration/intrinsics.h"
#include "omni/core/file_util.h"
#include "omni/core/rig.h"
#include "omni/evaluation/svg.h"
#include "omni/formats/log.h"

namespace omni::calibration {
namespace {

using evaluation::HtmlEscape;

bool Exists(const std::string& p) {
  struct stat st;
  return ::stat(p.c_str(), &st) == 0;
}

Result<nlohmann::json> ReadJson(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded()) return ParseError(path + ": not valid JSON");
  return j;
}

// Detected corners per cell of the image: a heatmap (white = none, dark blue = many).
std::string CoverageSvg(const std::vector<TargetObservation>& views, int width, int height, double* covered_fraction) {
  const int cell = std::max(8, std::max(width, height) / 40);
  const int cols = (width + cell - 1) / cell, rows = (height + cell - 1) / cell;
  std::vector<int> count(static_cast<size_t>(cols) * rows, 0);
  for (const TargetObservation& v : views) {
    for (const Eigen::Vector2d& c : v.corners) {
      const int x = std::clamp(static_cast<int>(c.x() / cell), 0, cols - 1), y = std::clamp(static_cast<int>(c.y() / cell), 0, rows - 1);
      ++count[static_cast<size_t>(y) * cols + x];
    }
  }
  const int peak = std::max(1, *std::max_element(count.begin(), count.end()));
  const double scale = 480.0 / std::max(width, height);
  std::ostringstream s;
  s << fmt::format("<svg xmlns='http://www.w3.org/2000/svg' width='{:.0f}' height='{:.0f}' viewBox='0 0 {} {}'>", width * scale, height * scale, width, height);
  s << fmt::format("<rect width='{}' height='{}' fill='#fff' stroke='#999'/>", width, height);
  int covered = 0;
  for (int y = 0; y < rows; ++y) {
    for (int x = 0; x < cols; ++x) {
      const int n = count[static_cast<size_t>(y) * cols + x];
      if (n == 0) continue;
      ++covered;
      const double a = 0.15 + 0.85 * std::log1p(n) / std::log1p(peak);
      s << fmt::format("<rect x='{}' y='{}' width='{}' height='{}' fill='#1f4e9b' fill-opacity='{:.2f}'/>", x * cell, y * cell, cell, cell, a);
    }
  }
  s << "</svg>";
  if (covered_fraction) *covered_fraction = static_cast<double>(covered) / count.size();
  return s.str();
}

// What the stages left in the output folder (each file but the detections optional).
struct ReportInputs {
  RecordingDetections det;
  std::optional<CalibrationTarget> target;
  std::optional<nlohmann::json> intr, extr, imu;
  std::vector<std::unique_ptr<CameraModel>> models;  // Per camera: the extrinsics stage's refined model where it ran, else the intrinsics'.
};

Result<ReportInputs> LoadReportInputs(const std::string& dir) {
  const std::string det_path = dir + "/detections.json";
  if (!Exists(det_path)) return NotFoundError(dir + ": no detections.json (run omni calib detect or omni calib run first)");
  ReportInputs in;
  OMNI_ASSIGN_OR_RETURN(in.det, RecordingDetections::Load(det_path));
  if (Exists(dir + "/target.yaml")) {
    OMNI_ASSIGN_OR_RETURN(CalibrationTarget t, CalibrationTarget::Load(dir + "/target.yaml"));
    in.target = t;
  }
  for (auto [name, slot] : {std::pair{"intrinsics.json", &in.intr}, std::pair{"extrinsics.json", &in.extr}, std::pair{"imu.json", &in.imu}}) {
    if (!Exists(dir + "/" + name)) continue;
    Result<nlohmann::json> j = ReadJson(dir + "/" + name);
    if (!j.ok()) return j.status();
    *slot = std::move(*j);
  }
  in.models.resize(in.det.cameras.size());
  const nlohmann::json* model_src = in.extr ? &(*in.extr)["cameras"] : in.intr ? &(*in.intr)["cameras"] : nullptr;
  for (size_t e = 0; model_src && e < in.det.cameras.size() && e < model_src->size(); ++e) {
    const nlohmann::json& c = (*model_src)[e];
    Result<CameraModelType> type = CameraModelTypeFromString(c.value("model", ""));
    if (!type.ok()) return type.status().WithContext(dir);
    const std::vector<double> p = c.at("params").get<std::vector<double>>();
    Result<std::unique_ptr<CameraModel>> m = CameraModel::Create(*type, Eigen::Map<const Eigen::VectorXd>(p.data(), static_cast<Eigen::Index>(p.size())),
                                                                 c.at("width").get<int>(), c.at("height").get<int>());
    if (!m.ok()) return m.status().WithContext(dir);
    in.models[e] = std::move(*m);
  }
  return in;
}

// One row of error figures (a stage file's {count, rms, mean, median, max}).
std::string StatsCells(const nlohmann::json& e, int decimals) {
  if (!e.is_object()) return "<td colspan='5'>-</td>";
  return fmt::format("<td>{}</td><td>{:.{}f}</td><td>{:.{}f}</td><td>{:.{}f}</td><td>{:.{}f}</td>", e.value("count", 0), e.value("rms", 0.0), decimals,
                     e.value("mean", 0.0), decimals, e.value("median", 0.0), decimals, e.value("max", 0.0), decimals);
}

// The errors of each kind before and after a solve (Kalibr's summary): `kinds` maps a file key to
// its label and decimals.
void ErrorsTable(const nlohmann::json& errors, const std::vector<std::tuple<std::string, std::string, int>>& kinds, std::ostringstream& h) {
  h << "<table><tr><th>residual</th><th></th><th>count</th><th>rms</th><th>mean</th><th>median</th><th>max</th></tr>";
  for (const auto& [key, label, decimals] : kinds) {
    for (const char* when : {"before", "after"}) {
      const nlohmann::json& side = errors.value(when, nlohmann::json::object());
      const nlohmann::json e = key.empty() ? side : side.value(key, nlohmann::json());
      h << "<tr><td>" << label << "</td><td>" << when << " the solve</td>" << StatsCells(e, decimals) << "</tr>";
    }
  }
  h << "</table>";
}

// A camera's intrinsics table and its views' rms over time (the dropped ones listed).
void IntrinsicsPart(const ReportInputs& in, size_t e, std::ostringstream& h, ReportSummary* out) {
  const nlohmann::json& c = (*in.intr)["cameras"][e];
  h << "<div><table><tr><th>model</th><td>" << HtmlEscape(c.value("model", "")) << "</td></tr><tr><th>parameters</th><td>";
  for (double p : c["params"]) h << fmt::format("{:.6g} ", p);
  h << "</td></tr>"
    << fmt::format("<tr><th>rms (intrinsics)</th><td>{:.3f} px over {} corners</td></tr><tr><th>views</th><td>{} used, {} dropped</td></tr>",
                   c.value("rms_px", 0.0), c.value("corners", 0), c.value("used_views", 0), c.value("dropped_views", 0));
  if (in.extr && e < (*in.extr)["cameras"].size()) {
    h << fmt::format("<tr><th>rms (joint)</th><td>{:.3f} px</td></tr>", (*in.extr)["cameras"][e].value("rms_px", 0.0));
  }
  h << "</table>";
  if (c.contains("errors_px")) ErrorsTable(c["errors_px"], {{"", "corner (px), final intrinsics adjustment", 3}}, h);
  out->text += fmt::format(", intrinsics rms {:.3f} px", c.value("rms_px", 0.0));
  evaluation::Series used{"used", "#1f4e9b", {}, {}, true}, dropped{"dropped", "#c0392b", {}, {}, true};
  std::string dropped_list;
  for (const nlohmann::json& v : c["views"]) {
    const double t = (v.value("t_ns", int64_t{0}) - in.det.t_ns.front()) * 1e-9;
    const double r = v.value("rms_px", -1.0);
    if (v.value("used", false)) {
      used.x.push_back(t), used.y.push_back(r);
    } else if (v.value("why_not", "").rfind("rms", 0) == 0) {
      dropped.x.push_back(t), dropped.y.push_back(std::min(r, 10.0));
      dropped_list += fmt::format("<li>{:.2f} s: {}</li>", t, HtmlEscape(v.value("why_not", "")));
    }
  }
  evaluation::PlotOptions po;
  po.width = 520;
  po.height = 260;
  po.title = "reprojection rms per view";
  po.x_label = "time, s";
  po.y_label = "px";
  h << evaluation::LinePlotSvg({used, dropped}, po);
  if (!dropped_list.empty()) h << "<p>Dropped views:</p><ul>" << dropped_list << "</ul>";
  h << "</div>";
}

// The final model's residuals over a sample of the views (each view's pose from the model).
void ResidualScatter(const ReportInputs& in, size_t e, std::ostringstream& h) {
  const CameraModel& model = *in.models[e];
  const CalibrationTarget& target = *in.target;
  const std::vector<TargetObservation>& views = in.det.views[e];
  evaluation::Series s{"residual", "#1f4e9b", {}, {}, true};
  for (size_t f = 0; f < views.size() && s.x.size() < 20000; f += std::max<size_t>(1, views.size() / 200)) {
    const TargetObservation& v = views[f];
    if (v.ids.size() < kMinPoseCorners) continue;
    Result<SE3> T = EstimateTargetPose(target, v, model);
    if (!T.ok()) continue;
    for (size_t j = 0; j < v.ids.size(); ++j) {
      Eigen::Vector2d uv;
      if (!model.Project(*T * target.Point(v.ids[j]), &uv)) continue;
      s.x.push_back(uv.x() - v.corners[j].x());
      s.y.push_back(uv.y() - v.corners[j].y());
    }
  }
  evaluation::PlotOptions po;
  po.width = 360;
  po.height = 360;
  po.equal_aspect = true;
  po.title = "residuals (projected - detected)";
  po.x_label = "du, px";
  po.y_label = "dv, px";
  h << "<div>" << evaluation::LinePlotSvg({s}, po) << "</div>";
}

void CamerasSection(const ReportInputs& in, std::ostringstream& h, ReportSummary* out) {
  const RecordingDetections& det = in.det;
  h << "<h2>Cameras</h2>";
  for (size_t e = 0; e < det.cameras.size(); ++e) {
    const int cam = det.cameras[e];
    double covered = 0;
    const std::string coverage = CoverageSvg(det.views[e], det.widths[e], det.heights[e], &covered);
    int seen = 0;
    for (const TargetObservation& v : det.views[e]) seen += !v.empty();
    h << "<h3>cam" << cam << "</h3><div class='cam'><div>" << coverage << "<br><small>Detected corners per cell (" << det.widths[e] << "x" << det.heights[e]
      << "): " << fmt::format("{:.0f}% of the image covered", 100 * covered) << ", target in " << seen << " frame sets</small></div>";
    out->text += fmt::format("cam{}: target in {} frame sets, {:.0f}% of the image covered", cam, seen, 100 * covered);
    if (in.intr && e < (*in.intr)["cameras"].size()) IntrinsicsPart(in, e, h, out);
    if (in.models[e] && in.target) ResidualScatter(in, e, h);
    h << "</div>";
    out->text += "\n";
  }
}

// The rig as calibrated (camera 0's frame standing in for the IMU's: baselines only).
Rig CalibratedRig(const ReportInputs& in, std::ostringstream& h) {
  Rig calibrated;
  const nlohmann::json& cams = (*in.extr)["cameras"];
  for (size_t e = 0; e < cams.size(); ++e) {
    const std::vector<double> m = cams[e]["T_cam_cam0"].get<std::vector<double>>();
    Eigen::Matrix4d M;
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) M(r, c) = m[r * 4 + c];
    const Eigen::Matrix4d Minv = M.inverse();
    h << fmt::format("<tr><td>cam{}</td><td>{:.4f} {:.4f} {:.4f}</td><td>{:.3f} {:.3f} {:.3f}</td></tr>", in.det.cameras[e], Minv(0, 3), Minv(1, 3), Minv(2, 3),
                     Minv(0, 2), Minv(1, 2), Minv(2, 2));
    RigCamera c;
    c.model = e < in.models.size() && in.models[e] ? std::shared_ptr<const CameraModel>(in.models[e]->Clone()) : nullptr;
    Result<SE3> T = SE3::FromMatrix(M, 1e-6);
    if (T.ok()) c.T_cam_imu = *T;
    calibrated.cameras.push_back(c);
  }
  return calibrated;
}

void ExtrinsicsSection(const ReportInputs& in, std::ostringstream& h, ReportSummary* out) {
  const RecordingDetections& det = in.det;
  const nlohmann::json& extr = *in.extr;
  h << "<h2>Extrinsics</h2><p>" << fmt::format("Joint adjustment: rms {:.3f} px over {} frame sets.", extr.value("rms_px", 0.0), extr.value("frame_sets", 0))
    << "</p><table><tr><th>camera</th><th>position in cam" << det.cameras[0] << " (m)</th><th>optical axis in cam" << det.cameras[0] << "</th></tr>";
  out->text += fmt::format("extrinsics: joint rms {:.3f} px\n", extr.value("rms_px", 0.0));
  const Rig calibrated = CalibratedRig(in, h);
  h << "</table>";
  if (extr.contains("errors_px")) {
    h << fmt::format("<h3>Corner errors of the joint adjustment</h3><p>{} outlier corners left out after the first solve.</p>",
                     extr.value("outlier_corners", 0));
    ErrorsTable(extr["errors_px"], {{"", "corner (px)", 3}}, h);
  }
  h << "<h3>Links</h3><table><tr><th>pair</th><th>shared frame sets</th><th>spread of the per-view poses</th></tr>";
  for (const nlohmann::json& l : extr["links"]) {
    h << fmt::format("<tr><td>cam{}-cam{}</td><td>{}</td><td>{:.2f} deg, {:.1f} mm</td></tr>", l.value("a", 0), l.value("b", 0), l.value("shared_views", 0),
                     l.value("rotation_spread_deg", 0.0), 1e3 * l.value("translation_spread_m", 0.0));
  }
  h << "</table>";
  // Virtual stereo pairs (adjacent cameras) beside the recording's own calibration.
  Result<std::unique_ptr<formats::LogReader>> reader = formats::LogReader::Open(det.log);
  const Rig* recorded = reader.ok() && (*reader)->rig().ok() ? &*(*reader)->rig() : nullptr;
  h << "<h3>Adjacent pairs</h3><table><tr><th>pair</th><th>baseline (calibrated)</th><th>baseline (the log's calibration)</th><th>relative rotation "
       "difference</th></tr>";
  const size_t n = calibrated.cameras.size();
  for (size_t e = 0; e < n && n >= 2; ++e) {
    const size_t f = (e + 1) % n;
    Result<SE3> a = calibrated.T_ci_cj(static_cast<int>(e), static_cast<int>(f));
    if (!a.ok()) continue;
    std::string theirs = "-", rot = "-";
    if (recorded && det.cameras[e] < recorded->num_cameras() && det.cameras[f] < recorded->num_cameras()) {
      Result<SE3> b = recorded->T_ci_cj(det.cameras[e], det.cameras[f]);
      if (b.ok()) {
        theirs = fmt::format("{:.4f} m", b->translation().norm());
        rot = fmt::format("{:.3f} deg", 2 * std::asin(std::min(1.0, (a->so3().conjugate() * b->so3()).vec().norm())) * 180 / M_PI);
      }
    }
    h << fmt::format("<tr><td>cam{}-cam{}</td><td>{:.4f} m</td><td>{}</td><td>{}</td></tr>", det.cameras[e], det.cameras[f], a->translation().norm(), theirs,
                     rot);
    out->text += fmt::format("cam{}-cam{}: baseline {:.4f} m (the log's calibration: {}, rotation difference {})\n", det.cameras[e], det.cameras[f],
                             a->translation().norm(), theirs, rot);
  }
  h << "</table>";
}

void ImuSection(const ReportInputs& in, std::ostringstream& h, ReportSummary* out) {
  const nlohmann::json& imu = *in.imu;
  const std::vector<double> m = imu["T_cam0_imu"].get<std::vector<double>>();
  h << "<h2>Cameras to IMU</h2><table>"
    << fmt::format("<tr><th>T_cam{}_imu translation</th><td>{:.4f} {:.4f} {:.4f} m</td></tr>", in.det.cameras[0], m[3], m[7], m[11])
    << fmt::format("<tr><th>time offset (t_imu = t_cam + offset)</th><td>{:.3f} ms (cross-correlation: {:.3f} ms)</td></tr>",
                   1e3 * imu.value("time_offset_s", 0.0), 1e3 * imu.value("initial_time_offset_s", 0.0))
    << fmt::format("<tr><th>residuals</th><td>{:.3f} px, gyro {:.4f} rad/s, accel {:.3f} m/s&sup2;</td></tr>", imu.value("reprojection_rms_px", 0.0),
                   imu.value("gyro_rms", 0.0), imu.value("accel_rms", 0.0));
  if (imu.contains("std")) {
    const nlohmann::json& sd = imu["std"];
    const std::vector<double> t = sd.value("T_cam0_imu_translation_m", std::vector<double>(3, 0.0)),
                              r = sd.value("T_cam0_imu_rotation_deg", std::vector<double>(3, 0.0));
    const std::string line = fmt::format("translation [{:.2f} {:.2f} {:.2f}] mm, rotation [{:.4f} {:.4f} {:.4f}] deg, time offset {:.3f} ms", 1e3 * t[0],
                                         1e3 * t[1], 1e3 * t[2], r[0], r[1], r[2], 1e3 * sd.value("time_offset_s", 0.0));
    h << fmt::format("<tr><th>standard deviations (covariance at the solution; corners weighted as {} px, the IMU by its noise file)</th><td>",
                     imu.value("corner_sigma_px", 1.0))
      << line << "</td></tr>";
    out->text += "imu std: " + line + "\n";
  }
  if (!imu.value("time_offset_estimated", true)) h << "<tr><th>time offset</th><td>held at 0 (--no-time-offset)</td></tr>";
  h << "</table>";
  for (const nlohmann::json& w : imu.value("warnings", nlohmann::json::array())) {
    h << "<p><b>Warning:</b> " << HtmlEscape(w.get<std::string>()) << "</p>";
    out->text += "imu warning: " + w.get<std::string>() + "\n";
  }
  if (imu.contains("errors")) {
    h << fmt::format("<h3>Errors of the camera-IMU estimate</h3><p>{} outlier corners left out after the first solve.</p>", imu.value("outlier_corners", 0));
    ErrorsTable(imu["errors"], {{"corner_px", "corner (px)", 3}, {"gyro_rad_s", "gyroscope (rad/s)", 4}, {"accel_m_s2", "accelerometer (m/s&sup2;)", 3}}, h);
  }
  out->text += fmt::format("imu: time offset {:.3f} ms, residuals {:.3f} px, gyro {:.4f} rad/s, accel {:.3f} m/s^2\n", 1e3 * imu.value("time_offset_s", 0.0),
                           imu.value("reprojection_rms_px", 0.0), imu.value("gyro_rms", 0.0), imu.value("accel_rms", 0.0));
}

}  // namespace

Result<ReportSummary> WriteCalibrationReport(const std::string& dir) {
  OMNI_ASSIGN_OR_RETURN(const ReportInputs in, LoadReportInputs(dir));
  ReportSummary out;
  std::ostringstream h;
  h << "<!DOCTYPE html><html><head><meta charset='utf-8'><title>OmniKit calibration</title><style>"
       "body{font-family:sans-serif;margin:2em;max-width:1200px}table{border-collapse:collapse}td,th{border:1px solid #ccc;padding:3px 8px}"
       "th{background:#eee}.cam{display:flex;gap:2em;flex-wrap:wrap;align-items:flex-start}small{color:#666}</style></head><body>";
  h << "<h1>Rig calibration</h1><p>Log <code>" << HtmlEscape(in.det.log) << "</code>, target " << HtmlEscape(in.det.target) << ", " << in.det.t_ns.size()
    << " frame sets.</p>";
  out.text += fmt::format("{}: {} frame sets\n", in.det.log, in.det.t_ns.size());
  CamerasSection(in, h, &out);
  if (in.extr) ExtrinsicsSection(in, h, &out);
  if (in.imu) ImuSection(in, h, &out);
  h << "</body></html>\n";
  out.html_path = dir + "/report.html";
  OMNI_RETURN_IF_ERROR(WriteFileAtomically(out.html_path, h.str()));
  return out;
}

}  // namespace omni::calibration
