#include "omni/formats/trajectory_io.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <sstream>

#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/core/time.h"

namespace omni::formats {
namespace {

std::string Trim(const std::string& s) {
  const size_t b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r") - b + 1);
}

std::vector<std::string> Split(const std::string& line, char sep) {
  std::vector<std::string> out;
  if (sep == ' ') {
    std::istringstream ss(line);
    std::string c;
    while (ss >> c) out.push_back(c);
    return out;
  }
  std::stringstream ss(line);
  std::string c;
  while (std::getline(ss, c, sep)) out.push_back(Trim(c));
  if (!line.empty() && line.back() == sep) out.push_back("");
  return out;
}

Result<double> Number(const std::string& s, const std::string& where) {
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (s.empty() || end != s.c_str() + s.size() || !std::isfinite(v)) {
    return ParseError(where + ": '" + s + "' is not a finite number");
  }
  return v;
}

struct Lines {
  std::vector<std::string> text;
  std::vector<int> number;
};

Result<Lines> DataLines(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const std::string content, ReadFileToString(path));
  Lines out;
  std::istringstream ss(content);
  std::string line;
  int n = 0;
  while (std::getline(ss, line)) {
    ++n;
    line = Trim(line);
    if (line.empty() || line[0] == '#') continue;
    out.text.push_back(line);
    out.number.push_back(n);
  }
  return out;
}

}  // namespace

Status ValidateTrajectory(const std::string& name, std::vector<StampedPose>* poses, const std::vector<int>& lines) {
  if (poses->empty()) return ParseError(name + ": no poses");
  for (size_t i = 0; i < poses->size(); ++i) {
    if (i > 0 && (*poses)[i].t_ns <= (*poses)[i - 1].t_ns) {
      return ParseError(fmt::format("{}:{}: timestamp {} is not after the previous one ({}): not monotonic", name,
                                    lines[i], FormatNsAsSeconds((*poses)[i].t_ns), FormatNsAsSeconds((*poses)[i - 1].t_ns)));
    }
  }
  return Status::Ok();
}

namespace {

// Builds a pose from position and quaternion text fields (x y z, then qx qy qz qw).
Result<StampedPose> MakePose(int64_t t, const std::vector<double>& p, const Eigen::Quaterniond& q, const std::string& where) {
  const double n = q.norm();
  if (std::abs(n - 1.0) > 1e-3) return ParseError(fmt::format("{}: quaternion norm {:.6f} is not 1", where, n));
  return StampedPose{t, SE3(q.normalized(), Eigen::Vector3d(p[0], p[1], p[2]))};
}

// A row of t (seconds), x y z, qx qy qz qw: TUM and plain motion-capture CSV.
Result<StampedPose> ParseTumRow(const std::vector<std::string>& f, const std::string& where) {
  if (f.size() != 8) return ParseError(fmt::format("{}: expected 8 columns (t x y z qx qy qz qw), got {}", where, f.size()));
  Result<int64_t> t = ParseSecondsToNs(f[0]);
  if (!t.ok()) return t.status().WithContext(where);
  std::vector<double> v(7);
  for (int k = 0; k < 7; ++k) {
    OMNI_ASSIGN_OR_RETURN(v[k], Number(f[k + 1], where + " column " + std::to_string(k + 2)));
  }
  return MakePose(*t, v, Eigen::Quaterniond(v[6], v[3], v[4], v[5]), where);
}

}  // namespace

Result<std::vector<StampedPose>> ReadTumTrajectory(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const Lines lines, DataLines(path));
  std::vector<StampedPose> poses;
  for (size_t i = 0; i < lines.text.size(); ++i) {
    const std::string where = path + ":" + std::to_string(lines.number[i]);
    const std::vector<std::string> f = Split(lines.text[i], lines.text[i].find(',') != std::string::npos ? ',' : ' ');
    OMNI_ASSIGN_OR_RETURN(StampedPose p, ParseTumRow(f, where));
    poses.push_back(p);
  }
  OMNI_RETURN_IF_ERROR(ValidateTrajectory(path, &poses, lines.number));
  return poses;
}

std::string ToTumText(const std::vector<StampedPose>& poses) {
  std::string s = "# timestamp tx ty tz qx qy qz qw\n";
  for (const StampedPose& p : poses) {
    const Eigen::Vector3d& t = p.pose.translation();
    const Eigen::Quaterniond& q = p.pose.so3();
    s += fmt::format("{} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g}\n", FormatNsAsSeconds(p.t_ns), t.x(), t.y(),
                     t.z(), q.x(), q.y(), q.z(), q.w());
  }
  return s;
}

Status WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses) {
  return WriteFileAtomically(path, ToTumText(poses));
}

Result<std::vector<StampedPose>> ReadEurocGroundTruth(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const Lines lines, DataLines(path));
  std::vector<StampedPose> poses;
  for (size_t i = 0; i < lines.text.size(); ++i) {
    const std::string where = path + ":" + std::to_string(lines.number[i]);
    const std::vector<std::string> f = Split(lines.text[i], ',');
    if (f.size() < 8) return ParseError(fmt::format("{}: expected at least 8 columns (timestamp, p xyz, q wxyz), got {}", where, f.size()));
    if (f[0].empty() || f[0].find_first_not_of("0123456789") != std::string::npos) {
      return ParseError(where + ": timestamp '" + f[0] + "' is not an integer number of nanoseconds");
    }
    const int64_t t = std::stoll(f[0]);
    std::vector<double> v(7);
    for (int k = 0; k < 7; ++k) {
      OMNI_ASSIGN_OR_RETURN(v[k], Number(f[k + 1], where + " column " + std::to_string(k + 2)));
    }
    OMNI_ASSIGN_OR_RETURN(StampedPose p, MakePose(t, v, Eigen::Quaterniond(v[3], v[4], v[5], v[6]), where));
    poses.push_back(p);
  }
  OMNI_RETURN_IF_ERROR(ValidateTrajectory(path, &poses, lines.number));
  return poses;
}

Status WriteEurocGroundTruth(const std::string& path, const std::vector<StampedPose>& poses) {
  std::string s = "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z []\n";
  for (const StampedPose& p : poses) {
    const Eigen::Vector3d& t = p.pose.translation();
    const Eigen::Quaterniond& q = p.pose.so3();
    s += fmt::format("{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g}\n", p.t_ns, t.x(), t.y(), t.z(), q.w(),
                     q.x(), q.y(), q.z());
  }
  return WriteFileAtomically(path, s);
}

Result<std::vector<StampedPose>> ReadMocapCsv(const std::string& path, const MocapCsvOptions& options) {
  OMNI_ASSIGN_OR_RETURN(const std::string content, ReadFileToString(path));
  std::istringstream ss(content);
  std::vector<std::string> rows;
  std::string line;
  while (std::getline(ss, line)) rows.push_back(Trim(line));
  if (rows.empty()) return ParseError(path + ": empty file");
  std::vector<StampedPose> poses;
  std::vector<int> numbers;
  if (rows[0].rfind("Format Version", 0) != 0) {
    // Plain t,x,y,z,qx,qy,qz,qw.
    for (size_t i = 0; i < rows.size(); ++i) {
      if (rows[i].empty() || rows[i][0] == '#') continue;
      const std::string where = path + ":" + std::to_string(i + 1);
      const std::vector<std::string> f = Split(rows[i], ',');
      if (i == 0 && !f.empty() && !ParseSecondsToNs(f[0]).ok()) continue;  // Header line.
      OMNI_ASSIGN_OR_RETURN(StampedPose p, ParseTumRow(f, where));
      poses.push_back(p);
      numbers.push_back(static_cast<int>(i + 1));
    }
    OMNI_RETURN_IF_ERROR(ValidateTrajectory(path, &poses, numbers));
    return poses;
  }
  // Motive: line 1 holds "key,value" pairs (Length Units, ...); then a blank line; then the
  // header rows Type / Name / ID / (Rotation|Position...) / Frame,Time,X,Y,Z,W...
  double scale = 1.0;
  {
    const std::vector<std::string> meta = Split(rows[0], ',');
    for (size_t k = 0; k + 1 < meta.size(); k += 2) {
      if (meta[k] == "Length Units") {
        if (meta[k + 1] == "Millimeters") scale = 1e-3;
        else if (meta[k + 1] == "Centimeters") scale = 1e-2;
        else if (meta[k + 1] != "Meters") return ParseError(path + ":1: unknown Length Units '" + meta[k + 1] + "'");
      }
      if (meta[k] == "Rotation Type" && meta[k + 1] != "Quaternion") {
        return UnimplementedError(path + ":1: Rotation Type '" + meta[k + 1] + "' (export quaternions from Motive)");
      }
    }
  }
  int type_row = -1, name_row = -1, kind_row = -1, axis_row = -1;
  for (int i = 1; i < static_cast<int>(rows.size()) && i < 12; ++i) {
    const std::vector<std::string> f = Split(rows[i], ',');
    if (f.size() < 2) continue;
    if (f[1] == "Type") type_row = i;
    if (f[1] == "Name") name_row = i;
    if (f.size() > 2 && (f[2] == "Rotation" || f[2] == "Position")) kind_row = i;
    if (f[0] == "Frame") axis_row = i;
  }
  if (type_row < 0 || name_row < 0 || kind_row < 0 || axis_row < 0) {
    return ParseError(path + ": Motive header rows (Type, Name, Rotation/Position, Frame) not found");
  }
  const auto types = Split(rows[type_row], ','), names = Split(rows[name_row], ','), kinds = Split(rows[kind_row], ','),
             axes = Split(rows[axis_row], ',');
  std::string body = options.rigid_body;
  int col[7];  // x y z (position), qx qy qz qw.
  std::fill(col, col + 7, -1);
  for (size_t c = 2; c < axes.size() && c < types.size() && c < names.size() && c < kinds.size(); ++c) {
    if (types[c] != "Rigid Body") continue;
    if (body.empty()) body = names[c];
    if (names[c] != body) continue;
    const std::string& a = axes[c];
    if (kinds[c] == "Position") col[a == "X" ? 0 : a == "Y" ? 1 : 2] = static_cast<int>(c);
    if (kinds[c] == "Rotation") col[a == "X" ? 3 : a == "Y" ? 4 : a == "Z" ? 5 : 6] = static_cast<int>(c);
  }
  for (int k = 0; k < 7; ++k) {
    if (col[k] < 0) {
      return NotFoundError(path + ": rigid body '" + (body.empty() ? "<none>" : body) +
                           "' with Position X,Y,Z and Rotation X,Y,Z,W not found");
    }
  }
  int untracked = 0;
  for (size_t i = axis_row + 1; i < rows.size(); ++i) {
    if (rows[i].empty()) continue;
    const std::string where = path + ":" + std::to_string(i + 1);
    const std::vector<std::string> f = Split(rows[i], ',');
    if (f.size() < 2) return ParseError(where + ": expected Frame,Time,...");
    bool missing = false;
    for (int k = 0; k < 7; ++k) missing |= static_cast<size_t>(col[k]) >= f.size() || f[col[k]].empty();
    if (missing) {
      ++untracked;
      continue;
    }
    Result<int64_t> t = ParseSecondsToNs(f[1]);
    if (!t.ok()) return t.status().WithContext(where);
    std::vector<double> v(7);
    for (int k = 0; k < 7; ++k) {
      OMNI_ASSIGN_OR_RETURN(v[k], Number(f[col[k]], where));
    }
    for (int k = 0; k < 3; ++k) v[k] *= scale;
    OMNI_ASSIGN_OR_RETURN(StampedPose p, MakePose(*t, v, Eigen::Quaterniond(v[6], v[3], v[4], v[5]), where));
    poses.push_back(p);
    numbers.push_back(static_cast<int>(i + 1));
  }
  if (untracked > 0) LogWarning("{}: skipped {} frames where rigid body '{}' is not tracked", path, untracked, body);
  OMNI_RETURN_IF_ERROR(ValidateTrajectory(path, &poses, numbers));
  return poses;
}

Result<std::vector<StampedPose>> ReadTrajectory(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const Lines lines, DataLines(path));
  if (lines.text.empty()) return ParseError(path + ": no data lines");
  if (lines.text[0].rfind("Format Version", 0) == 0) return ReadMocapCsv(path);
  const std::vector<std::string> f = Split(lines.text[0], ',');
  if (f.size() >= 8 && f[0].find_first_not_of("0123456789") == std::string::npos && f[0].size() > 12) {
    return ReadEurocGroundTruth(path);
  }
  if (f.size() == 8 || Split(lines.text[0], ' ').size() == 8) {
    if (f.size() == 8) return ReadMocapCsv(path);
    return ReadTumTrajectory(path);
  }
  return ParseError(path + ": not a TUM, EuRoC or motion-capture trajectory (first data line has " +
                    std::to_string(std::max(f.size(), Split(lines.text[0], ' ').size())) + " columns)");
}

std::optional<SE3> InterpolatePose(const std::vector<StampedPose>& traj, int64_t t_ns, int64_t max_gap_ns) {
  auto it = std::lower_bound(traj.begin(), traj.end(), t_ns, [](const StampedPose& p, int64_t t) { return p.t_ns < t; });
  if (it == traj.end()) return std::nullopt;
  if (it->t_ns == t_ns) return it->pose;
  if (it == traj.begin()) return std::nullopt;
  const StampedPose& a = *(it - 1);
  if (it->t_ns - a.t_ns > max_gap_ns) return std::nullopt;
  return Interpolate(a.pose, it->pose, static_cast<double>(t_ns - a.t_ns) / static_cast<double>(it->t_ns - a.t_ns));
}

}  // namespace omni::formats
