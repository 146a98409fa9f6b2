#include "omni/evaluation/trajectory_eval.h"

#include <fmt/format.h>

#include <algorithm>

#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <set>

#include "omni/core/file_util.h"
#include "omni/core/time.h"
#include "omni/evaluation/svg.h"
#include "omni/formats/rosbag.h"
#include "omni/formats/trajectory_io.h"

namespace omni::evaluation {

using nlohmann::ordered_json;

namespace {

Result<LoadedTrajectory> LoadFromBag(const std::string& path, const TrajectorySource& src) {
  LoadedTrajectory out;
  OMNI_ASSIGN_OR_RETURN(auto bag, formats::OpenBag(path));
  const auto conns = bag->info().ConnectionsOf(src.topic);
  auto available = [&] {
    std::vector<std::string> t;
    for (const auto& c : bag->info().connections) {
      if (formats::IsPoseType(c.type) || formats::IsTfType(c.type)) t.push_back(c.topic + " (" + c.type + ")");
    }
    return t.empty() ? std::string("none") : fmt::format("{}", fmt::join(t, ", "));
  };
  if (src.topic.empty() || conns.empty()) {
    return NotFoundError(fmt::format("{}: no topic '{}' (pose topics there: {})", path, src.topic, available()));
  }
  const std::string type = conns[0]->type;
  const bool tf = formats::IsTfType(type);
  if (!tf && !formats::IsPoseType(type)) {
    return InvalidArgumentError(fmt::format("{}: topic '{}' is {}, not a pose, odometry, transform or tf topic", path, src.topic, type));
  }
  if (tf && src.child_frame.empty()) {
    return InvalidArgumentError(fmt::format("{}: '{}' is tf: name the transform with --ref-frame/--est-frame and --child-frame", path, src.topic));
  }
  std::set<std::string> frames_seen;
  OMNI_RETURN_IF_ERROR(bag->Read(
      [&](const formats::BagConnection& c, int64_t, std::string_view data) -> Status {
        if (tf) {
          Result<std::vector<formats::BagTransform>> transforms = formats::DecodeTfMessage(c.type, data);
          if (!transforms.ok()) return transforms.status().WithContext(fmt::format("{} {}", path, src.topic));
          for (const auto& t : *transforms) {
            frames_seen.insert(t.parent + " -> " + t.child);
            if (src.Names(t.parent, t.child)) out.poses.push_back(t.pose);
          }
          return Status::Ok();
        }
        Result<formats::StampedPose> p = formats::DecodePoseMessage(c.type, data);
        if (!p.ok()) return p.status().WithContext(fmt::format("{} {}", path, src.topic));
        out.poses.push_back(*p);
        return Status::Ok();
      },
      {src.topic}));
  if (out.poses.empty()) {
    return NotFoundError(
        fmt::format("{}: no poses on '{}'{}", path, src.topic,
                    tf ? fmt::format(" from '{}' to '{}' (transforms there: {})", src.frame, src.child_frame, fmt::join(frames_seen, ", ")) : ""));
  }
  out.info.format = "bag";
  OMNI_RETURN_IF_ERROR(formats::ValidateTrajectory(path + " " + src.topic, &out.poses, {}, &out.info));
  out.warnings = out.info.Warnings(path + " " + src.topic);
  for (const auto& w : bag->info().warnings) out.warnings.push_back(w);
  return out;
}

}  // namespace

Result<LoadedTrajectory> LoadTrajectory(const std::string& path, const TrajectorySource& src) {
  const std::string& topic = src.topic;
  LoadedTrajectory out;
  if (formats::IsBag(path)) return LoadFromBag(path, src);
  if (path.size() > 5 && path.compare(path.size() - 5, 5, ".mcap") == 0) {
    // An OmniKit log or any ROS 2 bag's MCAP: pose-type topics, or tf with the frames named.
    OMNI_ASSIGN_OR_RETURN(std::unique_ptr<formats::LogReader> reader, formats::LogReader::Open(path));
    formats::LogReader::Callbacks cb;
    std::set<std::string> frames_seen;
    std::vector<StampedPose> from_tf;
    cb.on_transform = [&](const std::string& t, const std::string& parent, const std::string& child, const StampedPose& p) {
      if (t != topic) return Status::Ok();
      frames_seen.insert(parent + " -> " + child);
      if (src.Names(parent, child)) from_tf.push_back(p);
      return Status::Ok();
    };
    cb.on_pose = [&](const std::string& t, const StampedPose& p) {
      if (t == topic) out.poses.push_back(p);
      return Status::Ok();
    };
    OMNI_RETURN_IF_ERROR(reader->Read(cb));
    if (out.poses.empty()) out.poses = std::move(from_tf);
    if (out.poses.empty()) {
      return NotFoundError(fmt::format(
          "{}: no poses on topic '{}'{}", path, topic,
          frames_seen.empty()       ? ""
          : src.child_frame.empty() ? fmt::format(" (a tf topic: name the transform with --child-frame; transforms there: {})", fmt::join(frames_seen, ", "))
                                    : fmt::format(" from '{}' to '{}' (transforms there: {})", src.frame, src.child_frame, fmt::join(frames_seen, ", "))));
    }
    out.info.format = "log";
    OMNI_RETURN_IF_ERROR(formats::ValidateTrajectory(path + " " + topic, &out.poses, {}, &out.info));
    out.warnings = out.info.Warnings(path + " " + topic);
    return out;
  }
  OMNI_ASSIGN_OR_RETURN(out.poses, formats::ReadTrajectory(path, &out.info, src.kitti_times));
  out.warnings = out.info.Warnings(path);
  return out;
}

Result<TrajectoryEvalResult> EvaluateTrajectory(const LoadedTrajectory& ref, const LoadedTrajectory& est, TrajectoryEvalOptions options) {
  if (ref.info.stamped != est.info.stamped) {
    return InvalidArgumentError(fmt::format("{} has no stamps (KITTI) but {} has: give the KITTI file its times file (--{}-times)",
                                            ref.info.stamped ? options.est_path : options.ref_path, ref.info.stamped ? options.ref_path : options.est_path,
                                            ref.info.stamped ? "est" : "ref"));
  }
  if (!ref.info.stamped && ref.poses.size() != est.poses.size()) {
    return InvalidArgumentError(fmt::format("KITTI files without stamps pair by index and must hold as many poses: {} has {}, {} has {}", options.ref_path,
                                            ref.poses.size(), options.est_path, est.poses.size()));
  }
  options.warnings.insert(options.warnings.end(), ref.warnings.begin(), ref.warnings.end());
  options.warnings.insert(options.warnings.end(), est.warnings.begin(), est.warnings.end());
  return EvaluateTrajectory(ref.poses, est.poses, options);
}

namespace {

// The warnings of EvaluateTrajectory's contract (trajectory_eval.h), each with what to do instead.
void AddPlausibilityWarnings(TrajectoryEvalResult* r) {
  std::vector<std::string>& w = r->options.warnings;
  const Alignment method = r->options.alignment;
  if (!r->options.relative) {
    r->alignment_check = CheckAlignment(r->aligned, method, r->alignment, r->translation.rmse, r->options.n_to_align);
    const AlignmentCheck& c = r->alignment_check;
    if (c.IllConditioned(kIllConditionedDeg)) {
      const Eigen::Vector3d& u = c.weak_axis;
      if (method == Alignment::kPosYaw) {
        w.push_back(
            fmt::format("ill-conditioned alignment: the reference's positions spread only {:.1f} mm horizontally, so a residual of "
                        "{:.1f} mm can turn the yaw by up to {:.1f} deg; the rotation errors are not meaningful (a hovering flight: "
                        "use --align origin, or a longer stretch)",
                        1e3 * c.lever_m, 1e3 * r->translation.rmse, c.sensitivity_deg));
      } else {
        w.push_back(
            fmt::format("ill-conditioned alignment: the reference's positions lie within {:.1f} mm (RMS) of an axis along "
                        "({:.2f}, {:.2f}, {:.2f}), so a residual of {:.1f} mm can turn the {} alignment by up to {:.1f} deg about it "
                        "(it tilted the estimate by {:.2f} deg); a short or straight path does not fix roll and pitch. For a VIO "
                        "estimate (gravity known) use --align posyaw",
                        1e3 * c.lever_m, u.x(), u.y(), u.z(), 1e3 * r->translation.rmse, ToString(method), c.sensitivity_deg, c.tilt_deg));
      }
    }
  }
  const char* kind = r->options.relative ? "relative rotation error" : "rotation error after the alignment";
  if (r->n > 0 && r->rotation_deg.median > kImplausibleRotationDeg) {
    w.push_back(
        fmt::format("implausible {}: median {:.1f} deg (over {:.0f} deg): wrong reference? Check that both files are of the same "
                    "flight and the same body frame (T_world_imu against a T_world_cam or a motion-capture body frame that is "
                    "not the IMU's gives a constant rotation error)",
                    kind, r->rotation_deg.median, kImplausibleRotationDeg));
  }
  if (!r->options.relative && r->n > 0 && r->translation.rmse > std::max(0.25 * r->length_m, kImplausibleTranslationM)) {
    w.push_back(
        fmt::format("implausible translation error: rmse {:.3f} m over a {:.3f} m path (more than a quarter of it): wrong "
                    "reference, or a failed estimate? Check the files and their time bases (--t-offset)",
                    r->translation.rmse, r->length_m));
  }
}

}  // namespace

Result<TrajectoryEvalResult> EvaluateTrajectory(const std::vector<StampedPose>& ref, const std::vector<StampedPose>& est,
                                                const TrajectoryEvalOptions& options) {
  TrajectoryEvalResult r;
  r.options = options;
  OMNI_ASSIGN_OR_RETURN(Association assoc, Associate(ref, est, options.association));
  OMNI_ASSIGN_OR_RETURN(r.alignment, Align(assoc, options.alignment, options.n_to_align));
  r.aligned.est = std::move(assoc.est);
  ApplyAlignmentTo(&r.aligned.est, r.alignment);
  r.aligned.ref = std::move(assoc.ref);
  r.length_m = PathLength(r.aligned.ref);
  if (options.relative) {
    OMNI_ASSIGN_OR_RETURN(const auto pairs, RpePairs(r.aligned.est, options.delta, options.delta_unit));
    r.errors = ComputeRpe(r.aligned, pairs);
  } else {
    r.errors = ComputeApe(r.aligned);
  }
  r.n = r.errors.translation_m.size();
  r.translation = ComputeStatistics(r.errors.translation_m);
  r.rotation_deg = ComputeStatistics(r.errors.rotation_deg);
  r.full = ComputeStatistics(r.errors.full);
  AddPlausibilityWarnings(&r);
  std::vector<double> lengths = options.drift_lengths_m;
  if (lengths.empty() && r.length_m > 0) {
    for (double f : {0.1, 0.2, 0.3, 0.4, 0.5}) lengths.push_back(std::round(f * r.length_m * 10) / 10);
  }
  r.drift = ComputeDrift(r.aligned, lengths);
  return r;
}

namespace {

ordered_json StatsJson(const ErrorStatistics& s) {
  return ordered_json{{"rmse", s.rmse}, {"mean", s.mean}, {"median", s.median}, {"std", s.std}, {"min", s.min}, {"max", s.max}, {"sse", s.sse}};
}

}  // namespace

std::string TrajectoryEvalResult::ToJson() const {
  ordered_json j;
  j["kind"] = options.relative ? "rpe" : "ate";
  j["sequence"] = options.sequence;
  j["method"] = options.method;
  j["ref"] = options.ref_path;
  j["est"] = options.est_path;
  j["n"] = n;
  j["align"] = ToString(options.alignment);
  j["scale"] = alignment.scale;
  const Eigen::Matrix4d T = alignment.T_ref_est.Matrix();
  j["T_ref_est"] = ordered_json::array();
  for (int i = 0; i < 4; ++i) j["T_ref_est"].push_back({T(i, 0), T(i, 1), T(i, 2), T(i, 3)});
  j["length_m"] = length_m;
  j["t_max_diff"] = options.association.max_diff_s;
  j["t_offset"] = options.association.offset_s;
  if (options.relative) {
    j["delta"] = options.delta;
    j["delta_unit"] = ToString(options.delta_unit);
  }
  j["translation"] = StatsJson(translation);
  j["rotation_deg"] = StatsJson(rotation_deg);
  j["full"] = StatsJson(full);
  j["drift"] = ordered_json::array();
  for (const auto& d : drift) {
    j["drift"].push_back({{"length_m", d.length_m}, {"count", d.count}, {"mean_percent", d.mean_percent}, {"rmse_percent", d.rmse_percent}});
  }
  if (!options.relative) {
    const Eigen::Vector3d& u = alignment_check.weak_axis;
    j["alignment_check"] = {{"lever_m", alignment_check.lever_m},
                            {"weak_axis", {u.x(), u.y(), u.z()}},
                            {"sensitivity_deg", alignment_check.sensitivity_deg},
                            {"tilt_deg", alignment_check.tilt_deg},
                            {"extent_m", alignment_check.extent_m},
                            {"ill_conditioned", alignment_check.IllConditioned(kIllConditionedDeg)}};
  }
  j["warnings"] = options.warnings;
  return j.dump(2) + "\n";
}

std::string TrajectoryEvalResult::ToText() const {
  const char* kind = options.relative ? "RPE" : "APE";
  std::string s = fmt::format("{} ({} pairs, align {}{}, reference length {:.3f} m{})\n", kind, n, ToString(options.alignment),
                              options.alignment == Alignment::kSim3 ? fmt::format(", scale {:.6f}", alignment.scale) : "", length_m,
                              options.relative ? fmt::format(", delta {} {}", options.delta, ToString(options.delta_unit)) : "");
  auto row = [&](const char* name, const ErrorStatistics& st) {
    s += fmt::format("  {:<14} rmse {:.6f}  mean {:.6f}  median {:.6f}  std {:.6f}  min {:.6f}  max {:.6f}  sse {:.6f}\n", name, st.rmse, st.mean, st.median,
                     st.std, st.min, st.max, st.sse);
  };
  row("translation m", translation);
  row("rotation deg", rotation_deg);
  row("full", full);
  for (const std::string& w : options.warnings) s += "  warning: " + w + "\n";
  for (const auto& d : drift) {
    // A reference that barely moves (a standing rig) has no meaningful drift in percent.
    if (d.count && d.length_m > 0 && std::isfinite(d.mean_percent))
      s += fmt::format("  drift over {:.1f} m: {:.3f}% mean, {:.3f}% rmse ({} segments)\n", d.length_m, d.mean_percent, d.rmse_percent, d.count);
  }
  return s;
}

std::string TrajectoryEvalResult::ToHtml() const {
  Series ref{"reference", "#222222", {}, {}}, est{"estimate (aligned)", "#d9480f", {}, {}};
  for (const auto& p : aligned.ref) {
    ref.x.push_back(p.pose.translation().x());
    ref.y.push_back(p.pose.translation().y());
  }
  for (const auto& p : aligned.est) {
    est.x.push_back(p.pose.translation().x());
    est.y.push_back(p.pose.translation().y());
  }
  Series err{"translation error", "#1c7ed6", {}, errors.translation_m};
  const int64_t t0 = errors.t_ns.empty() ? 0 : errors.t_ns.front();
  for (int64_t t : errors.t_ns) err.x.push_back(NsToSeconds(t - t0));
  const char* kind = options.relative ? "RPE" : "APE";
  PlotOptions top{640, 480, "Top view", "x [m]", "y [m]", true};
  PlotOptions over_time{640, 300, std::string(kind) + " translation error over time", "t [s]", "error [m]"};
  PlotOptions hist{640, 300, std::string(kind) + " translation error histogram", "error [m]", "pairs"};
  std::string html = "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"><title>OmniKit " + std::string(kind) +
                     "</title><style>body{font-family:sans-serif;max-width:1340px;margin:24px auto}table{border-collapse:collapse}"
                     "td,th{border:1px solid #ccc;padding:4px 10px;text-align:right}th{background:#f3f3f3}</style></head><body>\n";
  html += fmt::format("<h1>{} {}{}</h1>\n", kind, HtmlEscape(options.sequence), options.method.empty() ? "" : " — " + HtmlEscape(options.method));
  html += fmt::format("<p>reference <code>{}</code>, estimate <code>{}</code>; {} pairs, alignment {}, scale {:.6f}, reference length {:.3f} m{}</p>\n",
                      HtmlEscape(options.ref_path), HtmlEscape(options.est_path), n, ToString(options.alignment), alignment.scale, length_m,
                      options.relative ? fmt::format(", delta {} {}", options.delta, ToString(options.delta_unit)) : "");
  if (!options.warnings.empty()) {
    html += "<div style=\"border:2px solid #d9480f;background:#fff4e6;padding:6px 12px\"><b>Warnings</b><ul>\n";
    for (const std::string& w : options.warnings) html += "<li>" + HtmlEscape(w) + "</li>\n";
    html += "</ul></div>\n";
  }
  html += "<table><tr><th></th><th>rmse</th><th>mean</th><th>median</th><th>std</th><th>min</th><th>max</th><th>sse</th></tr>\n";
  auto row = [&](const char* name, const ErrorStatistics& s) {
    html += fmt::format("<tr><th>{}</th><td>{:.6f}</td><td>{:.6f}</td><td>{:.6f}</td><td>{:.6f}</td><td>{:.6f}</td><td>{:.6f}</td><td>{:.6f}</td></tr>\n", name,
                        s.rmse, s.mean, s.median, s.std, s.min, s.max, s.sse);
  };
  row("translation [m]", translation);
  row("rotation [deg]", rotation_deg);
  row("full", full);
  html += "</table>\n<div>" + LinePlotSvg({ref, est}, top) + "</div>\n<div>" + LinePlotSvg({err}, over_time) + "</div>\n<div>" +
          HistogramSvg(errors.translation_m, 40, hist) + "</div>\n";
  html += "<h2>Drift over travelled distance</h2><table><tr><th>segment [m]</th><th>segments</th><th>mean [%]</th><th>rmse [%]</th></tr>\n";
  for (const auto& d : drift) {
    html += fmt::format("<tr><td>{:.1f}</td><td>{}</td><td>{:.3f}</td><td>{:.3f}</td></tr>\n", d.length_m, d.count, d.mean_percent, d.rmse_percent);
  }
  return html + "</table>\n<p>Definitions follow evo (association, Umeyama alignment, APE/RPE); see the OmniKit README.</p></body></html>\n";
}

Result<std::string> ResultsTable(const std::vector<std::string>& paths, bool csv) {
  if (paths.empty()) return InvalidArgumentError("no result files given");
  std::string out = csv ? "sequence,method,metric,align,rmse_m,mean_m,length_m,n\n"
                        : "| sequence | method | metric | align | RMSE [m] | mean [m] | length [m] | pairs |\n|---|---|---|---|---:|---:|---:|---:|\n";
  for (const std::string& path : paths) {
    OMNI_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(text);
    } catch (const nlohmann::json::parse_error& e) {
      return ParseError(path + ": invalid JSON: " + e.what());
    }
    for (const char* key : {"kind", "n", "align", "length_m", "translation"}) {
      if (!j.contains(key)) return ParseError(path + ": missing key '" + key + "' (not an omni eval ate/rpe result)");
    }
    if (!j["translation"].contains("rmse") || !j["translation"].contains("mean")) {
      return ParseError(path + ": missing key 'translation.rmse'");
    }
    const std::string stem = std::filesystem::path(path).stem().string();
    const std::string seq = j.value("sequence", "").empty() ? stem : j.value("sequence", "");
    const std::string method = j.value("method", "");
    const std::string metric = j["kind"].get<std::string>() == "rpe" ? fmt::format("RPE {} {}", j.value("delta", 0.0), j.value("delta_unit", "")) : "ATE";
    const double rmse = j["translation"]["rmse"], mean = j["translation"]["mean"], len = j["length_m"];
    const size_t n = j["n"];
    if (csv) {
      out += fmt::format("{},{},{},{},{:.6f},{:.6f},{:.3f},{}\n", seq, method, metric, j["align"].get<std::string>(), rmse, mean, len, n);
    } else {
      out += fmt::format("| {} | {} | {} | {} | {:.4f} | {:.4f} | {:.2f} | {} |\n", seq, method, metric, j["align"].get<std::string>(), rmse, mean, len, n);
    }
  }
  return out;
}

Result<AlignmentResult> ReadAlignmentJson(const std::string& path, AlignmentJsonInfo* info) {
  OMNI_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object() || !j.contains("T_ref_est") || !j["T_ref_est"].is_array() || j["T_ref_est"].size() != 4) {
    return ParseError(path + ": not an `omni eval ate --json` result (no 4x4 T_ref_est)");
  }
  Eigen::Matrix4d T;
  for (int r = 0; r < 4; ++r) {
    const nlohmann::json& row = j["T_ref_est"][r];
    if (!row.is_array() || row.size() != 4) return ParseError(path + ": T_ref_est row " + std::to_string(r) + " is not 4 numbers");
    for (int c = 0; c < 4; ++c) {
      if (!row[c].is_number()) return ParseError(path + ": T_ref_est row " + std::to_string(r) + " is not 4 numbers");
      T(r, c) = row[c].get<double>();
    }
  }
  AlignmentResult a;
  a.T_ref_est = SE3(Eigen::Matrix3d(T.topLeftCorner<3, 3>()), Eigen::Vector3d(T.topRightCorner<3, 1>()));
  const auto scale = j.find("scale");
  if (scale != j.end()) {
    if (!scale->is_number() || !(scale->get<double>() > 0)) return ParseError(path + ": scale must be a positive number");
    a.scale = scale->get<double>();
  }
  if (info != nullptr) {
    *info = AlignmentJsonInfo{};
    if (j.contains("align") && j["align"].is_string()) info->align = j["align"].get<std::string>();
    if (j.contains("ref") && j["ref"].is_string()) info->ref = j["ref"].get<std::string>();
    if (j.contains("est") && j["est"].is_string()) info->est = j["est"].get<std::string>();
    if (j.contains("warnings") && j["warnings"].is_array()) {
      for (const auto& w : j["warnings"]) {
        if (w.is_string()) info->warnings.push_back(w.get<std::string>());
      }
    }
  }
  return a;
}

}  // namespace omni::evaluation
