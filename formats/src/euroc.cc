#include "omni/formats/euroc.h"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <sstream>

#include "omni/core/file_util.h"
#include "omni/formats/trajectory_io.h"

namespace omni::formats {
namespace fs = std::filesystem;

namespace {

struct CsvRow {
  int64_t t_ns;
  std::vector<std::string> rest;
  int line;
};

// Rows of a EuRoC data.csv: an exact integer nanosecond stamp, then the other columns as text.
Result<std::vector<CsvRow>> ReadStampedCsv(const std::string& path, size_t columns) {
  OMNI_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  std::vector<CsvRow> rows;
  std::istringstream ss(text);
  std::string line;
  int n = 0;
  while (std::getline(ss, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream ls(line);
    std::string cell;
    while (std::getline(ls, cell, ',')) {
      cell.erase(0, cell.find_first_not_of(" \t"));
      cell.erase(cell.find_last_not_of(" \t") + 1);
      f.push_back(cell);
    }
    if (f.size() != columns) {
      return ParseError(fmt::format("{}:{}: expected {} columns, got {}", path, n, columns, f.size()));
    }
    if (f[0].empty() || f[0].size() > 19 || f[0].find_first_not_of("0123456789") != std::string::npos) {
      return ParseError(fmt::format("{}:{}: timestamp '{}' is not an integer number of nanoseconds", path, n, f[0]));
    }
    CsvRow r{std::stoll(f[0]), std::vector<std::string>(f.begin() + 1, f.end()), n};
    if (!rows.empty() && r.t_ns <= rows.back().t_ns) {
      return ParseError(fmt::format("{}:{}: timestamp {} is not after the previous one: not monotonic", path, n, r.t_ns));
    }
    rows.push_back(std::move(r));
  }
  return rows;
}

Result<CameraImage> LoadImage(const std::string& path) {
  const cv::Mat m = cv::imread(path, cv::IMREAD_UNCHANGED);
  if (m.empty()) return NotFoundError("cannot read image '" + path + "'");
  CameraImage img;
  img.width = m.cols;
  img.height = m.rows;
  switch (m.type()) {
    case CV_8UC1:
      img.encoding = "mono8";
      break;
    case CV_8UC3:
      img.encoding = "bgr8";
      break;
    case CV_16UC1:
      img.encoding = "mono16";
      break;
    default:
      return UnimplementedError("image '" + path + "' has an unsupported pixel type " + std::to_string(m.type()));
  }
  img.step = static_cast<uint32_t>(m.cols * m.elemSize());
  img.data.resize(static_cast<size_t>(img.step) * m.rows);
  for (int r = 0; r < m.rows; ++r) std::memcpy(img.data.data() + r * img.step, m.ptr(r), img.step);
  return img;
}

}  // namespace

std::string EurocImportSummary::ToText() const {
  std::string s = fmt::format("{} cameras, {} frame sets ({} with a camera missing), {} IMU samples, {} ground-truth poses\n", cameras, frame_sets,
                              incomplete_frame_sets, imu_samples, gt_poses);
  for (const auto& w : warnings) s += "warning: " + w + "\n";
  return s;
}

namespace {

// What a EuRoC folder holds: the rig from its sensor.yaml files, each camera's data.csv, the IMU's
// and the ground truth (its own, or options.gt_path).
struct EurocInputs {
  fs::path mav0, imu_dir;
  Rig rig;
  std::vector<std::vector<CsvRow>> cam_rows;
  std::vector<CsvRow> imu_rows;
  std::vector<StampedPose> gt;
};

Result<EurocInputs> ReadEurocInputs(const std::string& dir, const EurocImportOptions& options, EurocImportSummary* summary) {
  EurocInputs in;
  in.mav0 = fs::path(dir) / "mav0";
  if (!fs::is_directory(in.mav0)) {
    if (!fs::is_directory(fs::path(dir) / "cam0")) return NotFoundError("'" + dir + "' is not a EuRoC/ASL folder (no mav0/ or cam0/ inside)");
    in.mav0 = dir;
  }
  for (int c = 0; fs::is_directory(in.mav0 / ("cam" + std::to_string(c))); ++c) {
    const fs::path cam_dir = in.mav0 / ("cam" + std::to_string(c));
    OMNI_ASSIGN_OR_RETURN(Rig sensor, LoadEurocSensor((cam_dir / "sensor.yaml").string()));
    if (sensor.cameras.size() != 1) return ParseError((cam_dir / "sensor.yaml").string() + ": not a camera sensor.yaml");
    RigCamera cam = sensor.cameras[0];
    cam.name = "cam" + std::to_string(c);
    cam.rostopic = CameraTopic(c);
    in.rig.cameras.push_back(cam);
    OMNI_ASSIGN_OR_RETURN(std::vector<CsvRow> rows, ReadStampedCsv((cam_dir / "data.csv").string(), 2));
    in.cam_rows.push_back(std::move(rows));
  }
  if (in.rig.cameras.empty()) return NotFoundError(in.mav0.string() + ": no cam0/ folder");
  in.imu_dir = in.mav0 / "imu0";
  if (fs::is_directory(in.imu_dir)) {
    OMNI_ASSIGN_OR_RETURN(Rig imu_rig, LoadEurocSensor((in.imu_dir / "sensor.yaml").string()));
    in.rig.imu = imu_rig.imu;
    if (in.rig.imu) in.rig.imu->rostopic = kImuTopic;
    OMNI_ASSIGN_OR_RETURN(in.imu_rows, ReadStampedCsv((in.imu_dir / "data.csv").string(), 7));
  } else {
    summary->warnings.push_back(in.mav0.string() + ": no imu0/ folder");
  }
  std::string gt_path = options.gt_path;
  const fs::path own_gt = in.mav0 / "state_groundtruth_estimate0" / "data.csv";
  if (gt_path.empty() && fs::exists(own_gt)) gt_path = own_gt.string();
  if (!gt_path.empty()) {
    OMNI_ASSIGN_OR_RETURN(in.gt, ReadTrajectory(gt_path));
    if (const size_t dropped = SortByStamp(&in.gt)) summary->warnings.push_back(fmt::format("{}: {} repeated stamps dropped", gt_path, dropped));
  }
  return in;
}

// An imu0/data.csv row: t, gyro x y z (rad/s), accel x y z (m/s^2); errors name the file, line and column.
Result<ImuSample> ParseEurocImuRow(const CsvRow& r, const fs::path& csv) {
  ImuSample s;
  s.t_ns = r.t_ns;
  double v[6];
  for (int k = 0; k < 6; ++k) {
    char* end = nullptr;
    v[k] = std::strtod(r.rest[k].c_str(), &end);
    if (r.rest[k].empty() || *end != '\0') return ParseError(fmt::format("{}:{}: column {}: '{}' is not a number", csv.string(), r.line, k + 2, r.rest[k]));
  }
  s.gyro = {v[0], v[1], v[2]};
  s.accel = {v[3], v[4], v[5]};
  return s;
}

}  // namespace

Result<EurocImportSummary> ImportEuroc(const std::string& dir, const std::string& out_log, const EurocImportOptions& options) {
  EurocImportSummary summary;
  OMNI_ASSIGN_OR_RETURN(EurocInputs in, ReadEurocInputs(dir, options, &summary));
  const fs::path& mav0 = in.mav0;
  const Rig& rig = in.rig;
  const std::vector<std::vector<CsvRow>>& cam_rows = in.cam_rows;
  const std::vector<CsvRow>& imu_rows = in.imu_rows;
  const std::vector<StampedPose>& gt = in.gt;
  summary.cameras = rig.num_cameras();

  // Every stamp any camera has, in order.
  std::vector<int64_t> stamps;
  for (const auto& rows : cam_rows) {
    for (const auto& r : rows) stamps.push_back(r.t_ns);
  }
  std::sort(stamps.begin(), stamps.end());
  stamps.erase(std::unique(stamps.begin(), stamps.end()), stamps.end());

  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<LogWriter> writer, LogWriter::Create(out_log, rig, options.log));
  std::vector<size_t> cam_pos(cam_rows.size(), 0);
  size_t imu_i = 0, gt_i = 0;
  std::vector<std::string> missing;
  auto write_until = [&](int64_t t) -> Status {  // IMU and ground truth up to and including t.
    while (imu_i < imu_rows.size() && imu_rows[imu_i].t_ns <= t) {
      OMNI_ASSIGN_OR_RETURN(const ImuSample s, ParseEurocImuRow(imu_rows[imu_i++], in.imu_dir / "data.csv"));
      OMNI_RETURN_IF_ERROR(writer->WriteImu(s));
      ++summary.imu_samples;
    }
    while (gt_i < gt.size() && gt[gt_i].t_ns <= t) {
      OMNI_RETURN_IF_ERROR(writer->WritePose(kMocapTopic, gt[gt_i].t_ns, gt[gt_i].pose));
      ++gt_i;
      ++summary.gt_poses;
    }
    return Status::Ok();
  };
  for (int64_t t : stamps) {
    OMNI_RETURN_IF_ERROR(write_until(t));
    FrameSet set;
    set.t_ns = t;
    set.images.resize(cam_rows.size());
    bool any = false;
    for (size_t c = 0; c < cam_rows.size(); ++c) {
      auto& pos = cam_pos[c];
      if (pos >= cam_rows[c].size() || cam_rows[c][pos].t_ns != t) continue;
      const CsvRow& row = cam_rows[c][pos++];
      const fs::path file = mav0 / ("cam" + std::to_string(c)) / "data" / row.rest[0];
      std::error_code ec;  // The name comes from data.csv: a bad one is a missing image, not a throw.
      if (!fs::exists(file, ec)) {
        missing.push_back(file.string());
        continue;
      }
      OMNI_ASSIGN_OR_RETURN(set.images[c], LoadImage(file.string()));
      any = true;
    }
    if (!any) continue;
    for (const auto& img : set.images) {
      if (!img) {
        ++summary.incomplete_frame_sets;
        break;
      }
    }
    OMNI_RETURN_IF_ERROR(writer->WriteFrameSet(set));
    ++summary.frame_sets;
  }
  OMNI_RETURN_IF_ERROR(write_until(std::numeric_limits<int64_t>::max()));
  if (!missing.empty()) {
    summary.warnings.push_back(
        fmt::format("{} images listed in data.csv do not exist (first: {}); their frame sets "
                    "are written without them",
                    missing.size(), missing.front()));
  }
  OMNI_RETURN_IF_ERROR(writer->WriteMetadata("import", {{"source", dir}, {"format", "euroc"}}));
  OMNI_RETURN_IF_ERROR(writer->Close());
  return summary;
}

namespace {

std::string SensorYaml(const RigCamera& cam, double rate_hz) {
  const CameraModel& m = *cam.model;
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "sensor_type" << YAML::Value << "camera";
  out << YAML::Key << "comment" << YAML::Value << "exported by OmniKit";
  out << YAML::Key << "T_BS" << YAML::Value << YAML::BeginMap << YAML::Key << "cols" << YAML::Value << 4 << YAML::Key << "rows" << YAML::Value << 4 << YAML::Key
      << "data" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  const Eigen::Matrix4d T = cam.T_cam_imu ? cam.T_cam_imu->Inverse().Matrix() : Eigen::Matrix4d::Identity();
  for (int i = 0; i < 16; ++i) out << T(i / 4, i % 4);
  out << YAML::EndSeq << YAML::EndMap;
  out << YAML::Key << "rate_hz" << YAML::Value << rate_hz;
  out << YAML::Key << "resolution" << YAML::Value << YAML::Flow << YAML::BeginSeq << m.width() << m.height() << YAML::EndSeq;
  // EuRoC's own spelling for pinhole cameras; Kalibr's names for the others (read back alike).
  const char* camera_model = "pinhole";
  const char* distortion = "radial-tangential";
  int num_intrinsics = 4;
  switch (m.type()) {
    case CameraModelType::kPinholeRadtan:
      break;
    case CameraModelType::kPinholeEquidistant:
      distortion = "equidistant";
      break;
    case CameraModelType::kMeiRadtan:
      camera_model = "omni";
      distortion = "radtan";
      num_intrinsics = 5;
      break;
    case CameraModelType::kDoubleSphere:
      camera_model = "ds";
      distortion = "none";
      num_intrinsics = 6;
      break;
    case CameraModelType::kExtendedUnified:
      camera_model = "eucm";
      distortion = "none";
      num_intrinsics = 6;
      break;
    case CameraModelType::kCylindrical:
      camera_model = "cylindrical";
      distortion = "none";
      break;
  }
  out << YAML::Key << "camera_model" << YAML::Value << camera_model;
  out << YAML::Key << "intrinsics" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (int i = 0; i < num_intrinsics; ++i) out << m.params()[i];
  out << YAML::EndSeq;
  out << YAML::Key << "distortion_model" << YAML::Value << distortion;
  out << YAML::Key << "distortion_coefficients" << YAML::Value << YAML::Flow << YAML::BeginSeq;
  for (int i = num_intrinsics; i < m.num_params(); ++i) out << m.params()[i];
  out << YAML::EndSeq << YAML::EndMap;
  return "%YAML:1.0\n" + std::string(out.c_str()) + "\n";
}

std::string ImuSensorYaml(const ImuNoise& n) {
  return fmt::format(
      "%YAML:1.0\nsensor_type: imu\ncomment: exported by OmniKit\nT_BS:\n  cols: 4\n  rows: 4\n  data: [1.0, 0.0, 0.0, 0.0, "
      "0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0]\nrate_hz: {:.17g}\ngyroscope_noise_density: {:.17g}\n"
      "gyroscope_random_walk: {:.17g}\naccelerometer_noise_density: {:.17g}\naccelerometer_random_walk: {:.17g}\n",
      n.update_rate_hz, n.gyroscope_noise_density, n.gyroscope_random_walk, n.accelerometer_noise_density, n.accelerometer_random_walk);
}

}  // namespace

Result<EurocExportSummary> ExportEuroc(const std::string& log, const std::string& out_dir) {
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<LogReader> reader, LogReader::Open(log));
  if (!reader->rig().ok()) return reader->rig().status();
  const Rig& rig = *reader->rig();
  const fs::path mav0 = fs::path(out_dir) / "mav0";
  std::error_code ec;
  for (int c = 0; c < rig.num_cameras(); ++c) fs::create_directories(mav0 / ("cam" + std::to_string(c)) / "data", ec);
  fs::create_directories(mav0 / "imu0", ec);
  if (ec) return IoError("cannot create folders under '" + out_dir + "': " + ec.message());
  EurocExportSummary summary;
  std::vector<std::string> cam_csv(rig.num_cameras(), "#timestamp [ns],filename\n");
  std::vector<std::vector<int64_t>> cam_stamps(rig.num_cameras());
  std::string imu_csv = "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]\n";
  std::vector<StampedPose> gt;
  LogReader::Callbacks cb;
  cb.on_frame_set = [&](const FrameSet& f) -> Status {
    for (int c = 0; c < rig.num_cameras(); ++c) {
      if (!f.images[c]) continue;
      const CameraImage& img = *f.images[c];
      int type = CV_8UC1;
      if (img.encoding == "bgr8")
        type = CV_8UC3;
      else if (img.encoding == "mono16")
        type = CV_16UC1;
      else if (img.encoding != "mono8")
        return UnimplementedError("cannot export image encoding '" + img.encoding + "'");
      const cv::Mat m(img.height, img.width, type, const_cast<uint8_t*>(img.data.data()), img.step);
      const std::string name = std::to_string(f.t_ns) + ".png";
      const fs::path file = mav0 / ("cam" + std::to_string(c)) / "data" / name;
      if (!cv::imwrite(file.string(), m)) return IoError("cannot write '" + file.string() + "'");
      cam_csv[c] += std::to_string(f.t_ns) + "," + name + "\n";
      cam_stamps[c].push_back(f.t_ns);
      ++summary.images;
    }
    return Status::Ok();
  };
  cb.on_imu = [&](const ImuSample& s) {
    imu_csv +=
        fmt::format("{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g}\n", s.t_ns, s.gyro.x(), s.gyro.y(), s.gyro.z(), s.accel.x(), s.accel.y(), s.accel.z());
    ++summary.imu_samples;
    return Status::Ok();
  };
  cb.on_pose = [&](const std::string& topic, const StampedPose& p) {
    if (topic == kMocapTopic) gt.push_back(p);
    return Status::Ok();
  };
  OMNI_RETURN_IF_ERROR(reader->Read(cb));
  for (int c = 0; c < rig.num_cameras(); ++c) {
    const fs::path cam_dir = mav0 / ("cam" + std::to_string(c));
    OMNI_RETURN_IF_ERROR(WriteFileAtomically((cam_dir / "data.csv").string(), cam_csv[c]));
    double rate = 0;
    const auto& st = cam_stamps[c];
    if (st.size() > 1) rate = std::round((st.size() - 1) * 1e9 / (st.back() - st.front()));
    OMNI_RETURN_IF_ERROR(WriteFileAtomically((cam_dir / "sensor.yaml").string(), SensorYaml(rig.cameras[c], rate)));
  }
  OMNI_RETURN_IF_ERROR(WriteFileAtomically((mav0 / "imu0" / "data.csv").string(), imu_csv));
  if (rig.imu) OMNI_RETURN_IF_ERROR(WriteFileAtomically((mav0 / "imu0" / "sensor.yaml").string(), ImuSensorYaml(*rig.imu)));
  OMNI_RETURN_IF_ERROR(SaveKalibrCamchain(rig, (mav0 / "camchain.yaml").string()));
  if (rig.imu) OMNI_RETURN_IF_ERROR(SaveKalibrImu(*rig.imu, (mav0 / "imu.yaml").string()));
  if (!gt.empty()) {
    fs::create_directories(mav0 / "state_groundtruth_estimate0", ec);
    OMNI_RETURN_IF_ERROR(WriteEurocGroundTruth((mav0 / "state_groundtruth_estimate0" / "data.csv").string(), gt));
    summary.gt_poses = gt.size();
  }
  return summary;
}

}  // namespace omni::formats
