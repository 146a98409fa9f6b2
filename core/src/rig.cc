#include "omni/core/rig.h"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "omni/core/data_files.h"
#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/core/options.h"

namespace omni {
namespace {

// Kalibr's names for a model: camera_model, distortion_model, and how many of the parameters are
// `intrinsics` (the rest are `distortion_coeffs`).
struct KalibrNames {
  const char* camera_model;
  const char* distortion_model;
  int num_intrinsics;
};

KalibrNames ToKalibr(CameraModelType type) {
  switch (type) {
    case CameraModelType::kPinholeRadtan:
      return {"pinhole", "radtan", 4};
    case CameraModelType::kPinholeEquidistant:
      return {"pinhole", "equidistant", 4};
    case CameraModelType::kMeiRadtan:
      return {"omni", "radtan", 5};
    case CameraModelType::kDoubleSphere:
      return {"ds", "none", 6};
    case CameraModelType::kExtendedUnified:
      return {"eucm", "none", 6};
    case CameraModelType::kCylindrical:
      return {"cylindrical", "none", 4};
  }
  return {"?", "?", 0};
}

// Maps Kalibr's (camera_model, distortion_model) to a model. 'none' distortion on pinhole/omni
// becomes radtan with zero coefficients (the same projection).
Result<CameraModelType> FromKalibr(const std::string& camera_model, std::string distortion_model) {
  if (distortion_model == "radial-tangential") distortion_model = "radtan";  // EuRoC's spelling.
  if (camera_model == "pinhole" && (distortion_model == "radtan" || distortion_model == "none")) {
    return CameraModelType::kPinholeRadtan;
  }
  if (camera_model == "pinhole" && distortion_model == "equidistant") return CameraModelType::kPinholeEquidistant;
  if (camera_model == "omni" && (distortion_model == "radtan" || distortion_model == "none")) {
    return CameraModelType::kMeiRadtan;
  }
  if (camera_model == "ds" && distortion_model == "none") return CameraModelType::kDoubleSphere;
  if (camera_model == "eucm" && distortion_model == "none") return CameraModelType::kExtendedUnified;
  if (camera_model == "cylindrical" && distortion_model == "none") return CameraModelType::kCylindrical;
  return UnimplementedError("camera_model '" + camera_model + "' with distortion_model '" + distortion_model +
                            "' is not supported (supported: pinhole+radtan, pinhole+equidistant, "
                            "omni+radtan, ds, eucm, cylindrical; 'none' distortion on pinhole/omni)");
}

// Reads a 4x4 transform given as four rows of four numbers, or as an OpenCV-style map
// {rows: 4, cols: 4, data: [16 numbers]}.
Result<SE3> ReadTransform(YamlReader& r, const std::string& key) {
  const YAML::Node n = r.Raw(key);
  Eigen::Matrix4d T;
  auto bad = [&](const std::string& why) { return InvalidArgumentError(r.Where(key) + ": key '" + r.KeyPath(key) + "': " + why); };
  try {
    if (n.IsSequence()) {
      if (n.size() != 4) return bad("expected 4 rows of 4 numbers, got " + std::to_string(n.size()) + " rows");
      for (int i = 0; i < 4; ++i) {
        if (!n[i].IsSequence() || n[i].size() != 4) return bad("row " + std::to_string(i) + " is not 4 numbers");
        for (int j = 0; j < 4; ++j) T(i, j) = n[i][j].as<double>();
      }
    } else if (n.IsMap() && n["data"]) {
      const YAML::Node d = n["data"];
      if (!d.IsSequence() || d.size() != 16) return bad("'data' must hold 16 numbers");
      for (int i = 0; i < 16; ++i) T(i / 4, i % 4) = d[i].as<double>();
    } else {
      return bad("expected a 4x4 matrix");
    }
  } catch (const YAML::Exception&) {
    return bad("matrix entries must be numbers");
  }
  Result<SE3> se3 = SE3::FromMatrix(T, 1e-5);
  if (!se3.ok()) return bad(se3.status().message());
  return se3;
}

void EmitTransform(YAML::Emitter& out, const char* key, const SE3& T) {
  const Eigen::Matrix4d M = T.Matrix();
  out << YAML::Key << key << YAML::Value << YAML::BeginSeq;
  for (int i = 0; i < 4; ++i) {
    out << YAML::Flow << YAML::BeginSeq;
    for (int j = 0; j < 4; ++j) out << M(i, j);
    out << YAML::EndSeq;
  }
  out << YAML::EndSeq;
}

template <typename T>
void EmitFlowList(YAML::Emitter& out, const char* key, const std::vector<T>& v) {
  out << YAML::Key << key << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (const T& x : v) out << x;
  out << YAML::EndSeq;
}

Result<std::shared_ptr<const CameraModel>> MakeModel(CameraModelType type, const std::vector<double>& p, int w, int h, const std::string& where) {
  Eigen::VectorXd params = Eigen::Map<const Eigen::VectorXd>(p.data(), static_cast<Eigen::Index>(p.size()));
  auto model = CameraModel::Create(type, params, w, h);
  if (!model.ok()) return model.status().WithContext(where);
  return std::shared_ptr<const CameraModel>(std::move(model).value());
}

bool IsCamKey(const std::string& key, int* index) {
  if (key.size() < 4 || key.compare(0, 3, "cam") != 0) return false;
  for (size_t i = 3; i < key.size(); ++i) {
    if (key[i] < '0' || key[i] > '9') return false;
  }
  *index = std::stoi(key.substr(3));
  return true;
}

Result<RigCamera> ReadKalibrCamera(YamlReader& r, const std::string& name) {
  RigCamera cam;
  cam.name = name;
  std::string camera_model, distortion_model = "none";
  std::vector<double> intrinsics, distortion;
  std::vector<int> resolution;
  r.Require("camera_model", &camera_model);
  r.Read("distortion_model", &distortion_model);
  r.Require("intrinsics", &intrinsics);
  r.Read("distortion_coeffs", &distortion);
  r.Require("resolution", &resolution);
  r.Read("rostopic", &cam.rostopic);
  r.Read("cam_overlaps", &cam.overlaps);
  r.Read("timeshift_cam_imu", &cam.timeshift_cam_imu_s);
  OMNI_RETURN_IF_ERROR(r.status());
  if (r.Has("T_cam_imu")) {
    OMNI_ASSIGN_OR_RETURN(cam.T_cam_imu, ReadTransform(r, "T_cam_imu"));
  } else if (r.Has("T_imu_cam")) {  // OpenVINS writes the inverse under this name.
    OMNI_ASSIGN_OR_RETURN(const SE3 T_imu_cam, ReadTransform(r, "T_imu_cam"));
    cam.T_cam_imu = T_imu_cam.Inverse();
  }
  if (r.Has("T_cn_cnm1")) {
    OMNI_ASSIGN_OR_RETURN(cam.T_cn_cnm1, ReadTransform(r, "T_cn_cnm1"));
  }
  if (resolution.size() != 2) {
    return InvalidArgumentError(r.Where("resolution") + ": key '" + r.KeyPath("resolution") + "': expected [width, height]");
  }
  Result<CameraModelType> type = FromKalibr(camera_model, distortion_model);
  if (!type.ok()) return type.status().WithContext(r.Where("camera_model") + ": " + name);
  const KalibrNames names = ToKalibr(*type);
  if (static_cast<int>(intrinsics.size()) != names.num_intrinsics) {
    return InvalidArgumentError(fmt::format("{}: key '{}': {} takes {} intrinsics, got {}", r.Where("intrinsics"), r.KeyPath("intrinsics"), camera_model,
                                            names.num_intrinsics, intrinsics.size()));
  }
  const int num_dist = NumParams(*type) - names.num_intrinsics;
  if (distortion_model == "none" && distortion.empty()) distortion.assign(num_dist, 0.0);
  if (static_cast<int>(distortion.size()) != num_dist) {
    return InvalidArgumentError(fmt::format("{}: key '{}': {} takes {} coefficients, got {}", r.Where("distortion_coeffs"), r.KeyPath("distortion_coeffs"),
                                            distortion_model, num_dist, distortion.size()));
  }
  std::vector<double> params = intrinsics;
  params.insert(params.end(), distortion.begin(), distortion.end());
  OMNI_ASSIGN_OR_RETURN(cam.model, MakeModel(*type, params, resolution[0], resolution[1], r.Where("") + ": " + name));
  return cam;
}

// Logs (does not fail on) keys nobody read: calibration files carry tool-specific extras.
void WarnUnknownKeys(const YamlReader& r) {
  const Status s = r.Finish();
  if (!s.ok()) LogWarning("{} (ignored)", s.message());
}

double Mean3(const nlohmann::json& j) {
  if (j.is_array() && j.size() == 3) return (j[0].get<double>() + j[1].get<double>() + j[2].get<double>()) / 3.0;
  return j.get<double>();
}

}  // namespace

Status ImuNoise::Validate() const {
  const std::pair<const char*, double> fields[] = {{"accelerometer_noise_density", accelerometer_noise_density},
                                                   {"accelerometer_random_walk", accelerometer_random_walk},
                                                   {"gyroscope_noise_density", gyroscope_noise_density},
                                                   {"gyroscope_random_walk", gyroscope_random_walk}};
  for (const auto& [name, value] : fields) {
    if (!std::isfinite(value) || value < 0) {
      return InvalidArgumentError(fmt::format("{} = {} must be finite and >= 0", name, value));
    }
  }
  if (!(update_rate_hz >= 0) || !std::isfinite(update_rate_hz)) {
    return InvalidArgumentError(fmt::format("update_rate = {} must be positive (or 0: unknown)", update_rate_hz));
  }
  return Status::Ok();
}

std::string ListRigCameras(const Rig& rig) {
  std::string s = fmt::format("{} camera{}", rig.num_cameras(), rig.num_cameras() == 1 ? "" : "s");
  for (int i = 0; i < rig.num_cameras(); ++i) s += fmt::format("{} {} ({})", i == 0 ? ":" : ",", i, rig.cameras[i].name);
  return s;
}

Status CheckCameraSelection(const Rig& rig, const std::vector<int>& cameras) {
  for (size_t k = 0; k < cameras.size(); ++k) {
    const int c = cameras[k];
    if (c < 0 || c >= rig.num_cameras()) {
      return InvalidArgumentError(fmt::format("--cameras: camera {} is not in the rig, which has {}", c, ListRigCameras(rig)));
    }
    for (size_t j = 0; j < k; ++j) {
      if (cameras[j] == c)
        return InvalidArgumentError(fmt::format("--cameras: camera {} is given twice (each camera once: the rig has {})", c, ListRigCameras(rig)));
    }
  }
  return Status::Ok();
}

bool Rig::HasImuExtrinsics() const {
  if (cameras.empty()) return false;
  for (const auto& c : cameras) {
    if (!c.T_cam_imu) return false;
  }
  return true;
}

Result<SE3> Rig::T_ci_cj(int i, int j) const {
  const int n = num_cameras();
  if (i < 0 || j < 0 || i >= n || j >= n) {
    return OutOfRangeError(fmt::format("camera index {} or {} outside the rig's {} cameras", i, j, n));
  }
  if (cameras[i].T_cam_imu && cameras[j].T_cam_imu) return *cameras[i].T_cam_imu * cameras[j].T_cam_imu->Inverse();
  // Chain T_ck_c0 = T_ck_ckm1 * T_ckm1_c0.
  auto T_ck_c0 = [&](int k) -> Result<SE3> {
    SE3 T;
    for (int m = 1; m <= k; ++m) {
      if (!cameras[m].T_cn_cnm1) {
        return NotFoundError("camera " + cameras[m].name + " has neither T_cam_imu nor T_cn_cnm1");
      }
      T = *cameras[m].T_cn_cnm1 * T;
    }
    return T;
  };
  OMNI_ASSIGN_OR_RETURN(const SE3 Ti, T_ck_c0(i));
  OMNI_ASSIGN_OR_RETURN(const SE3 Tj, T_ck_c0(j));
  return Ti * Tj.Inverse();
}

namespace {

struct ChainDisagreement {
  std::string line;
  double m = 0, deg = 0;
};

std::vector<ChainDisagreement> ChainDisagreements(const Rig& rig) {
  std::vector<ChainDisagreement> out;
  for (int i = 1; i < rig.num_cameras(); ++i) {
    const RigCamera& c = rig.cameras[i];
    if (!c.T_cn_cnm1 || !c.T_cam_imu || !rig.cameras[i - 1].T_cam_imu) continue;
    const SE3 from_imu = *c.T_cam_imu * rig.cameras[i - 1].T_cam_imu->Inverse();
    const SE3 diff = from_imu.Inverse() * *c.T_cn_cnm1;
    ChainDisagreement d;
    d.m = (from_imu.translation() - c.T_cn_cnm1->translation()).norm();
    d.deg = LogSO3(diff.so3()).norm() * 180.0 / M_PI;
    d.line = fmt::format("{}: T_cn_cnm1 differs from T_cam_imu by {:.2f} cm, {:.2f} deg", c.name, 100.0 * d.m, d.deg);
    out.push_back(d);
  }
  return out;
}

}  // namespace

std::vector<std::string> Rig::ExtrinsicsConsistency() const {
  std::vector<std::string> lines;
  for (const ChainDisagreement& d : ChainDisagreements(*this)) lines.push_back(d.line);
  return lines;
}

std::vector<std::string> Rig::ExtrinsicsContradictions(double max_m, double max_deg) const {
  std::vector<std::string> lines;
  for (const ChainDisagreement& d : ChainDisagreements(*this)) {
    if (d.m > max_m || d.deg > max_deg) lines.push_back(d.line);
  }
  return lines;
}

Status CheckRigExtrinsics(const Rig& rig, const std::string& source, bool strict) {
  const std::vector<std::string> bad = rig.ExtrinsicsContradictions();
  if (bad.empty()) return Status::Ok();
  std::string all;
  for (const std::string& l : bad) all += (all.empty() ? "" : "; ") + l;
  const std::string tolerance = fmt::format("over {:g} cm or {:g} deg", 100 * Rig::kChainToleranceM, Rig::kChainToleranceDeg);
  if (strict) {
    return InvalidArgumentError(source + ": the camera chain contradicts the IMU extrinsics (" + tolerance + "): " + all +
                                " (refused with --strict; T_cam_imu is what would be used)");
  }
  for (const std::string& l : bad) LogWarning("{}: {} ({}; T_cam_imu is used; --strict refuses)", source, l, tolerance);
  return Status::Ok();
}

Result<double> Rig::OverlapFraction(int i, int j, int grid_step_px) const {
  OMNI_ASSIGN_OR_RETURN(const SE3 T_j_i, T_ci_cj(j, i));
  const CameraModel& ci = *cameras[i].model;
  const CameraModel& cj = *cameras[j].model;
  const Eigen::Matrix3d R_j_i = T_j_i.rotation();
  int total = 0, seen = 0;
  for (int v = grid_step_px / 2; v < ci.height(); v += grid_step_px) {
    for (int u = grid_step_px / 2; u < ci.width(); u += grid_step_px) {
      Eigen::Vector3d ray;
      if (!ci.Unproject(Eigen::Vector2d(u, v), &ray)) continue;
      ++total;
      Eigen::Vector2d uv;
      if (cj.Project(R_j_i * ray, &uv) && cj.InImage(uv)) ++seen;
    }
  }
  if (total == 0) return FailedPreconditionError("camera " + cameras[i].name + " has no valid pixel");
  return static_cast<double>(seen) / total;
}

Result<Rig> LoadKalibrCamchain(const std::string& given) {
  OMNI_ASSIGN_OR_RETURN(const std::string path, ResolveDataFile(given));  // hw/omninxt/... from any folder.
  OMNI_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  return ParseKalibrCamchain(text, path);
}

Result<Rig> ParseKalibrCamchain(const std::string& text, const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const YAML::Node root, ParseYamlString(text, path));
  if (!root.IsMap()) return ParseError(path + ": expected a map with keys cam0, cam1, ...");
  std::map<int, std::string> keys;
  for (const auto& kv : root) {
    const std::string key = kv.first.as<std::string>();
    int index;
    if (IsCamKey(key, &index)) {
      keys[index] = key;
    } else {
      LogWarning("{}:{}: key '{}' is not a camera (ignored)", path, kv.first.Mark().line + 1, key);
    }
  }
  if (keys.empty()) return ParseError(path + ": no camera keys (cam0, cam1, ...): not a Kalibr camchain");
  Rig rig;
  int expected = 0;
  YamlReader top(root, path);
  for (const auto& [index, key] : keys) {
    if (index != expected) return ParseError(fmt::format("{}: cameras must be cam0..camN without gaps, missing cam{}", path, expected));
    ++expected;
    YamlReader r = top.Child(key);
    OMNI_ASSIGN_OR_RETURN(RigCamera cam, ReadKalibrCamera(r, key));
    WarnUnknownKeys(r);
    rig.cameras.push_back(std::move(cam));
  }
  for (const RigCamera& cam : rig.cameras) {
    for (int o : cam.overlaps) {
      if (o < 0 || o >= rig.num_cameras()) {
        return InvalidArgumentError(fmt::format("{}: key '{}.cam_overlaps': camera {} does not exist", path, cam.name, o));
      }
    }
  }
  return rig;
}

std::string ToKalibrCamchainYaml(const Rig& rig) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  for (const RigCamera& cam : rig.cameras) {
    const CameraModel& m = *cam.model;
    const KalibrNames names = ToKalibr(m.type());
    std::vector<double> intrinsics(m.params().data(), m.params().data() + names.num_intrinsics);
    std::vector<double> dist(m.params().data() + names.num_intrinsics, m.params().data() + m.num_params());
    out << YAML::Key << cam.name << YAML::Value << YAML::BeginMap;
    if (cam.T_cam_imu) EmitTransform(out, "T_cam_imu", *cam.T_cam_imu);
    if (cam.T_cn_cnm1) EmitTransform(out, "T_cn_cnm1", *cam.T_cn_cnm1);
    EmitFlowList(out, "cam_overlaps", cam.overlaps);
    out << YAML::Key << "camera_model" << YAML::Value << names.camera_model;
    EmitFlowList(out, "distortion_coeffs", dist);
    out << YAML::Key << "distortion_model" << YAML::Value << names.distortion_model;
    EmitFlowList(out, "intrinsics", intrinsics);
    EmitFlowList(out, "resolution", std::vector<int>{m.width(), m.height()});
    if (!cam.rostopic.empty()) out << YAML::Key << "rostopic" << YAML::Value << cam.rostopic;
    if (cam.timeshift_cam_imu_s != 0.0) out << YAML::Key << "timeshift_cam_imu" << YAML::Value << cam.timeshift_cam_imu_s;
    out << YAML::EndMap;
  }
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

Status SaveKalibrCamchain(const Rig& rig, const std::string& path) { return WriteFileAtomically(path, ToKalibrCamchainYaml(rig)); }

Result<ImuNoise> LoadKalibrImu(const std::string& given) {
  OMNI_ASSIGN_OR_RETURN(const std::string path, ResolveDataFile(given));  // hw/omninxt/imu.yaml from any folder.
  OMNI_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  return ParseKalibrImu(text, path);
}

Result<ImuNoise> ParseKalibrImu(const std::string& text, const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const YAML::Node root, ParseYamlString(text, path));
  YamlReader top(root, path);
  const bool nested = top.Has("imu0") && !top.Has("accelerometer_noise_density");
  YamlReader r = nested ? top.Child("imu0") : top;
  ImuNoise imu;
  r.Require("accelerometer_noise_density", &imu.accelerometer_noise_density);
  r.Require("accelerometer_random_walk", &imu.accelerometer_random_walk);
  r.Require("gyroscope_noise_density", &imu.gyroscope_noise_density);
  r.Require("gyroscope_random_walk", &imu.gyroscope_random_walk);
  r.Require("update_rate", &imu.update_rate_hz);
  r.Read("rostopic", &imu.rostopic);
  // Keys of Kalibr's imu chain and OpenVINS' IMU intrinsics model, accepted and not used.
  for (const char* extra : {"T_i_b", "time_offset", "model", "Tw", "R_IMUtoGYRO", "Ta", "R_IMUtoACC", "Tg"}) {
    r.Raw(extra);
  }
  OMNI_RETURN_IF_ERROR(r.status());
  WarnUnknownKeys(r);
  const Status valid = imu.Validate();
  if (!valid.ok()) return valid.WithContext(path);
  return imu;
}

std::string ToKalibrImuYaml(const ImuNoise& imu) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "accelerometer_noise_density" << YAML::Value << imu.accelerometer_noise_density;
  out << YAML::Key << "accelerometer_random_walk" << YAML::Value << imu.accelerometer_random_walk;
  out << YAML::Key << "gyroscope_noise_density" << YAML::Value << imu.gyroscope_noise_density;
  out << YAML::Key << "gyroscope_random_walk" << YAML::Value << imu.gyroscope_random_walk;
  out << YAML::Key << "update_rate" << YAML::Value << imu.update_rate_hz;
  if (!imu.rostopic.empty()) out << YAML::Key << "rostopic" << YAML::Value << imu.rostopic;
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

Status SaveKalibrImu(const ImuNoise& imu, const std::string& path) { return WriteFileAtomically(path, ToKalibrImuYaml(imu)); }

Result<Rig> LoadBasaltCalib(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  nlohmann::json root;
  try {
    root = nlohmann::json::parse(text);
  } catch (const nlohmann::json::parse_error& e) {
    return ParseError(fmt::format("{}: invalid JSON at byte {}: {}", path, e.byte, e.what()));
  } catch (const nlohmann::json::exception& e) {  // A number beyond double's range, say.
    return ParseError(fmt::format("{}: invalid JSON: {}", path, e.what()));
  }
  std::string key = "value0";
  try {
    if (!root.contains("value0")) return ParseError(path + ": missing key 'value0' (not a Basalt calibration)");
    const nlohmann::json& v = root["value0"];
    for (const char* k : {"T_imu_cam", "intrinsics", "resolution"}) {
      if (!v.contains(k) || !v[k].is_array()) return ParseError(fmt::format("{}: key 'value0.{}' missing or not a list", path, k));
    }
    const size_t n = v["intrinsics"].size();
    if (v["T_imu_cam"].size() != n || v["resolution"].size() != n) {
      return ParseError(fmt::format("{}: 'value0.T_imu_cam', 'intrinsics' and 'resolution' must have one entry per camera", path));
    }
    Rig rig;
    for (size_t i = 0; i < n; ++i) {
      RigCamera cam;
      cam.name = "cam" + std::to_string(i);
      key = fmt::format("value0.T_imu_cam[{}]", i);
      const nlohmann::json& T = v["T_imu_cam"][i];
      const Eigen::Quaterniond q(T.at("qw").get<double>(), T.at("qx").get<double>(), T.at("qy").get<double>(), T.at("qz").get<double>());
      if (std::abs(q.norm() - 1.0) > 1e-6) return InvalidArgumentError(fmt::format("{}: key '{}': quaternion is not unit norm", path, key));
      cam.T_cam_imu = SE3(q, Eigen::Vector3d(T.at("px").get<double>(), T.at("py").get<double>(), T.at("pz").get<double>())).Inverse();
      key = fmt::format("value0.intrinsics[{}]", i);
      const nlohmann::json& in = v["intrinsics"][i];
      const std::string type = in.at("camera_type").get<std::string>();
      const nlohmann::json& k = in.at("intrinsics");
      auto g = [&](const char* name) { return k.at(name).get<double>(); };
      CameraModelType model_type;
      std::vector<double> params;
      if (type == "ds") {
        model_type = CameraModelType::kDoubleSphere;
        params = {g("xi"), g("alpha"), g("fx"), g("fy"), g("cx"), g("cy")};
      } else if (type == "eucm") {
        model_type = CameraModelType::kExtendedUnified;
        params = {g("alpha"), g("beta"), g("fx"), g("fy"), g("cx"), g("cy")};
      } else if (type == "kb4") {
        model_type = CameraModelType::kPinholeEquidistant;
        params = {g("fx"), g("fy"), g("cx"), g("cy"), g("k1"), g("k2"), g("k3"), g("k4")};
      } else if (type == "pinhole") {
        model_type = CameraModelType::kPinholeRadtan;
        params = {g("fx"), g("fy"), g("cx"), g("cy"), 0, 0, 0, 0};
      } else {
        return UnimplementedError(fmt::format("{}: key '{}.camera_type': '{}' is not supported (ds, eucm, kb4, pinhole)", path, key, type));
      }
      key = fmt::format("value0.resolution[{}]", i);
      const nlohmann::json& res = v["resolution"][i];
      if (!res.is_array() || res.size() != 2) return InvalidArgumentError(fmt::format("{}: key '{}': expected [width, height]", path, key));
      OMNI_ASSIGN_OR_RETURN(cam.model, MakeModel(model_type, params, res[0].get<int>(), res[1].get<int>(), path + ": " + key));
      if (v.contains("cam_time_offset_ns")) cam.timeshift_cam_imu_s = v["cam_time_offset_ns"].get<double>() * 1e-9;
      rig.cameras.push_back(std::move(cam));
    }
    if (v.contains("accel_noise_std") && v.contains("gyro_noise_std")) {
      key = "value0.accel_noise_std";
      ImuNoise imu;
      imu.accelerometer_noise_density = Mean3(v["accel_noise_std"]);
      imu.gyroscope_noise_density = Mean3(v.at("gyro_noise_std"));
      key = "value0.accel_bias_std";
      imu.accelerometer_random_walk = Mean3(v.at("accel_bias_std"));
      imu.gyroscope_random_walk = Mean3(v.at("gyro_bias_std"));
      key = "value0.imu_update_rate";
      imu.update_rate_hz = v.at("imu_update_rate").get<double>();
      const Status valid = imu.Validate();
      if (!valid.ok()) return valid.WithContext(path);
      rig.imu = imu;
    }
    return rig;
  } catch (const nlohmann::json::exception& e) {
    return ParseError(fmt::format("{}: key '{}': {}", path, key, e.what()));
  }
}

Result<Rig> LoadCamodocalCamera(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const YAML::Node root, LoadYamlFile(path));
  YamlReader r(root, path);
  std::string model_type, camera_name;
  int width = 0, height = 0;
  r.Require("model_type", &model_type);
  r.Read("camera_name", &camera_name);
  r.Require("image_width", &width);
  r.Require("image_height", &height);
  OMNI_RETURN_IF_ERROR(r.status());
  auto section = [&](const char* name, std::initializer_list<const char*> keys, std::vector<double>* out) -> Status {
    YamlReader s = r.Child(name);
    for (const char* k : keys) {
      double v = 0;
      s.Require(k, &v);
      out->push_back(v);
    }
    return s.Finish();
  };
  std::vector<double> params;
  CameraModelType type;
  if (model_type == "MEI") {
    type = CameraModelType::kMeiRadtan;
    std::vector<double> xi, proj, dist;
    OMNI_RETURN_IF_ERROR(section("mirror_parameters", {"xi"}, &xi));
    OMNI_RETURN_IF_ERROR(section("projection_parameters", {"gamma1", "gamma2", "u0", "v0"}, &proj));
    OMNI_RETURN_IF_ERROR(section("distortion_parameters", {"k1", "k2", "p1", "p2"}, &dist));
    params = xi;
    params.insert(params.end(), proj.begin(), proj.end());
    params.insert(params.end(), dist.begin(), dist.end());
  } else if (model_type == "PINHOLE") {
    type = CameraModelType::kPinholeRadtan;
    std::vector<double> proj, dist;
    OMNI_RETURN_IF_ERROR(section("projection_parameters", {"fx", "fy", "cx", "cy"}, &proj));
    OMNI_RETURN_IF_ERROR(section("distortion_parameters", {"k1", "k2", "p1", "p2"}, &dist));
    params = proj;
    params.insert(params.end(), dist.begin(), dist.end());
  } else if (model_type == "KANNALA_BRANDT") {
    type = CameraModelType::kPinholeEquidistant;
    std::vector<double> proj;
    OMNI_RETURN_IF_ERROR(section("projection_parameters", {"k2", "k3", "k4", "k5", "mu", "mv", "u0", "v0"}, &proj));
    params = {proj[4], proj[5], proj[6], proj[7], proj[0], proj[1], proj[2], proj[3]};
  } else {
    return UnimplementedError(r.Where("model_type") + ": key 'model_type': '" + model_type + "' is not supported (MEI, PINHOLE, KANNALA_BRANDT)");
  }
  WarnUnknownKeys(r);
  RigCamera cam;
  cam.name = "cam0";
  OMNI_ASSIGN_OR_RETURN(cam.model, MakeModel(type, params, width, height, path));
  Rig rig;
  rig.cameras.push_back(std::move(cam));
  return rig;
}

Result<Rig> LoadEurocSensor(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const YAML::Node root, LoadYamlFile(path));
  YamlReader r(root, path);
  std::string sensor_type, comment;
  r.Require("sensor_type", &sensor_type);
  r.Read("comment", &comment);
  OMNI_RETURN_IF_ERROR(r.status());
  Rig rig;
  if (sensor_type == "camera") {
    RigCamera cam;
    cam.name = "cam0";
    std::string camera_model, distortion_model;
    std::vector<double> intrinsics, dist;
    std::vector<int> resolution;
    double rate_hz = 0;
    r.Require("camera_model", &camera_model);
    r.Require("distortion_model", &distortion_model);
    r.Require("intrinsics", &intrinsics);
    r.Require("distortion_coefficients", &dist);
    r.Require("resolution", &resolution);
    r.Read("rate_hz", &rate_hz);
    OMNI_RETURN_IF_ERROR(r.status());
    OMNI_ASSIGN_OR_RETURN(const SE3 T_BS, ReadTransform(r, "T_BS"));
    cam.T_cam_imu = T_BS.Inverse();  // Body = IMU frame in EuRoC.
    OMNI_ASSIGN_OR_RETURN(const CameraModelType type, FromKalibr(camera_model, distortion_model));
    if (resolution.size() != 2) return InvalidArgumentError(r.Where("resolution") + ": key 'resolution': expected [width, height]");
    std::vector<double> params = intrinsics;
    params.insert(params.end(), dist.begin(), dist.end());
    OMNI_ASSIGN_OR_RETURN(cam.model, MakeModel(type, params, resolution[0], resolution[1], path));
    rig.cameras.push_back(std::move(cam));
  } else if (sensor_type == "imu") {
    ImuNoise imu;
    r.Require("gyroscope_noise_density", &imu.gyroscope_noise_density);
    r.Require("gyroscope_random_walk", &imu.gyroscope_random_walk);
    r.Require("accelerometer_noise_density", &imu.accelerometer_noise_density);
    r.Require("accelerometer_random_walk", &imu.accelerometer_random_walk);
    r.Require("rate_hz", &imu.update_rate_hz);
    r.Raw("T_BS");  // The IMU defines the body frame; its T_BS is the identity.
    OMNI_RETURN_IF_ERROR(r.status());
    OMNI_RETURN_IF_ERROR(imu.Validate().WithContext(path));
    rig.imu = imu;
  } else {
    return UnimplementedError(r.Where("sensor_type") + ": key 'sensor_type': '" + sensor_type + "' is not a camera or imu");
  }
  WarnUnknownKeys(r);
  return rig;
}

Result<ImuNoise> LoadImuUtilsAllan(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const YAML::Node root, LoadYamlFile(path));
  YamlReader r(root, path);
  std::string type, name;
  r.Require("type", &type);
  r.Read("name", &name);
  OMNI_RETURN_IF_ERROR(r.status());
  if (type != "IMU") return InvalidArgumentError(r.Where("type") + ": key 'type': expected 'IMU', got '" + type + "'");
  ImuNoise imu;
  auto axis = [&](const char* sensor, const char* n_key, const char* w_key, double* n, double* w) -> Status {
    YamlReader sr = r.Child(sensor);
    std::string unit;
    sr.Read("unit", &unit);
    for (const char* extra : {"x-axis", "y-axis", "z-axis"}) sr.Raw(extra);
    YamlReader avg = sr.Child("avg-axis");
    avg.Require(n_key, n);
    avg.Require(w_key, w);
    OMNI_RETURN_IF_ERROR(avg.Finish());
    return sr.Finish();
  };
  OMNI_RETURN_IF_ERROR(axis("Gyr", "gyr_n", "gyr_w", &imu.gyroscope_noise_density, &imu.gyroscope_random_walk));
  OMNI_RETURN_IF_ERROR(axis("Acc", "acc_n", "acc_w", &imu.accelerometer_noise_density, &imu.accelerometer_random_walk));
  OMNI_RETURN_IF_ERROR(r.Finish());
  OMNI_RETURN_IF_ERROR(imu.Validate().WithContext(path));
  return imu;
}

Result<Rig> LoadVinsFusionConfig(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const YAML::Node root, LoadYamlFile(path));
  YamlReader r(root, path);
  int num_cams = 0;
  r.Require("num_of_cam", &num_cams);
  OMNI_RETURN_IF_ERROR(r.status());
  const size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "" : path.substr(0, slash + 1);
  Rig rig;
  for (int i = 0; i < num_cams; ++i) {
    const std::string calib_key = "cam" + std::to_string(i) + "_calib";
    const std::string pose_key = "body_T_cam" + std::to_string(i);
    std::string calib_file;
    r.Require(calib_key, &calib_file);
    OMNI_RETURN_IF_ERROR(r.status());
    const std::string calib_path = (!calib_file.empty() && calib_file[0] == '/') ? calib_file : dir + calib_file;
    Result<Rig> cam_rig = LoadCamodocalCamera(calib_path);
    if (!cam_rig.ok()) return cam_rig.status().WithContext(r.Where(calib_key) + ": key '" + calib_key + "'");
    RigCamera cam = cam_rig->cameras[0];
    cam.name = "cam" + std::to_string(i);
    if (r.Has(pose_key)) {
      OMNI_ASSIGN_OR_RETURN(const SE3 T_imu_cam, ReadTransform(r, pose_key));
      cam.T_cam_imu = T_imu_cam.Inverse();
    }
    std::string topic_key = "image" + std::to_string(i) + "_topic";
    r.Read(topic_key, &cam.rostopic);
    rig.cameras.push_back(std::move(cam));
  }
  // The rest of a VINS-Fusion config is estimator tuning, not calibration.
  return rig;
}

namespace {
Result<Rig> LoadCalibrationOrThrow(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  size_t first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && text[first] == '{') return LoadBasaltCalib(path);
  OMNI_ASSIGN_OR_RETURN(const YAML::Node root, ParseYamlString(text, path));
  if (!root.IsMap()) return ParseError(path + ": not a calibration file (expected a YAML map or Basalt JSON)");
  if (root["model_type"]) return LoadCamodocalCamera(path);
  if (root["sensor_type"]) return LoadEurocSensor(path);
  if (root["cam0"]) return LoadKalibrCamchain(path);
  if (root["num_of_cam"] && root["cam0_calib"]) return LoadVinsFusionConfig(path);
  if (root["type"] && root["Gyr"] && root["Acc"]) {
    OMNI_ASSIGN_OR_RETURN(ImuNoise imu, LoadImuUtilsAllan(path));
    Rig rig;
    rig.imu = imu;
    return rig;
  }
  if (root["accelerometer_noise_density"] || (root["imu0"] && root["imu0"].IsMap() && root["imu0"]["accelerometer_noise_density"])) {
    OMNI_ASSIGN_OR_RETURN(ImuNoise imu, LoadKalibrImu(path));
    Rig rig;
    rig.imu = imu;
    return rig;
  }
  return ParseError(path +
                    ": not a recognised calibration file (expected a Kalibr camchain with cam0..., "
                    "a Kalibr IMU file, Basalt JSON, camodocal, EuRoC sensor.yaml, a VINS-Fusion config or an "
                    "imu_utils Allan-variance result)");
}
}  // namespace

Result<Rig> LoadCalibration(const std::string& given) {
  OMNI_ASSIGN_OR_RETURN(const std::string path, ResolveDataFile(given));  // A shipped file from any folder.
  try {  // The readers check shapes; a node of the wrong kind in a file is an error, never a throw.
    return LoadCalibrationOrThrow(path);
  } catch (const YAML::Exception& e) {
    return ParseError(path + ": " + e.what());
  }
}

Result<Rig> LoadRig(const std::string& camchain_path, const std::string& imu_path) {
  // A relative path that is not the user's own file names a shipped one (hw/...): the loaders
  // resolve it (ResolveDataFile), so every command that loads a rig works from any folder.
  OMNI_ASSIGN_OR_RETURN(Rig rig, LoadKalibrCamchain(camchain_path));
  if (!imu_path.empty()) {
    OMNI_ASSIGN_OR_RETURN(ImuNoise imu, LoadKalibrImu(imu_path));
    rig.imu = imu;
  }
  return rig;
}

}  // namespace omni

namespace omni {

std::string DescribeRig(const Rig& rig) {
  std::string s;
  s += fmt::format("{} camera(s){}\n", rig.num_cameras(), rig.imu ? " + IMU" : "");
  for (const RigCamera& cam : rig.cameras) {
    s += fmt::format("  {}: {}\n", cam.name, cam.model->Summary());
    if (!cam.rostopic.empty()) s += fmt::format("      topic {}\n", cam.rostopic);
    if (cam.T_cam_imu) {
      const SE3 T_imu_cam = cam.T_cam_imu->Inverse();
      const Eigen::Vector3d p = T_imu_cam.translation();
      const Eigen::Vector3d axis = T_imu_cam.rotation().col(2);
      s += fmt::format("      position in imu [m]: ({:+.4f}, {:+.4f}, {:+.4f}), optical axis in imu: ({:+.3f}, {:+.3f}, {:+.3f})\n", p.x(), p.y(), p.z(),
                       axis.x(), axis.y(), axis.z());
    }
    if (cam.timeshift_cam_imu_s != 0.0) s += fmt::format("      timeshift_cam_imu: {:.6f} s\n", cam.timeshift_cam_imu_s);
    if (!cam.overlaps.empty()) s += fmt::format("      cam_overlaps (file): [{}]\n", fmt::join(cam.overlaps, ", "));
  }
  if (rig.num_cameras() > 1) {
    s += "  pairs (baseline, angle between optical axes, field-of-view overlap i->j / j->i):\n";
    for (int i = 0; i < rig.num_cameras(); ++i) {
      for (int j = i + 1; j < rig.num_cameras(); ++j) {
        Result<SE3> T = rig.T_ci_cj(i, j);
        if (!T.ok()) {
          s += fmt::format("    {}-{}: {}\n", rig.cameras[i].name, rig.cameras[j].name, T.status().message());
          continue;
        }
        const double angle_deg = std::acos(std::clamp(T->rotation()(2, 2), -1.0, 1.0)) * 180.0 / M_PI;
        Result<double> oij = rig.OverlapFraction(i, j, 16);
        Result<double> oji = rig.OverlapFraction(j, i, 16);
        s += fmt::format("    {}-{}: baseline {:.4f} m, axes {:.1f} deg apart, overlap {:.0f}% / {:.0f}%\n", rig.cameras[i].name, rig.cameras[j].name,
                         T->translation().norm(), angle_deg, oij.ok() ? 100.0 * *oij : 0.0, oji.ok() ? 100.0 * *oji : 0.0);
      }
    }
  }
  const std::vector<std::string> consistency = rig.ExtrinsicsConsistency();
  if (!consistency.empty()) {
    s += "  extrinsics consistency (baselines above use T_cam_imu):\n";
    for (const auto& line : consistency) s += "    " + line + "\n";
  }
  if (rig.imu) {
    const ImuNoise& n = *rig.imu;
    const std::string rate = n.update_rate_hz > 0 ? fmt::format("{:.1f} Hz", n.update_rate_hz) : "rate unknown";
    s += fmt::format(
        "  imu: {}, accel noise {:.3g} m/s^2/sqrt(Hz), accel walk {:.3g} m/s^3/sqrt(Hz), "
        "gyro noise {:.3g} rad/s/sqrt(Hz), gyro walk {:.3g} rad/s^2/sqrt(Hz){}\n",
        rate, n.accelerometer_noise_density, n.accelerometer_random_walk, n.gyroscope_noise_density, n.gyroscope_random_walk,
        n.rostopic.empty() ? "" : ", topic " + n.rostopic);
  }
  return s;
}

}  // namespace omni
