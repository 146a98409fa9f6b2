#include "omni/formats/trajectory_io.h"

#include <fmt/format.h>

#include <Eigen/SVD>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <memory>
#include <string_view>

#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/core/time.h"

namespace omni::formats {
namespace {

// What istringstream's >> skips too: " \t\r\v\f" (and '\n', which never is inside a line).
constexpr bool IsSpace(char c) { return c == ' ' || (c >= '\t' && c <= '\r'); }

std::string_view Trim(std::string_view s) {
  size_t b = 0, e = s.size();
  while (b < e && IsSpace(s[b])) ++b;
  while (e > b && IsSpace(s[e - 1])) --e;
  return s.substr(b, e - b);
}

// The fields of a line: split at `sep` (each trimmed; a trailing separator gives an empty last
// field), or at runs of white space for ' '. Views into `line`, into *out (reused line by line).
void SplitInto(std::string_view line, char sep, std::vector<std::string_view>* out) {
  out->clear();
  if (sep == ' ') {
    for (size_t b = 0; b < line.size();) {
      if (IsSpace(line[b])) {
        ++b;
        continue;
      }
      size_t e = b;
      while (e < line.size() && !IsSpace(line[e])) ++e;
      out->push_back(line.substr(b, e - b));
      b = e;
    }
    return;
  }
  if (line.empty()) return;
  for (size_t b = 0;;) {
    const size_t e = line.find(sep, b);
    out->push_back(Trim(line.substr(b, e == std::string_view::npos ? std::string_view::npos : e - b)));
    if (e == std::string_view::npos) break;
    b = e + 1;
  }
}

std::vector<std::string_view> Split(std::string_view line, char sep) {
  std::vector<std::string_view> out;
  SplitInto(line, sep, &out);
  return out;
}

// Where a field is, for errors ("file.txt:12 column 3"); the text is made only for an error.
struct Where {
  const std::string& path;
  size_t line;
  int column = 0;
  Where Column(int c) const { return {path, line, c}; }
  std::string str() const { return path + ":" + std::to_string(line) + (column > 0 ? " column " + std::to_string(column) : ""); }
};

// A finite decimal number as Python's float() reads it (what numpy.loadtxt / evo accept): an
// optional sign, digits, a point, an exponent; no hexadecimal.
Result<double> Number(std::string_view s, const Where& where) {
  std::string_view digits = s;
  const bool plus = !digits.empty() && digits[0] == '+';  // from_chars takes only '-'.
  if (plus) digits.remove_prefix(1);
  double v = 0;
  const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), v);
  if (digits.empty() || (plus && digits[0] == '-') || ec != std::errc() || end != digits.data() + digits.size() || !std::isfinite(v)) {
    return ParseError(where.str() + ": '" + std::string(s) + "' is not a finite number");
  }
  return v;
}

// `info`, or `local` where the caller passed none, reset for a file of `format`.
TrajectoryFileInfo* StartInfo(TrajectoryFileInfo* info, TrajectoryFileInfo* local, const char* format) {
  if (!info) info = local;
  *info = TrajectoryFileInfo{};
  info->format = format;
  return info;
}

// A file's data lines (not blank, not '#' comments), trimmed, with their line numbers.
struct Lines {
  std::shared_ptr<const FileBytes> content;  // What `text` views.
  std::vector<std::string_view> text;
  std::vector<int> number;
};

Lines SplitLines(std::shared_ptr<const FileBytes> content) {
  Lines out;
  out.content = std::move(content);
  const std::string_view all = out.content->view();
  const size_t newlines = static_cast<size_t>(std::count(all.begin(), all.end(), '\n'));
  out.text.reserve(newlines + 1);
  out.number.reserve(newlines + 1);
  int n = 0;
  for (size_t b = 0; b < all.size();) {
    const size_t e = std::min(all.find('\n', b), all.size());
    ++n;
    const std::string_view line = Trim(all.substr(b, e - b));
    if (!line.empty() && line[0] != '#') {
      out.text.push_back(line);
      out.number.push_back(n);
    }
    b = e + 1;
  }
  return out;
}

Result<Lines> DataLines(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(std::shared_ptr<const FileBytes> content, MapFile(path));
  return SplitLines(std::move(content));
}

}  // namespace

std::vector<std::string> TrajectoryFileInfo::Warnings(const std::string& name) const {
  std::vector<std::string> w;
  if (repeated_stamps) w.push_back(fmt::format("{}: {} repeated stamps (kept, as evo does)", name, repeated_stamps));
  if (out_of_order_stamps) {
    w.push_back(fmt::format("{}: {} stamps before the previous one (kept in file order, as evo does)", name, out_of_order_stamps));
  }
  if (unnormalized_quaternions) {
    w.push_back(fmt::format("{}: {} quaternions not of unit norm (within 1e-3), normalized", name, unnormalized_quaternions));
  }
  if (!stamped)
    w.push_back(fmt::format("{}: no stamps (KITTI without a times file): poses are matched by index", name));
  else if (stamp_decimals < 9) {
    w.push_back(fmt::format("{}: stamps carry {} decimals of a second (a resolution of {:g} s), not nanoseconds", name, stamp_decimals,
                            std::pow(10.0, -stamp_decimals)));
  }
  return w;
}

Status ValidateTrajectory(const std::string& name, std::vector<StampedPose>* poses, const std::vector<int>& lines, TrajectoryFileInfo* info) {
  if (poses->empty()) return ParseError(name + ": no poses");
  size_t repeated = 0, backwards = 0;
  for (size_t i = 1; i < poses->size(); ++i) {
    const int64_t t = (*poses)[i].t_ns, prev = (*poses)[i - 1].t_ns;
    if (t == prev) ++repeated;
    if (t < prev) {
      if (backwards == 0 && i < lines.size() && lines[i] > 0) {
        LogDebug("{}:{}: timestamp {} is before the previous one ({})", name, lines[i], FormatNsAsSeconds(t), FormatNsAsSeconds(prev));
      }
      ++backwards;
    }
  }
  if (info) {
    info->repeated_stamps = repeated;
    info->out_of_order_stamps = backwards;
  }
  return Status::Ok();
}

size_t SortByStamp(std::vector<StampedPose>* poses) {
  std::stable_sort(poses->begin(), poses->end(), [](const StampedPose& a, const StampedPose& b) { return a.t_ns < b.t_ns; });
  const size_t before = poses->size();
  poses->erase(std::unique(poses->begin(), poses->end(), [](const StampedPose& a, const StampedPose& b) { return a.t_ns == b.t_ns; }), poses->end());
  return before - poses->size();
}

namespace {

// Builds a pose from position and quaternion text fields (x y z, then qx qy qz qw).
// evo normalizes whatever quaternion a file holds; so do we, counting those off by more than 1e-3
// (a zero or non-finite one has no rotation and is an error).
Result<StampedPose> MakePose(int64_t t, const double* p, const Eigen::Quaterniond& q, const Where& where, TrajectoryFileInfo* info) {
  const double n = q.norm();
  if (!(n > 1e-6) || !std::isfinite(n)) return ParseError(fmt::format("{}: quaternion norm {:.6g} is not a rotation", where.str(), n));
  if (std::abs(n - 1.0) > 1e-3 && info) ++info->unnormalized_quaternions;
  return StampedPose{t, SE3(q.normalized(), Eigen::Vector3d(p[0], p[1], p[2]))};
}

// A stamp in seconds (any notation), with the fewest decimals seen so far kept in `info`.
Result<int64_t> Stamp(std::string_view text, const Where& where, TrajectoryFileInfo* info) {
  int decimals = 9;
  Result<int64_t> t = ParseSecondsToNs(text, &decimals);
  if (!t.ok()) return t.status().WithContext(where.str());
  if (info) info->stamp_decimals = std::min(info->stamp_decimals, decimals);
  return *t;
}

// A row of t (seconds), x y z, qx qy qz qw: TUM and plain motion-capture CSV.
Result<StampedPose> ParseTumRow(const std::vector<std::string_view>& f, const Where& where, TrajectoryFileInfo* info) {
  if (f.size() != 8) return ParseError(fmt::format("{}: expected 8 columns (t x y z qx qy qz qw), got {}", where.str(), f.size()));
  OMNI_ASSIGN_OR_RETURN(const int64_t t, Stamp(f[0], where, info));
  double v[7];
  for (int k = 0; k < 7; ++k) {
    OMNI_ASSIGN_OR_RETURN(v[k], Number(f[k + 1], where.Column(k + 2)));
  }
  return MakePose(t, v, Eigen::Quaterniond(v[6], v[3], v[4], v[5]), where, info);
}

Result<std::vector<StampedPose>> ReadTumLines(const std::string& path, const Lines& lines, TrajectoryFileInfo* info) {
  std::vector<StampedPose> poses;
  poses.reserve(lines.text.size());
  std::vector<std::string_view> f;
  for (size_t i = 0; i < lines.text.size(); ++i) {
    const Where where{path, static_cast<size_t>(lines.number[i])};
    SplitInto(lines.text[i], lines.text[i].find(',') != std::string_view::npos ? ',' : ' ', &f);
    OMNI_ASSIGN_OR_RETURN(StampedPose p, ParseTumRow(f, where, info));
    poses.push_back(p);
  }
  OMNI_RETURN_IF_ERROR(ValidateTrajectory(path, &poses, lines.number, info));
  return poses;
}

}  // namespace

Result<std::vector<StampedPose>> ReadTumTrajectory(const std::string& path, TrajectoryFileInfo* info) {
  TrajectoryFileInfo local;
  info = StartInfo(info, &local, "tum");
  OMNI_ASSIGN_OR_RETURN(const Lines lines, DataLines(path));
  return ReadTumLines(path, lines, info);
}

std::string ToTumText(const std::vector<StampedPose>& poses) {
  std::string s = "# timestamp tx ty tz qx qy qz qw\n";
  for (const StampedPose& p : poses) {
    const Eigen::Vector3d& t = p.pose.translation();
    const Eigen::Quaterniond& q = p.pose.so3();
    s +=
        fmt::format("{} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g} {:.17g}\n", FormatNsAsSeconds(p.t_ns), t.x(), t.y(), t.z(), q.x(), q.y(), q.z(), q.w());
  }
  return s;
}

Status WriteTumTrajectory(const std::string& path, const std::vector<StampedPose>& poses) { return WriteFileAtomically(path, ToTumText(poses)); }

namespace {

Result<std::vector<StampedPose>> ReadEurocLines(const std::string& path, const Lines& lines, TrajectoryFileInfo* info) {
  std::vector<StampedPose> poses;
  poses.reserve(lines.text.size());
  std::vector<std::string_view> f;
  for (size_t i = 0; i < lines.text.size(); ++i) {
    const Where where{path, static_cast<size_t>(lines.number[i])};
    SplitInto(lines.text[i], ',', &f);
    if (f.size() < 8) return ParseError(fmt::format("{}: expected at least 8 columns (timestamp, p xyz, q wxyz), got {}", where.str(), f.size()));
    // Nanoseconds, usually an integer; numpy writes "1.403715273262142976e+18".
    int decimals = 0;
    Result<int64_t> t = ParseDecimalScaled(f[0], 0, &decimals);
    if (!t.ok() && i == 0) continue;  // A header line without '#'.
    if (!t.ok()) return ParseError(where.str() + ": timestamp '" + std::string(f[0]) + "' is not a number of nanoseconds");
    info->stamp_decimals = std::min(info->stamp_decimals, 9 + std::min(0, decimals));
    double v[7];
    for (int k = 0; k < 7; ++k) {
      OMNI_ASSIGN_OR_RETURN(v[k], Number(f[k + 1], where.Column(k + 2)));
    }
    OMNI_ASSIGN_OR_RETURN(StampedPose p, MakePose(*t, v, Eigen::Quaterniond(v[3], v[4], v[5], v[6]), where, info));
    poses.push_back(p);
  }
  OMNI_RETURN_IF_ERROR(ValidateTrajectory(path, &poses, lines.number, info));
  return poses;
}

}  // namespace

Result<std::vector<StampedPose>> ReadEurocGroundTruth(const std::string& path, TrajectoryFileInfo* info) {
  TrajectoryFileInfo local;
  info = StartInfo(info, &local, "euroc");
  OMNI_ASSIGN_OR_RETURN(const Lines lines, DataLines(path));
  return ReadEurocLines(path, lines, info);
}

Status WriteEurocGroundTruth(const std::string& path, const std::vector<StampedPose>& poses) {
  std::string s = "#timestamp, p_RS_R_x [m], p_RS_R_y [m], p_RS_R_z [m], q_RS_w [], q_RS_x [], q_RS_y [], q_RS_z []\n";
  for (const StampedPose& p : poses) {
    const Eigen::Vector3d& t = p.pose.translation();
    const Eigen::Quaterniond& q = p.pose.so3();
    s += fmt::format("{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g}\n", p.t_ns, t.x(), t.y(), t.z(), q.w(), q.x(), q.y(), q.z());
  }
  return WriteFileAtomically(path, s);
}

namespace {

// A Motive export's first line ("key,value" pairs): metres per unit of its Length Units; its
// Rotation Type must be quaternions.
Result<double> MotiveLengthScale(const std::string& path, std::string_view first_line) {
  double scale = 1.0;
  const std::vector<std::string_view> meta = Split(first_line, ',');
  for (size_t k = 0; k + 1 < meta.size(); k += 2) {
    if (meta[k] == "Length Units") {
      if (meta[k + 1] == "Millimeters")
        scale = 1e-3;
      else if (meta[k + 1] == "Centimeters")
        scale = 1e-2;
      else if (meta[k + 1] != "Meters")
        return ParseError(path + ":1: unknown Length Units '" + std::string(meta[k + 1]) + "'");
    }
    if (meta[k] == "Rotation Type" && meta[k + 1] != "Quaternion") {
      return UnimplementedError(path + ":1: Rotation Type '" + std::string(meta[k + 1]) + "' (export quaternions from Motive)");
    }
  }
  return scale;
}

}  // namespace

Result<std::vector<StampedPose>> ReadMocapCsv(const std::string& path, const MocapCsvOptions& options, TrajectoryFileInfo* info) {
  TrajectoryFileInfo local;
  info = StartInfo(info, &local, "mocap");
  OMNI_ASSIGN_OR_RETURN(const std::string content, ReadFileToString(path));
  std::vector<std::string_view> rows;  // Every line, trimmed (Motive's blank line matters).
  for (size_t b = 0; b < content.size();) {
    const size_t e = std::min(content.find('\n', b), content.size());
    rows.push_back(Trim(std::string_view(content).substr(b, e - b)));
    b = e + 1;
  }
  if (rows.empty()) return ParseError(path + ": empty file");
  std::vector<StampedPose> poses;
  std::vector<int> numbers;
  if (rows[0].rfind("Format Version", 0) != 0) {
    // Plain t,x,y,z,qx,qy,qz,qw.
    for (size_t i = 0; i < rows.size(); ++i) {
      if (rows[i].empty() || rows[i][0] == '#') continue;
      const Where where{path, i + 1};
      const std::vector<std::string_view> f = Split(rows[i], ',');
      if (i == 0 && !f.empty() && !ParseSecondsToNs(f[0]).ok()) continue;  // Header line.
      OMNI_ASSIGN_OR_RETURN(StampedPose p, ParseTumRow(f, where, info));
      poses.push_back(p);
      numbers.push_back(static_cast<int>(i + 1));
    }
    OMNI_RETURN_IF_ERROR(ValidateTrajectory(path, &poses, numbers, info));
    return poses;
  }
  info->format = "motive";
  // Motive: line 1 holds "key,value" pairs (Length Units, ...); then a blank line; then the
  // header rows Type / Name / ID / (Rotation|Position...) / Frame,Time,X,Y,Z,W...
  OMNI_ASSIGN_OR_RETURN(const double scale, MotiveLengthScale(path, rows[0]));
  int type_row = -1, name_row = -1, kind_row = -1, axis_row = -1;
  for (int i = 1; i < static_cast<int>(rows.size()) && i < 12; ++i) {
    const std::vector<std::string_view> f = Split(rows[i], ',');
    if (f.size() < 2) continue;
    if (f[1] == "Type") type_row = i;
    if (f[1] == "Name") name_row = i;
    if (f.size() > 2 && (f[2] == "Rotation" || f[2] == "Position")) kind_row = i;
    if (f[0] == "Frame") axis_row = i;
  }
  if (type_row < 0 || name_row < 0 || kind_row < 0 || axis_row < 0) {
    return ParseError(path + ": Motive header rows (Type, Name, Rotation/Position, Frame) not found");
  }
  const auto types = Split(rows[type_row], ','), names = Split(rows[name_row], ','), kinds = Split(rows[kind_row], ','), axes = Split(rows[axis_row], ',');
  std::string body = options.rigid_body;
  int col[7];  // x y z (position), qx qy qz qw.
  std::fill(col, col + 7, -1);
  for (size_t c = 2; c < axes.size() && c < types.size() && c < names.size() && c < kinds.size(); ++c) {
    if (types[c] != "Rigid Body") continue;
    if (body.empty()) body = std::string(names[c]);
    if (names[c] != body) continue;
    const std::string_view a = axes[c];
    if (kinds[c] == "Position") col[a == "X" ? 0 : a == "Y" ? 1 : 2] = static_cast<int>(c);
    if (kinds[c] == "Rotation") col[a == "X" ? 3 : a == "Y" ? 4 : a == "Z" ? 5 : 6] = static_cast<int>(c);
  }
  for (int k = 0; k < 7; ++k) {
    if (col[k] < 0) {
      return NotFoundError(path + ": rigid body '" + (body.empty() ? "<none>" : body) + "' with Position X,Y,Z and Rotation X,Y,Z,W not found");
    }
  }
  int untracked = 0;
  for (size_t i = axis_row + 1; i < rows.size(); ++i) {
    if (rows[i].empty()) continue;
    const Where where{path, i + 1};
    const std::vector<std::string_view> f = Split(rows[i], ',');
    if (f.size() < 2) return ParseError(where.str() + ": expected Frame,Time,...");
    bool missing = false;
    for (int k = 0; k < 7; ++k) missing |= static_cast<size_t>(col[k]) >= f.size() || f[col[k]].empty();
    if (missing) {
      ++untracked;
      continue;
    }
    OMNI_ASSIGN_OR_RETURN(const int64_t t, Stamp(f[1], where, info));
    double v[7];
    for (int k = 0; k < 7; ++k) {
      OMNI_ASSIGN_OR_RETURN(v[k], Number(f[col[k]], where.Column(col[k] + 1)));
    }
    for (int k = 0; k < 3; ++k) v[k] *= scale;
    OMNI_ASSIGN_OR_RETURN(StampedPose p, MakePose(t, v, Eigen::Quaterniond(v[6], v[3], v[4], v[5]), where, info));
    poses.push_back(p);
    numbers.push_back(static_cast<int>(i + 1));
  }
  if (untracked > 0) LogWarning("{}: skipped {} frames where rigid body '{}' is not tracked", path, untracked, body);
  OMNI_RETURN_IF_ERROR(ValidateTrajectory(path, &poses, numbers, info));
  return poses;
}

Result<std::vector<StampedPose>> ReadKittiPoses(const std::string& path, const std::string& times_path, TrajectoryFileInfo* info) {
  TrajectoryFileInfo local;
  info = StartInfo(info, &local, "kitti");
  OMNI_ASSIGN_OR_RETURN(const Lines lines, DataLines(path));
  std::vector<int64_t> stamps;
  if (!times_path.empty()) {
    OMNI_ASSIGN_OR_RETURN(const Lines times, DataLines(times_path));
    for (size_t i = 0; i < times.text.size(); ++i) {
      const std::vector<std::string_view> f = Split(times.text[i], ' ');
      const Where where{times_path, static_cast<size_t>(times.number[i])};
      if (f.size() != 1) return ParseError(fmt::format("{}: expected one stamp (seconds), got {} columns", where.str(), f.size()));
      OMNI_ASSIGN_OR_RETURN(const int64_t t, Stamp(f[0], where, info));
      stamps.push_back(t);
    }
    if (stamps.size() != lines.text.size()) {
      return InvalidArgumentError(fmt::format("{} has {} stamps but {} has {} poses", times_path, stamps.size(), path, lines.text.size()));
    }
  } else {
    info->stamped = false;
  }
  std::vector<StampedPose> poses;
  poses.reserve(lines.text.size());
  for (size_t i = 0; i < lines.text.size(); ++i) {
    const Where where{path, static_cast<size_t>(lines.number[i])};
    const std::vector<std::string_view> f = Split(lines.text[i], ' ');
    if (f.size() != 12) return ParseError(fmt::format("{}: expected 12 numbers (a 3x4 pose, row-major), got {}", where.str(), f.size()));
    Eigen::Matrix<double, 3, 4> m;
    for (int k = 0; k < 12; ++k) {
      OMNI_ASSIGN_OR_RETURN(m(k / 4, k % 4), Number(f[k], where.Column(k + 1)));
    }
    // Printed rotations are orthonormal to their digits: the nearest rotation (SVD), as evo's se3 check allows.
    const Eigen::Matrix3d R = m.leftCols<3>();
    Eigen::JacobiSVD<Eigen::Matrix3d> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
    Eigen::Matrix3d Rn = svd.matrixU() * svd.matrixV().transpose();
    if (Rn.determinant() < 0 || (Rn - R).norm() > 1e-2) {
      return ParseError(fmt::format("{}: the 3x3 part is not a rotation (off by {:.3g})", where.str(), (Rn - R).norm()));
    }
    if ((Rn - R).norm() > 1e-3) ++info->unnormalized_quaternions;
    const int64_t t = stamps.empty() ? static_cast<int64_t>(i) * kNsPerSecond : stamps[i];
    poses.push_back({t, SE3(Eigen::Quaterniond(Rn).normalized(), m.col(3))});
  }
  OMNI_RETURN_IF_ERROR(ValidateTrajectory(path, &poses, lines.number, info));
  return poses;
}

Status WriteKittiPoses(const std::string& path, const std::vector<StampedPose>& poses, const std::string& times_path) {
  std::string s, times;
  for (const StampedPose& p : poses) {
    const Eigen::Matrix4d T = p.pose.Matrix();
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 4; ++c) s += fmt::format("{}{:.17g}", r || c ? " " : "", T(r, c));
    }
    s += "\n";
    times += FormatNsAsSeconds(p.t_ns) + "\n";
  }
  OMNI_RETURN_IF_ERROR(WriteFileAtomically(path, s));
  if (!times_path.empty()) return WriteFileAtomically(times_path, times);
  return Status::Ok();
}

Result<std::vector<StampedPose>> ReadTrajectory(const std::string& path, TrajectoryFileInfo* info, const std::string& kitti_times) {
  OMNI_ASSIGN_OR_RETURN(const Lines lines, DataLines(path));
  if (lines.text.empty()) return ParseError(path + ": no data lines");
  if (lines.text[0].rfind("Format Version", 0) == 0) return ReadMocapCsv(path, {}, info);
  // The first data line decides; a header line without '#' ("timestamp,x,...") gives way to the next.
  const std::vector<std::string_view> head = Split(lines.text[0], lines.text[0].find(',') != std::string_view::npos ? ',' : ' ');
  const std::string_view first_line = lines.text.size() > 1 && (head.empty() || !ParseDecimalScaled(head[0], 0).ok()) ? lines.text[1] : lines.text[0];
  const std::vector<std::string_view> commas = Split(first_line, ','), spaces = Split(first_line, ' ');
  if (commas.size() >= 8) {
    // EuRoC's header names its columns ("#timestamp [ns], p_RS_R_x [m], ..."); without one, EuRoC
    // stamps are nanoseconds (>= 1e12 for any real clock) where plain mocap CSV holds seconds. A
    // log whose clock starts near zero (a simulated one) has small nanosecond stamps: the header
    // tells them apart.
    const std::string_view raw = lines.content->view();
    const std::string_view header = raw.substr(0, raw.find('\n'));
    const bool euroc_header =
        !header.empty() && header[0] == '#' && (header.find("p_RS_R") != std::string_view::npos || header.find("[ns]") != std::string_view::npos);
    Result<int64_t> first = ParseDecimalScaled(commas[0], 0);
    if (euroc_header || (first.ok() && *first >= 1'000'000'000'000LL)) {
      TrajectoryFileInfo local;
      info = StartInfo(info, &local, "euroc");
      return ReadEurocLines(path, lines, info);
    }
    if (commas.size() == 8) return ReadMocapCsv(path, {}, info);
  }
  if (commas.size() == 1 && spaces.size() == 12) return ReadKittiPoses(path, kitti_times, info);
  if (commas.size() == 1 && spaces.size() == 8) {  // The lines already read.
    TrajectoryFileInfo local;
    info = StartInfo(info, &local, "tum");
    return ReadTumLines(path, lines, info);
  }
  return ParseError(path + ": not a TUM, EuRoC, KITTI or motion-capture trajectory (first data line has " +
                    std::to_string(std::max(commas.size(), spaces.size())) + " columns)");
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
