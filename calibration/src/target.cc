#include "omni/calibration/target.h"

#include <fmt/format.h>
#include <yaml-cpp/yaml.h>
#include <nlohmann/json.hpp>
#include <opencv2/aruco.hpp>
#include <opencv2/core.hpp>

#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "omni/core/data_files.h"
#include "omni/core/file_util.h"

namespace omni::calibration {
namespace {

// Reads the keys of one flat mapping (a Kalibr YAML or a Basalt JSON) into numbers, refusing
// keys that the target type does not know: a typo ("tagSpaceing") must not fall back to a default.
class KeyReader {
 public:
  KeyReader(std::string path, std::map<std::string, std::string> values) : path_(std::move(path)), values_(std::move(values)) {}

  Status Number(const std::string& key, double* out, bool required = true) {
    used_.insert(key);
    auto it = values_.find(key);
    if (it == values_.end()) {
      if (!required) return Status::Ok();
      std::string present;
      for (const auto& [k, v] : values_) present += (present.empty() ? "" : ", ") + k;
      return ParseError(fmt::format("{}: missing key '{}' (the file has: {})", path_, key, present));
    }
    char* end = nullptr;
    const double v = std::strtod(it->second.c_str(), &end);
    if (it->second.empty() || end != it->second.c_str() + it->second.size() || !std::isfinite(v)) {
      return ParseError(fmt::format("{}: '{}' is not a number: '{}'", path_, key, it->second));
    }
    *out = v;
    return Status::Ok();
  }
  Status Integer(const std::string& key, int* out) {
    double v = 0;
    OMNI_RETURN_IF_ERROR(Number(key, &v));
    if (v != std::floor(v) || std::abs(v) > 1e6) {
      return ParseError(fmt::format("{}: '{}' must be an integer, not {}", path_, key, values_[key]));
    }
    *out = static_cast<int>(v);
    return Status::Ok();
  }
  void Allow(const std::string& key) { used_.insert(key); }
  Status NoUnknownKeys() const {
    for (const auto& [key, value] : values_) {
      if (!used_.count(key)) {
        std::string known;
        for (const std::string& k : used_) known += (known.empty() ? "" : ", ") + k;
        return ParseError(fmt::format("{}: unknown key '{}' (this target type has: {})", path_, key, known));
      }
    }
    return Status::Ok();
  }
  std::string Text(const std::string& key) const {
    auto it = values_.find(key);
    return it == values_.end() ? std::string() : it->second;
  }

 private:
  std::string path_;
  std::map<std::string, std::string> values_;
  std::set<std::string> used_;
};

Result<std::map<std::string, std::string>> FlatMapping(const std::string& path, const std::string& text) {
  std::map<std::string, std::string> values;
  const size_t first = text.find_first_not_of(" \t\r\n");
  if (first != std::string::npos && text[first] == '{') {
    nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
    if (j.is_discarded() || !j.is_object()) return ParseError(path + ": not a valid JSON object");
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (it.value().is_number()) {
        values[it.key()] = it.value().dump();
      } else if (it.value().is_string()) {
        values[it.key()] = it.value().get<std::string>();
      } else {
        return ParseError(fmt::format("{}: '{}' must be a number or a string", path, it.key()));
      }
    }
    return values;
  }
  try {
    const YAML::Node root = YAML::Load(text);
    if (!root.IsMap()) return ParseError(path + ": not a YAML mapping of target keys");
    for (const auto& kv : root) {
      const std::string key = kv.first.as<std::string>();
      if (!kv.second.IsScalar()) return ParseError(fmt::format("{}: '{}' must be a single value", path, key));
      values[key] = kv.second.as<std::string>();
    }
  } catch (const YAML::Exception& e) {
    return ParseError(fmt::format("{}: {}", path, e.what()));
  }
  return values;
}

}  // namespace

const char* ToString(TargetType type) { return type == TargetType::kAprilGrid ? "aprilgrid" : "checkerboard"; }

CalibrationTarget CalibrationTarget::KalibrAprilGrid6x6() { return CalibrationTarget(); }

Result<CalibrationTarget> CalibrationTarget::Load(const std::string& given) {
  // A shipped target (hw/targets/aprilgrid_6x6.yaml) is found from any folder.
  OMNI_ASSIGN_OR_RETURN(const std::string path, ResolveDataFile(given));
  Result<std::string> text = ReadFileToString(path);
  if (!text.ok()) return text.status();
  Result<std::map<std::string, std::string>> values = FlatMapping(path, *text);
  if (!values.ok()) return values.status();
  KeyReader r(path, *values);
  CalibrationTarget t;
  // Kalibr names the type; Basalt's JSON is always an aprilgrid and has no type key.
  const std::string type = r.Text("target_type");
  r.Allow("target_type");
  if (type.empty() || type == "aprilgrid") {
    t.type = TargetType::kAprilGrid;
    OMNI_RETURN_IF_ERROR(r.Integer("tagCols", &t.tag_cols));
    OMNI_RETURN_IF_ERROR(r.Integer("tagRows", &t.tag_rows));
    OMNI_RETURN_IF_ERROR(r.Number("tagSize", &t.tag_size_m));
    OMNI_RETURN_IF_ERROR(r.Number("tagSpacing", &t.tag_spacing));
    r.Allow("tagFamily");  // Only 36h11 exists in Kalibr; checked below.
    const std::string family = r.Text("tagFamily");
    if (!family.empty() && family != "t36h11" && family != "tag36h11" && family != "36h11") {
      return UnimplementedError(fmt::format("{}: tag family '{}' is not supported (36h11 only)", path, family));
    }
  } else if (type == "checkerboard") {
    t.type = TargetType::kCheckerboard;
    OMNI_RETURN_IF_ERROR(r.Integer("targetRows", &t.rows));
    OMNI_RETURN_IF_ERROR(r.Integer("targetCols", &t.cols));
    OMNI_RETURN_IF_ERROR(r.Number("rowSpacingMeters", &t.row_spacing_m));
    OMNI_RETURN_IF_ERROR(r.Number("colSpacingMeters", &t.col_spacing_m));
  } else {
    return UnimplementedError(fmt::format("{}: target_type '{}' is not supported (aprilgrid or checkerboard)", path, type));
  }
  OMNI_RETURN_IF_ERROR(r.NoUnknownKeys());
  if (Status s = t.Validate(); !s.ok()) return s.WithContext(path);
  return t;
}

Status CalibrationTarget::Validate() const {
  if (type == TargetType::kAprilGrid) {
    if (tag_rows < 1 || tag_cols < 1 || tag_rows * tag_cols > 587) {
      return InvalidArgumentError(fmt::format("tagRows x tagCols = {} x {}: between 1 and 587 tags (the 36h11 family)", tag_rows, tag_cols));
    }
    if (!(tag_size_m > 0) || tag_size_m > 10) return InvalidArgumentError(fmt::format("tagSize {} m must be in (0, 10]", tag_size_m));
    if (!(tag_spacing > 0) || tag_spacing > 10)
      return InvalidArgumentError(fmt::format("tagSpacing {} must be in (0, 10] (a fraction of tagSize)", tag_spacing));
    if (tag_border_bits < 1 || tag_border_bits > 3) return InvalidArgumentError("tag border bits must be 1..3");
  } else {
    if (rows < 2 || cols < 2) return InvalidArgumentError(fmt::format("targetRows x targetCols = {} x {}: at least 2 x 2 inner corners", rows, cols));
    if (!(row_spacing_m > 0) || !(col_spacing_m > 0)) return InvalidArgumentError("rowSpacingMeters and colSpacingMeters must be positive");
  }
  return Status::Ok();
}

Status CalibrationTarget::SaveKalibr(const std::string& path) const {
  std::ostringstream o;
  if (type == TargetType::kAprilGrid) {
    o << "target_type: 'aprilgrid'\n" << fmt::format("tagCols: {}\ntagRows: {}\ntagSize: {}\ntagSpacing: {}\n", tag_cols, tag_rows, tag_size_m, tag_spacing);
  } else {
    o << "target_type: 'checkerboard'\n"
      << fmt::format("targetCols: {}\ntargetRows: {}\nrowSpacingMeters: {}\ncolSpacingMeters: {}\n", cols, rows, row_spacing_m, col_spacing_m);
  }
  return WriteFileAtomically(path, o.str());
}

int CalibrationTarget::NumPoints() const { return type == TargetType::kAprilGrid ? 4 * tag_rows * tag_cols : rows * cols; }

Eigen::Vector3d CalibrationTarget::Point(int id) const {
  if (type == TargetType::kCheckerboard) {
    return Eigen::Vector3d((id % cols) * col_spacing_m, (id / cols) * row_spacing_m, 0);
  }
  const int grid_cols = 2 * tag_cols;
  const int r = id / grid_cols, c = id % grid_cols;
  const double pitch = tag_size_m * (1 + tag_spacing);
  return Eigen::Vector3d((c / 2) * pitch + (c % 2) * tag_size_m, (r / 2) * pitch + (r % 2) * tag_size_m, 0);
}

std::array<int, 4> CalibrationTarget::TagCorners(int tag_id) const {
  const int r = tag_id / tag_cols, c = tag_id % tag_cols, g = 2 * tag_cols;
  return {(2 * r) * g + 2 * c, (2 * r) * g + 2 * c + 1, (2 * r + 1) * g + 2 * c + 1, (2 * r + 1) * g + 2 * c};
}

Eigen::Vector2d CalibrationTarget::Extent() const {
  if (type == TargetType::kCheckerboard) return Eigen::Vector2d((cols + 1) * col_spacing_m, (rows + 1) * row_spacing_m);
  const double pitch = tag_size_m * (1 + tag_spacing);
  return Eigen::Vector2d((tag_cols - 1) * pitch + tag_size_m, (tag_rows - 1) * pitch + tag_size_m);
}

Eigen::Vector3d CalibrationTarget::Center() const {
  const Eigen::Vector2d e = Extent();
  if (type == TargetType::kCheckerboard) return Eigen::Vector3d(e.x() / 2 - col_spacing_m, e.y() / 2 - row_spacing_m, 0);
  return Eigen::Vector3d(e.x() / 2, e.y() / 2, 0);
}

std::string CalibrationTarget::Summary() const {
  if (type == TargetType::kCheckerboard) {
    return fmt::format("checkerboard {}x{} inner corners, squares {:.1f} x {:.1f} mm", rows, cols, 1e3 * row_spacing_m, 1e3 * col_spacing_m);
  }
  return fmt::format("aprilgrid {}x{} (36h11), tags {:.1f} mm, spacing {:.2f} ({} corners)", tag_rows, tag_cols, 1e3 * tag_size_m, tag_spacing, NumPoints());
}

Result<TargetLayout> LayOutTarget(const CalibrationTarget& t) {
  OMNI_RETURN_IF_ERROR(t.Validate());
  TargetLayout layout;
  if (t.type == TargetType::kCheckerboard) {
    // Squares from one beyond the first inner corner to one beyond the last, (-1, -1) black.
    for (int r = -1; r < t.rows; ++r) {
      for (int c = -1; c < t.cols; ++c) {
        if (((r + c) & 1) == 0) layout.squares.push_back({c * t.col_spacing_m, r * t.row_spacing_m, (c + 1) * t.col_spacing_m, (r + 1) * t.row_spacing_m});
      }
    }
    return layout;
  }
  const cv::Ptr<cv::aruco::Dictionary> dict = cv::aruco::getPredefinedDictionary(cv::aruco::DICT_APRILTAG_36h11);
  const int cells = 6 + 2 * t.tag_border_bits;
  const double pitch = t.tag_size_m * (1 + t.tag_spacing), gap = t.tag_size_m * t.tag_spacing;
  for (int id = 0; id < t.NumTags(); ++id) {
    cv::Mat marker;
    cv::aruco::drawMarker(dict, id, cells, marker, t.tag_border_bits);  // One pixel per cell.
    cv::flip(marker, marker, -1);                                       // Upside down, as Kalibr prints it (kMarkerCorner).
    TargetLayout::Tag tag;
    tag.origin = Eigen::Vector2d((id % t.tag_cols) * pitch, (id / t.tag_cols) * pitch);
    tag.cells = cells;
    tag.bits.assign(marker.ptr<uint8_t>(), marker.ptr<uint8_t>() + cells * cells);
    layout.tags.push_back(std::move(tag));
  }
  for (int r = 0; r <= t.tag_rows; ++r) {
    for (int c = 0; c <= t.tag_cols; ++c) layout.squares.push_back({c * pitch - gap, r * pitch - gap, c * pitch, r * pitch});
  }
  return layout;
}

Result<TargetImage> RenderTargetImage(const CalibrationTarget& t, int ppc, int margin_cells) {
  OMNI_RETURN_IF_ERROR(t.Validate());
  if (ppc < 1 || margin_cells < 0) return InvalidArgumentError("pixels per cell must be >= 1 and the margin >= 0");
  TargetImage img;
  const double cell_m = t.type == TargetType::kAprilGrid ? t.tag_size_m / (6 + 2 * t.tag_border_bits) : t.row_spacing_m / 10;
  img.metres_per_pixel = cell_m / ppc;
  const Eigen::Vector2d extent = t.Extent();
  const double margin_m = margin_cells * cell_m;
  img.width = static_cast<int>(std::lround((extent.x() + 2 * margin_m) / img.metres_per_pixel));
  img.height = static_cast<int>(std::lround((extent.y() + 2 * margin_m) / img.metres_per_pixel));
  if (static_cast<double>(img.width) * img.height > 4e8) return InvalidArgumentError("target image too large: use fewer pixels per cell");
  img.pixels.assign(static_cast<size_t>(img.width) * img.height, 255);
  // Target frame (x right, y up; for a checkerboard the first inner corner one square in) ->
  // pixel (x right, y down), pixel centres at integers.
  const Eigen::Vector2d lower_left_m = t.type == TargetType::kAprilGrid ? Eigen::Vector2d(0, 0) : Eigen::Vector2d(-t.col_spacing_m, -t.row_spacing_m);
  img.origin_px =
      Eigen::Vector2d((margin_m - lower_left_m.x()) / img.metres_per_pixel - 0.5, img.height - (margin_m - lower_left_m.y()) / img.metres_per_pixel - 0.5);
  // Fills target-frame rectangle [x0, x1] x [y0, y1] (metres) with `value`, on whole pixels.
  auto fill = [&](double x0, double y0, double x1, double y1, const uint8_t* src, int src_size) {
    const int px0 = static_cast<int>(std::lround(img.origin_px.x() + 0.5 + x0 / img.metres_per_pixel));
    const int px1 = static_cast<int>(std::lround(img.origin_px.x() + 0.5 + x1 / img.metres_per_pixel));
    const int py0 = static_cast<int>(std::lround(img.origin_px.y() + 0.5 - y1 / img.metres_per_pixel));
    const int py1 = static_cast<int>(std::lround(img.origin_px.y() + 0.5 - y0 / img.metres_per_pixel));
    for (int y = std::max(0, py0); y < std::min(img.height, py1); ++y) {
      for (int x = std::max(0, px0); x < std::min(img.width, px1); ++x) {
        uint8_t v = 0;
        if (src) {  // A square source image (the marker) stretched over the rectangle.
          const int sx = std::min(src_size - 1, (x - px0) * src_size / std::max(1, px1 - px0));
          const int sy = std::min(src_size - 1, (y - py0) * src_size / std::max(1, py1 - py0));
          v = src[sy * src_size + sx];
        }
        img.pixels[static_cast<size_t>(y) * img.width + x] = v;
      }
    }
  };
  OMNI_ASSIGN_OR_RETURN(const TargetLayout layout, LayOutTarget(t));
  const double tag = t.tag_size_m;
  for (const TargetLayout::Tag& g : layout.tags) fill(g.origin.x(), g.origin.y(), g.origin.x() + tag, g.origin.y() + tag, g.bits.data(), g.cells);
  for (const TargetRect& r : layout.squares) fill(r.x0, r.y0, r.x1, r.y1, nullptr, 0);
  return img;
}

}  // namespace omni::calibration
