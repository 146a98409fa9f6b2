#include "omni/formats/pointcloud_io.h"

#include <fmt/format.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "omni/core/file_util.h"

namespace omni::formats {

Status PointCloud::Validate() const {
  if (!colors.empty() && colors.size() != points.size()) return InvalidArgumentError("cloud: colors and points differ in count");
  if (!normals.empty() && normals.size() != points.size()) return InvalidArgumentError("cloud: normals and points differ in count");
  if (!scalars.empty() && scalars.size() != points.size()) return InvalidArgumentError("cloud: scalars and points differ in count");
  return Status::Ok();
}

namespace {

template <typename T>
void Append(std::string* out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  out->append(b, sizeof(T));
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  for (size_t i = 0; i < suffix.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(s[s.size() - suffix.size() + i])) != suffix[i]) return false;
  }
  return true;
}

// A point's field as stored: its scalar type and size, and how many values it holds.
enum class Scalar { kI8, kU8, kI16, kU16, kI32, kU32, kI64, kU64, kF32, kF64 };

size_t ScalarSize(Scalar t) {
  switch (t) {
    case Scalar::kI8:
    case Scalar::kU8:
      return 1;
    case Scalar::kI16:
    case Scalar::kU16:
      return 2;
    case Scalar::kI32:
    case Scalar::kU32:
    case Scalar::kF32:
      return 4;
    case Scalar::kI64:
    case Scalar::kU64:
    case Scalar::kF64:
      return 8;
  }
  return 0;
}

bool IsFloat(Scalar t) { return t == Scalar::kF32 || t == Scalar::kF64; }

// A value of type t at p (big_endian: bytes swapped first).
double Load(Scalar t, const char* p, bool big_endian = false) {
  char b[8];
  const size_t n = ScalarSize(t);
  std::memcpy(b, p, n);
  if (big_endian) std::reverse(b, b + n);
  auto get = [&b](auto v) {
    std::memcpy(&v, b, sizeof(v));
    return static_cast<double>(v);
  };
  switch (t) {
    case Scalar::kI8:
      return get(int8_t{});
    case Scalar::kU8:
      return get(uint8_t{});
    case Scalar::kI16:
      return get(int16_t{});
    case Scalar::kU16:
      return get(uint16_t{});
    case Scalar::kI32:
      return get(int32_t{});
    case Scalar::kU32:
      return get(uint32_t{});
    case Scalar::kI64:
      return get(int64_t{});
    case Scalar::kU64:
      return get(uint64_t{});
    case Scalar::kF32:
      return get(float{});
    case Scalar::kF64:
      return get(double{});
  }
  return 0;
}

// The 32 bits at p as stored (PCL's packed rgb / rgba).
uint32_t LoadBits(const char* p) {
  uint32_t v;
  std::memcpy(&v, p, 4);
  return v;
}

struct Field {
  std::string name;
  Scalar type = Scalar::kF32;
  size_t count = 1;      // Values per point (PCD COUNT).
  bool is_list = false;  // PLY list property: a count (list_count_type) then that many values.
  Scalar list_count_type = Scalar::kU8;
  size_t bytes() const { return ScalarSize(type) * count; }
};

// Names that mean an attribute (even where this file's field cannot serve it, e.g. a double
// "rgb"): never taken as the scalar, so that a cloud written back reads as the same cloud.
bool Reserved(const std::string& n) {
  for (const char* r : {"x",
                        "y",
                        "z",
                        "r",
                        "g",
                        "b",
                        "a",
                        "red",
                        "green",
                        "blue",
                        "alpha",
                        "diffuse_red",
                        "diffuse_green",
                        "diffuse_blue",
                        "diffuse_alpha",
                        "rgb",
                        "rgba",
                        "nx",
                        "ny",
                        "nz",
                        "normal_x",
                        "normal_y",
                        "normal_z",
                        "curvature"}) {
    if (n == r) return true;
  }
  return false;
}

// Which field serves which attribute; the one place where names map onto the cloud.
class PointBuilder {
 public:
  PointBuilder(const std::vector<Field>& fields, PointCloud* cloud, PointCloudFileInfo* info) : cloud_(cloud), info_(info) {
    for (int i = 0; i < static_cast<int>(fields.size()); ++i) {
      const Field& f = fields[i];
      info_->fields.push_back(f.name);
      if (f.is_list || f.count != 1) continue;
      const std::string& n = f.name;
      if (n == "x")
        xyz_[0] = i;
      else if (n == "y")
        xyz_[1] = i;
      else if (n == "z")
        xyz_[2] = i;
      else if (n == "red" || n == "r" || n == "diffuse_red")
        rgb_[0] = i;
      else if (n == "green" || n == "g" || n == "diffuse_green")
        rgb_[1] = i;
      else if (n == "blue" || n == "b" || n == "diffuse_blue")
        rgb_[2] = i;
      else if ((n == "rgb" || n == "rgba") && f.bytes() == 4)
        packed_ = i;
      else if (n == "nx" || n == "normal_x")
        normal_[0] = i;
      else if (n == "ny" || n == "normal_y")
        normal_[1] = i;
      else if (n == "nz" || n == "normal_z")
        normal_[2] = i;
      else if (scalar_ < 0 && !Reserved(n) && n.rfind('_', 0) != 0) {
        scalar_ = i;
        cloud_->scalar_name = n;
      }
    }
    has_rgb_ = rgb_[0] >= 0 && rgb_[1] >= 0 && rgb_[2] >= 0;
    has_normal_ = normal_[0] >= 0 && normal_[1] >= 0 && normal_[2] >= 0;
    if (has_rgb_) {
      const Scalar t = fields[rgb_[0]].type;
      color_scale_ = IsFloat(t) ? 255.0 : ScalarSize(t) == 2 ? 1.0 / 257.0 : 1.0;
    }
  }

  Status Check(const std::string& name) const {
    if (xyz_[0] < 0 || xyz_[1] < 0 || xyz_[2] < 0) {
      return ParseError(name + ": no x, y and z fields (fields: " + fmt::format("{}", fmt::join(info_->fields, " ")) + ")");
    }
    return Status::Ok();
  }

  void Reserve(size_t n) {
    cloud_->points.reserve(n);
    if (has_rgb_ || packed_ >= 0) cloud_->colors.reserve(n);
    if (has_normal_) cloud_->normals.reserve(n);
    if (scalar_ >= 0) cloud_->scalars.reserve(n);
  }

  // value(i): field i's value as a double; bits(i): its 32 raw bits (packed colour).
  template <typename Value, typename Bits>
  void Add(Value value, Bits bits) {
    const Eigen::Vector3f p(static_cast<float>(value(xyz_[0])), static_cast<float>(value(xyz_[1])), static_cast<float>(value(xyz_[2])));
    if (!p.allFinite()) {
      ++info_->dropped_invalid;
      return;
    }
    cloud_->points.push_back(p);
    if (has_rgb_) {
      std::array<uint8_t, 3> c;
      for (int k = 0; k < 3; ++k) c[k] = static_cast<uint8_t>(std::clamp(std::lround(value(rgb_[k]) * color_scale_), 0L, 255L));
      cloud_->colors.push_back(c);
    } else if (packed_ >= 0) {
      const uint32_t v = bits(packed_);  // 0xAARRGGBB.
      cloud_->colors.push_back({static_cast<uint8_t>(v >> 16), static_cast<uint8_t>(v >> 8), static_cast<uint8_t>(v)});
    }
    if (has_normal_) {
      cloud_->normals.emplace_back(static_cast<float>(value(normal_[0])), static_cast<float>(value(normal_[1])), static_cast<float>(value(normal_[2])));
    }
    if (scalar_ >= 0) cloud_->scalars.push_back(static_cast<float>(value(scalar_)));
  }

 private:
  PointCloud* cloud_;
  PointCloudFileInfo* info_;
  int xyz_[3] = {-1, -1, -1}, rgb_[3] = {-1, -1, -1}, normal_[3] = {-1, -1, -1};
  int packed_ = -1, scalar_ = -1;
  bool has_rgb_ = false, has_normal_ = false;
  double color_scale_ = 1.0;
};

// Whitespace-separated numbers of an ASCII body, with the position for errors.
class Tokens {
 public:
  explicit Tokens(std::string_view s) : s_(s) {}
  // The next token; empty at the end.
  std::string_view Next() {
    while (pos_ < s_.size() && std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
    const size_t b = pos_;
    while (pos_ < s_.size() && !std::isspace(static_cast<unsigned char>(s_[pos_]))) ++pos_;
    return s_.substr(b, pos_ - b);
  }
  // Skips to the start of the next line; false when there is none.
  bool NextLine() {
    if (pos_ >= s_.size()) return false;
    while (pos_ < s_.size() && s_[pos_] != '\n') ++pos_;
    if (pos_ < s_.size()) ++pos_;
    return true;
  }
  bool Number(double* v) {
    const std::string_view t = Next();
    if (t.empty()) return false;
    // strtod takes nan, inf and hex floats; the token is copied to be NUL-terminated.
    char buf[64];
    if (t.size() >= sizeof(buf)) return false;
    std::memcpy(buf, t.data(), t.size());
    buf[t.size()] = 0;
    char* end = nullptr;
    *v = std::strtod(buf, &end);
    last_was_integer_ = t.find_first_of(".eEnN") == std::string_view::npos;
    return end == buf + t.size();
  }
  // Whether the last number was written as an integer (an ASCII packed rgb: PCL prints the uint).
  bool last_was_integer() const { return last_was_integer_; }

 private:
  std::string_view s_;
  size_t pos_ = 0;
  bool last_was_integer_ = false;
};

// Bytes the body can hold of n records of `stride` (a bound for reserve, never the header's word).
size_t Capacity(size_t available, size_t stride, size_t n) { return stride == 0 ? 0 : std::min(n, available / stride); }

}  // namespace

// ---------------------------------------------------------------------------------------------- PLY

Status WritePly(const std::string& path, const PointCloud& c, bool binary) {
  OMNI_RETURN_IF_ERROR(c.Validate());
  std::string s = fmt::format("ply\nformat {} 1.0\ncomment written by OmniKit\nelement vertex {}\n", binary ? "binary_little_endian" : "ascii", c.size());
  s += "property float x\nproperty float y\nproperty float z\n";
  if (!c.colors.empty()) s += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (!c.normals.empty()) s += "property float nx\nproperty float ny\nproperty float nz\n";
  if (!c.scalars.empty()) s += "property float " + c.scalar_name + "\n";
  s += "end_header\n";
  for (size_t i = 0; i < c.size(); ++i) {
    if (binary) {
      for (int k = 0; k < 3; ++k) Append(&s, c.points[i][k]);
      if (!c.colors.empty())
        for (int k = 0; k < 3; ++k) Append(&s, c.colors[i][k]);
      if (!c.normals.empty())
        for (int k = 0; k < 3; ++k) Append(&s, c.normals[i][k]);
      if (!c.scalars.empty()) Append(&s, c.scalars[i]);
    } else {
      s += fmt::format("{:.9g} {:.9g} {:.9g}", c.points[i].x(), c.points[i].y(), c.points[i].z());
      if (!c.colors.empty()) s += fmt::format(" {} {} {}", c.colors[i][0], c.colors[i][1], c.colors[i][2]);
      if (!c.normals.empty()) s += fmt::format(" {:.9g} {:.9g} {:.9g}", c.normals[i].x(), c.normals[i].y(), c.normals[i].z());
      if (!c.scalars.empty()) s += fmt::format(" {:.9g}", c.scalars[i]);
      s += "\n";
    }
  }
  return WriteFileAtomically(path, s);
}

namespace {

Result<Scalar> PlyScalar(const std::string& t, const std::string& where) {
  if (t == "char" || t == "int8") return Scalar::kI8;
  if (t == "uchar" || t == "uint8") return Scalar::kU8;
  if (t == "short" || t == "int16") return Scalar::kI16;
  if (t == "ushort" || t == "uint16") return Scalar::kU16;
  if (t == "int" || t == "int32") return Scalar::kI32;
  if (t == "uint" || t == "uint32") return Scalar::kU32;
  if (t == "float" || t == "float32") return Scalar::kF32;
  if (t == "double" || t == "float64") return Scalar::kF64;
  return ParseError(where + ": unknown PLY property type '" + t + "'");
}

struct PlyElement {
  std::string name;
  uint64_t count = 0;
  std::vector<Field> props;
};

// Reads one element's properties at *pos (binary) into values (lists are read past; their slot is 0).
// False when the body ends first.
bool ReadBinaryElement(const PlyElement& e, std::string_view body, size_t* pos, bool big, std::vector<double>* values) {
  for (size_t i = 0; i < e.props.size(); ++i) {
    const Field& f = e.props[i];
    if (f.is_list) {
      const size_t cs = ScalarSize(f.list_count_type);
      if (*pos + cs > body.size()) return false;
      const double n = Load(f.list_count_type, body.data() + *pos, big);
      *pos += cs;
      if (!(n >= 0) || n > static_cast<double>(body.size())) return false;
      const size_t bytes = static_cast<size_t>(n) * ScalarSize(f.type);
      if (bytes > body.size() - *pos) return false;
      *pos += bytes;
      (*values)[i] = 0;
    } else {
      const size_t sz = ScalarSize(f.type);
      if (*pos + sz > body.size()) return false;
      (*values)[i] = Load(f.type, body.data() + *pos, big);
      *pos += sz;
    }
  }
  return true;
}

}  // namespace

Result<PointCloud> ParsePly(const std::string& name, std::string_view data, PointCloudFileInfo* info) {
  PointCloudFileInfo local;
  if (!info) info = &local;
  *info = PointCloudFileInfo{};
  info->format = "ply";
  if (data.substr(0, 3) != "ply") return ParseError(name + ": not a PLY file (no 'ply' magic)");
  // The header ends at the line "end_header" (LF or CRLF).
  size_t body_start = std::string_view::npos;
  for (size_t p = data.find("end_header"); p != std::string_view::npos; p = data.find("end_header", p + 1)) {
    if (p > 0 && data[p - 1] != '\n') continue;
    size_t q = p + 10;
    while (q < data.size() && (data[q] == ' ' || data[q] == '\r' || data[q] == '\t')) ++q;
    if (q < data.size() && data[q] == '\n') {
      body_start = q + 1;
      break;
    }
    if (q == data.size()) {
      body_start = q;
      break;
    }
  }
  if (body_start == std::string_view::npos) return ParseError(name + ": PLY header without 'end_header'");
  std::istringstream header{std::string(data.substr(0, body_start))};
  std::string line, format;
  std::vector<PlyElement> elements;
  int n = 0;
  while (std::getline(header, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const std::string where = fmt::format("{}:{}", name, n);
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "format") {
      std::string version;
      ls >> format >> version;
    } else if (word == "element") {
      PlyElement e;
      if (!(ls >> e.name >> e.count)) return ParseError(where + ": 'element' needs a name and a count");
      elements.push_back(e);
    } else if (word == "property") {
      if (elements.empty()) return ParseError(where + ": 'property' before any 'element'");
      Field f;
      std::string type;
      ls >> type;
      if (type == "list") {
        std::string count_type, item_type;
        ls >> count_type >> item_type >> f.name;
        OMNI_ASSIGN_OR_RETURN(f.list_count_type, PlyScalar(count_type, where));
        OMNI_ASSIGN_OR_RETURN(f.type, PlyScalar(item_type, where));
        f.is_list = true;
      } else {
        ls >> f.name;
        OMNI_ASSIGN_OR_RETURN(f.type, PlyScalar(type, where));
      }
      if (f.name.empty()) return ParseError(where + ": property without a name");
      elements.back().props.push_back(f);
    } else if (word != "ply" && word != "comment" && word != "obj_info" && word != "end_header" && !word.empty()) {
      return ParseError(where + ": unknown PLY header line '" + line + "'");
    }
  }
  if (format != "ascii" && format != "binary_little_endian" && format != "binary_big_endian") {
    return UnimplementedError(name + ": PLY format '" + format + "' (ascii, binary_little_endian or binary_big_endian)");
  }
  info->encoding = format;
  const auto vertex_it = std::find_if(elements.begin(), elements.end(), [](const PlyElement& e) { return e.name == "vertex"; });
  if (vertex_it == elements.end()) return ParseError(name + ": no 'vertex' element");
  const PlyElement& vertex = *vertex_it;
  PointCloud c;
  PointBuilder builder(vertex.props, &c, info);
  OMNI_RETURN_IF_ERROR(builder.Check(name));
  const std::string_view body = data.substr(body_start);
  std::vector<double> v;
  if (format == "ascii") {
    Tokens tokens(body);
    for (const PlyElement& e : elements) {
      const bool is_vertex = &e == &vertex;
      if (is_vertex) builder.Reserve(Capacity(body.size(), 2 * e.props.size(), e.count));
      v.assign(e.props.size(), 0.0);
      for (uint64_t k = 0; k < e.count; ++k) {
        if (!is_vertex) {  // One line per element (faces, edges): read past.
          if (!tokens.NextLine()) {
            return DataLossError(fmt::format("{}: element '{}' {} of {} is missing (the file ends before the vertices)", name, e.name, k, e.count));
          }
          continue;
        }
        for (size_t i = 0; i < e.props.size(); ++i) {
          const Field& f = e.props[i];
          double x = 0;
          if (!tokens.Number(&x)) return DataLossError(fmt::format("{}: vertex {} of {}: property '{}' is missing or malformed", name, k, e.count, f.name));
          if (f.is_list) {
            if (!(x >= 0) || x > static_cast<double>(body.size())) return DataLossError(fmt::format("{}: vertex {}: bad list length", name, k));
            for (size_t j = 0; j < static_cast<size_t>(x); ++j) {
              double ignored;
              if (!tokens.Number(&ignored)) return DataLossError(fmt::format("{}: vertex {}: list '{}' is cut off", name, k, f.name));
            }
            x = 0;
          }
          v[i] = x;
        }
        builder.Add([&](int i) { return v[i]; }, [&](int i) { return static_cast<uint32_t>(v[i]); });
      }
      if (is_vertex) break;  // Elements after the vertices are not needed.
    }
    return c;
  }
  const bool big = format == "binary_big_endian";
  size_t pos = 0;
  for (const PlyElement& e : elements) {
    const bool is_vertex = &e == &vertex;
    v.assign(e.props.size(), 0.0);
    size_t min_bytes = 0;
    for (const Field& f : e.props) min_bytes += f.is_list ? ScalarSize(f.list_count_type) : ScalarSize(f.type);
    if (min_bytes == 0 && e.count > 0) return ParseError(fmt::format("{}: element '{}' has no properties", name, e.name));
    if (is_vertex) builder.Reserve(Capacity(body.size() - pos, min_bytes, e.count));
    for (uint64_t k = 0; k < e.count; ++k) {
      if (!ReadBinaryElement(e, body, &pos, big, &v)) {
        return DataLossError(fmt::format("{}: {} {} of {} is cut off (the file ends at byte {})", name, e.name, k, e.count, body_start + body.size()));
      }
      if (is_vertex) {
        builder.Add([&](int i) { return v[i]; },
                    [&](int i) {
                      if (!IsFloat(e.props[i].type)) return static_cast<uint32_t>(v[i]);
                      const float f = static_cast<float>(v[i]);  // A packed float colour: its bits.
                      uint32_t bits;
                      std::memcpy(&bits, &f, 4);
                      return bits;
                    });
      }
    }
    if (is_vertex) break;
  }
  return c;
}

Result<PointCloud> ReadPly(const std::string& path, PointCloudFileInfo* info) {
  OMNI_ASSIGN_OR_RETURN(const std::string data, ReadFileToString(path));
  return ParsePly(path, data, info);
}

// ---------------------------------------------------------------------------------------------- PCD

const char* ToString(PcdData d) {
  switch (d) {
    case PcdData::kAscii:
      return "ascii";
    case PcdData::kBinary:
      return "binary";
    case PcdData::kBinaryCompressed:
      return "binary_compressed";
  }
  return "?";
}

Result<PcdData> PcdDataFromString(std::string_view name) {
  for (PcdData d : {PcdData::kAscii, PcdData::kBinary, PcdData::kBinaryCompressed}) {
    if (name == ToString(d)) return d;
  }
  return InvalidArgumentError("unknown PCD data '" + std::string(name) + "' (ascii, binary, binary_compressed)");
}

Status WritePcd(const std::string& path, const PointCloud& c, PcdData data) {
  OMNI_RETURN_IF_ERROR(c.Validate());
  std::string fields = "x y z", sizes = "4 4 4", types = "F F F", counts = "1 1 1";
  int columns = 3;
  if (!c.colors.empty()) {
    fields += " rgb";
    sizes += " 4";
    types += " U";
    counts += " 1";  // As PCL 1.13 writes it.
    ++columns;
  }
  if (!c.normals.empty()) {
    fields += " normal_x normal_y normal_z";
    sizes += " 4 4 4";
    types += " F F F";
    counts += " 1 1 1";
    columns += 3;
  }
  if (!c.scalars.empty()) {
    fields += " " + c.scalar_name;
    sizes += " 4";
    types += " F";
    counts += " 1";
    ++columns;
  }
  const auto& vp = c.viewpoint;
  std::string s = fmt::format(
      "# .PCD v0.7 - Point Cloud Data file format, written by OmniKit\nVERSION 0.7\nFIELDS {}\nSIZE {}\nTYPE {}\n"
      "COUNT {}\nWIDTH {}\nHEIGHT 1\nVIEWPOINT {} {} {} {} {} {} {}\nPOINTS {}\nDATA {}\n",
      fields, sizes, types, counts, c.size(), vp[0], vp[1], vp[2], vp[3], vp[4], vp[5], vp[6], c.size(), ToString(data));
  // One row of 4-byte values per point; the colour as PCL packs it: 0xAARRGGBB (alpha 255).
  auto row = [&](size_t i, float* v) {
    int k = 0;
    for (int d = 0; d < 3; ++d) v[k++] = c.points[i][d];
    if (!c.colors.empty()) {
      const uint32_t packed = 0xFF000000u | (uint32_t{c.colors[i][0]} << 16) | (uint32_t{c.colors[i][1]} << 8) | c.colors[i][2];
      std::memcpy(&v[k++], &packed, 4);
    }
    if (!c.normals.empty())
      for (int d = 0; d < 3; ++d) v[k++] = c.normals[i][d];
    if (!c.scalars.empty()) v[k++] = c.scalars[i];
  };
  float v[8];
  if (data == PcdData::kAscii) {
    for (size_t i = 0; i < c.size(); ++i) {
      row(i, v);
      for (int k = 0; k < columns; ++k) {
        if (!c.colors.empty() && k == 3) {
          uint32_t packed;
          std::memcpy(&packed, &v[k], 4);
          s += fmt::format(" {}", packed);  // ASCII PCD writes rgb as the packed integer.
        } else {
          s += fmt::format("{}{:.9g}", k ? " " : "", v[k]);
        }
      }
      s += "\n";
    }
  } else if (data == PcdData::kBinary) {
    s.reserve(s.size() + c.size() * columns * 4);
    for (size_t i = 0; i < c.size(); ++i) {
      row(i, v);
      s.append(reinterpret_cast<const char*>(v), columns * 4);
    }
  } else {
    // binary_compressed: the columns one after another (all x, all y, ...), LZF-compressed, after
    // two uint32: compressed size, uncompressed size.
    std::string raw(c.size() * columns * 4, '\0');
    for (size_t i = 0; i < c.size(); ++i) {
      row(i, v);
      for (int k = 0; k < columns; ++k) std::memcpy(&raw[(k * c.size() + i) * 4], &v[k], 4);
    }
    const std::string packed = LzfCompress(raw);
    Append(&s, static_cast<uint32_t>(packed.size()));
    Append(&s, static_cast<uint32_t>(raw.size()));
    s += packed;
  }
  return WriteFileAtomically(path, s);
}

namespace {

// A PCD header: its fields as declared and the layout of the data after it.
struct PcdHeader {
  std::vector<std::string> names;
  std::vector<size_t> sizes, counts;
  std::vector<char> types;
  uint64_t points = 0, width = 0, height = 1;
  bool have_points = false;
  std::string mode;  // DATA: ascii, binary or binary_compressed.
  std::array<double, 7> viewpoint = {0, 0, 0, 1, 0, 0, 0};
  size_t data_offset = 0;  // Where the data starts.
};

// The header lines up to DATA, each checked (errors name the file and line).
Result<PcdHeader> ParsePcdHeader(const std::string& name, std::string_view data) {
  PcdHeader hd;
  size_t pos = 0;
  int n = 0;
  while (pos < data.size() && hd.mode.empty()) {
    size_t eol = data.find('\n', pos);
    if (eol == std::string_view::npos) eol = data.size();
    std::string line(data.substr(pos, eol - pos));
    pos = std::min(data.size(), eol + 1);
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty() || line[0] == '#') continue;
    const std::string where = fmt::format("{}:{}", name, n);
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    auto numbers = [&](auto* out) -> Status {
      std::string w;
      while (ls >> w) {
        uint64_t x = 0;
        const auto [p, ec] = std::from_chars(w.data(), w.data() + w.size(), x);
        if (ec != std::errc() || p != w.data() + w.size() || x > (1u << 20)) return ParseError(where + ": " + key + " value '" + w + "'");
        out->push_back(static_cast<size_t>(x));
      }
      return Status::Ok();
    };
    auto one = [&](uint64_t* out) -> Status {
      std::string w;
      ls >> w;
      const auto [p, ec] = std::from_chars(w.data(), w.data() + w.size(), *out);
      if (w.empty() || ec != std::errc() || p != w.data() + w.size()) return ParseError(where + ": " + key + " value '" + w + "'");
      return Status::Ok();
    };
    if (key == "VERSION") {
    } else if (key == "FIELDS" || key == "COLUMNS") {
      std::string f;
      while (ls >> f) hd.names.push_back(f);
    } else if (key == "SIZE") {
      OMNI_RETURN_IF_ERROR(numbers(&hd.sizes));
    } else if (key == "TYPE") {
      std::string t;
      while (ls >> t) {
        if (t.size() != 1 || (t[0] != 'F' && t[0] != 'U' && t[0] != 'I')) return ParseError(where + ": TYPE '" + t + "' (F, U or I)");
        hd.types.push_back(t[0]);
      }
    } else if (key == "COUNT") {
      OMNI_RETURN_IF_ERROR(numbers(&hd.counts));
    } else if (key == "WIDTH") {
      OMNI_RETURN_IF_ERROR(one(&hd.width));
    } else if (key == "HEIGHT") {
      OMNI_RETURN_IF_ERROR(one(&hd.height));
    } else if (key == "POINTS") {
      OMNI_RETURN_IF_ERROR(one(&hd.points));
      hd.have_points = true;
    } else if (key == "VIEWPOINT") {
      for (double& x : hd.viewpoint) {
        if (!(ls >> x)) return ParseError(where + ": VIEWPOINT needs 7 numbers (tx ty tz qw qx qy qz)");
      }
    } else if (key == "DATA") {
      ls >> hd.mode;
      if (hd.mode.empty()) return ParseError(where + ": DATA without a type");
    } else {
      return ParseError(where + ": unknown PCD header line '" + line + "'");
    }
  }
  hd.data_offset = pos;
  if (hd.mode.empty()) return ParseError(name + ": not a PCD file (no DATA line)");
  if (hd.counts.empty()) hd.counts.assign(hd.names.size(), 1);
  if (hd.names.empty() || hd.names.size() != hd.sizes.size() || hd.names.size() != hd.types.size() || hd.names.size() != hd.counts.size()) {
    return ParseError(fmt::format("{}: FIELDS ({}), SIZE ({}), TYPE ({}) and COUNT ({}) must list the same number of fields", name, hd.names.size(),
                                  hd.sizes.size(), hd.types.size(), hd.counts.size()));
  }
  if (hd.width > (uint64_t{1} << 32) || hd.height > (uint64_t{1} << 32)) return ParseError(fmt::format("{}: WIDTH {} x HEIGHT {}", name, hd.width, hd.height));
  for (size_t i = 0; i < hd.names.size(); ++i) {
    if (hd.counts[i] == 0) return ParseError(name + ": field '" + hd.names[i] + "' has COUNT 0");
  }
  if (!hd.have_points) hd.points = hd.width * hd.height;
  if (hd.have_points && hd.width * hd.height != hd.points && hd.width != 0) {
    return ParseError(fmt::format("{}: WIDTH x HEIGHT ({} x {}) is not POINTS ({})", name, hd.width, hd.height, hd.points));
  }
  return hd;
}

// The header's fields as scalar types (TYPE and SIZE together), and a record's size.
Result<std::vector<Field>> PcdFields(const std::string& name, const PcdHeader& hd, size_t* stride) {
  std::vector<Field> fields;
  *stride = 0;
  for (size_t i = 0; i < hd.names.size(); ++i) {
    Field f;
    f.name = hd.names[i];
    f.count = hd.counts[i];
    const size_t sz = hd.sizes[i];
    const char t = hd.types[i];
    if (t == 'F' && (sz == 4 || sz == 8))
      f.type = sz == 4 ? Scalar::kF32 : Scalar::kF64;
    else if (t == 'U' && (sz == 1 || sz == 2 || sz == 4 || sz == 8))
      f.type = sz == 1 ? Scalar::kU8 : sz == 2 ? Scalar::kU16 : sz == 4 ? Scalar::kU32 : Scalar::kU64;
    else if (t == 'I' && (sz == 1 || sz == 2 || sz == 4 || sz == 8))
      f.type = sz == 1 ? Scalar::kI8 : sz == 2 ? Scalar::kI16 : sz == 4 ? Scalar::kI32 : Scalar::kI64;
    else
      return ParseError(fmt::format("{}: field '{}' has TYPE {} with SIZE {}", name, f.name, t, sz));
    fields.push_back(f);
    *stride += f.bytes();
  }
  return fields;
}

Status ReadPcdAscii(const std::string& name, std::string_view body, const std::vector<Field>& fields, uint64_t points, PointBuilder* builder) {
  builder->Reserve(Capacity(body.size(), 2 * fields.size(), points));
  Tokens tokens(body);
  std::vector<double> v(fields.size());
  std::vector<uint32_t> bits(fields.size());
  for (uint64_t k = 0; k < points; ++k) {
    for (size_t i = 0; i < fields.size(); ++i) {
      for (size_t j = 0; j < fields[i].count; ++j) {
        double x;
        if (!tokens.Number(&x)) return DataLossError(fmt::format("{}: point {} of {}: field '{}' is missing or malformed", name, k, points, fields[i].name));
        if (j > 0) continue;
        v[i] = x;
        // A packed colour: PCL prints rgb (F) as the packed integer; other writers print the float.
        if (fields[i].bytes() == 4 && tokens.last_was_integer() && x >= 0 && x <= 4294967295.0) {
          bits[i] = static_cast<uint32_t>(x);
        } else {
          const float f = static_cast<float>(x);
          std::memcpy(&bits[i], &f, 4);
        }
      }
    }
    builder->Add([&](int i) { return v[i]; }, [&](int i) { return bits[i]; });
  }
  return Status::Ok();
}

// binary (interleaved records) or binary_compressed (LZF, one column per field).
Status ReadPcdBinary(const std::string& name, std::string_view body, const std::string& mode, const std::vector<Field>& fields, size_t stride, uint64_t points,
                     PointBuilder* builder) {
  std::string decompressed;
  std::string_view raw = body;
  if (mode == "binary_compressed") {
    if (body.size() < 8) return DataLossError(name + ": binary_compressed data without its sizes");
    const uint32_t packed_size = LoadBits(body.data()), raw_size = LoadBits(body.data() + 4);
    if (packed_size > body.size() - 8)
      return DataLossError(fmt::format("{}: compressed data of {} bytes, the file holds {}", name, packed_size, body.size() - 8));
    if (raw_size != stride * points) return DataLossError(fmt::format("{}: uncompressed size {} is not {} points x {} bytes", name, raw_size, points, stride));
    Result<std::string> out = LzfDecompress(body.substr(8, packed_size), raw_size);
    if (!out.ok()) return out.status().WithContext(name);
    decompressed = std::move(*out);
    raw = decompressed;
  } else if (mode != "binary") {
    return UnimplementedError(name + ": PCD DATA '" + mode + "' (ascii, binary or binary_compressed)");
  }
  if (raw.size() / std::max<size_t>(stride, 1) < points) {
    return DataLossError(fmt::format("{}: {} points need {} bytes, the file has {}", name, points, stride * points, raw.size()));
  }
  builder->Reserve(points);
  // Where field i of point k starts: interleaved records (binary) or one column per field (compressed).
  std::vector<size_t> offset(fields.size());
  const bool columns = mode == "binary_compressed";
  for (size_t i = 0, o = 0; i < fields.size(); ++i) {
    offset[i] = o;
    o += columns ? fields[i].bytes() * points : fields[i].bytes();
  }
  const char* base = raw.data();
  for (uint64_t k = 0; k < points; ++k) {
    auto at = [&](int i) { return base + offset[i] + (columns ? k * fields[i].bytes() : k * stride); };
    builder->Add([&](int i) { return Load(fields[i].type, at(i)); }, [&](int i) { return LoadBits(at(i)); });
  }
  return Status::Ok();
}

}  // namespace

Result<PointCloud> ParsePcd(const std::string& name, std::string_view data, PointCloudFileInfo* info) {
  PointCloudFileInfo local;
  if (!info) info = &local;
  *info = PointCloudFileInfo{};
  info->format = "pcd";
  OMNI_ASSIGN_OR_RETURN(const PcdHeader hd, ParsePcdHeader(name, data));
  info->width = hd.width;
  info->height = hd.height;
  info->encoding = hd.mode;
  size_t stride = 0;
  OMNI_ASSIGN_OR_RETURN(const std::vector<Field> fields, PcdFields(name, hd, &stride));
  PointCloud c;
  c.viewpoint = hd.viewpoint;
  PointBuilder builder(fields, &c, info);
  OMNI_RETURN_IF_ERROR(builder.Check(name));
  const std::string_view body = data.substr(hd.data_offset);
  if (hd.mode == "ascii") {
    OMNI_RETURN_IF_ERROR(ReadPcdAscii(name, body, fields, hd.points, &builder));
  } else {
    OMNI_RETURN_IF_ERROR(ReadPcdBinary(name, body, hd.mode, fields, stride, hd.points, &builder));
  }
  return c;
}

Result<PointCloud> ReadPcd(const std::string& path, PointCloudFileInfo* info) {
  OMNI_ASSIGN_OR_RETURN(const std::string data, ReadFileToString(path));
  return ParsePcd(path, data, info);
}

// ---------------------------------------------------------------------------------------------- LZF

std::string LzfCompress(std::string_view in) {
  // liblzf's format: a control byte c < 32 starts a run of c + 1 literals; otherwise a back
  // reference of length (c >> 5) + 2 (7: plus the next byte) at distance ((c & 31) << 8 | next) + 1.
  constexpr size_t kMaxOffset = 1 << 13, kMaxLiteral = 32, kMaxMatch = 264;
  constexpr int kHashBits = 14;
  std::vector<int64_t> table(size_t{1} << kHashBits, -1);
  std::string out;
  out.reserve(in.size() / 2 + 16);
  const auto* p = reinterpret_cast<const uint8_t*>(in.data());
  const size_t n = in.size();
  size_t lit_start = 0, i = 0;
  auto flush = [&](size_t end) {
    while (lit_start < end) {
      const size_t len = std::min(kMaxLiteral, end - lit_start);
      out.push_back(static_cast<char>(len - 1));
      out.append(in.data() + lit_start, len);
      lit_start += len;
    }
  };
  auto hash = [&](size_t k) {
    const uint32_t v = (uint32_t{p[k]} << 16) | (uint32_t{p[k + 1]} << 8) | p[k + 2];
    return (v * 2654435761u) >> (32 - kHashBits);
  };
  while (i + 2 < n) {
    const uint32_t h = hash(i);
    const int64_t ref = table[h];
    table[h] = static_cast<int64_t>(i);
    if (ref >= 0 && i - ref <= kMaxOffset && p[ref] == p[i] && p[ref + 1] == p[i + 1] && p[ref + 2] == p[i + 2]) {
      const size_t max_len = std::min(kMaxMatch, n - i);
      size_t len = 3;
      while (len < max_len && p[ref + len] == p[i + len]) ++len;
      flush(i);
      const size_t off = i - ref - 1, l = len - 2;
      if (l < 7) {
        out.push_back(static_cast<char>((off >> 8) | (l << 5)));
      } else {
        out.push_back(static_cast<char>((off >> 8) | (7 << 5)));
        out.push_back(static_cast<char>(l - 7));
      }
      out.push_back(static_cast<char>(off & 0xff));
      for (size_t k = i + 1; k < i + len && k + 2 < n; ++k) table[hash(k)] = static_cast<int64_t>(k);
      i += len;
      lit_start = i;
    } else {
      ++i;
    }
  }
  flush(n);
  return out;
}

Result<std::string> LzfDecompress(std::string_view in, size_t size) {
  std::string out;
  out.resize(size);
  size_t ip = 0, op = 0;
  const auto* p = reinterpret_cast<const uint8_t*>(in.data());
  while (ip < in.size()) {
    const size_t ctrl = p[ip++];
    if (ctrl < 32) {
      const size_t len = ctrl + 1;
      if (ip + len > in.size()) return DataLossError("LZF: a literal run past the end of the input");
      if (op + len > size) return DataLossError("LZF: output longer than the stated size");
      std::memcpy(&out[op], in.data() + ip, len);
      ip += len;
      op += len;
    } else {
      size_t len = ctrl >> 5;
      if (len == 7) {
        if (ip >= in.size()) return DataLossError("LZF: a back reference cut off");
        len += p[ip++];
      }
      if (ip >= in.size()) return DataLossError("LZF: a back reference cut off");
      const size_t dist = ((ctrl & 0x1f) << 8) + p[ip++] + 1;
      len += 2;
      if (dist > op) return DataLossError("LZF: a back reference before the start of the output");
      if (op + len > size) return DataLossError("LZF: output longer than the stated size");
      for (size_t k = 0; k < len; ++k, ++op) out[op] = out[op - dist];  // Overlapping copies repeat.
    }
  }
  if (op != size) return DataLossError(fmt::format("LZF: {} bytes decompressed, {} expected", op, size));
  return out;
}

// ---------------------------------------------------------------------------------------------- LAS

namespace {

constexpr const char* kLazHelp =
    "LAZ (LASzip-compressed LAS) needs LASzip, which is not packaged here; convert it to LAS elsewhere "
    "(`las2las -i in.laz -o out.las` or `pdal translate in.laz out.las`)";

template <typename T>
T Get(std::string_view d, size_t at) {
  T v;
  std::memcpy(&v, d.data() + at, sizeof(T));
  return v;
}

// Per point data format: record size, where RGB starts (0: none).
struct LasFormat {
  size_t size, rgb;
};
constexpr LasFormat kLasFormats[] = {{20, 0}, {28, 0}, {26, 20}, {34, 28}, {57, 0}, {63, 28}, {30, 0}, {36, 30}, {38, 30}, {59, 0}, {67, 30}};

}  // namespace

Result<PointCloud> ParseLas(const std::string& name, std::string_view d, PointCloudFileInfo* info) {
  PointCloudFileInfo local;
  if (!info) info = &local;
  *info = PointCloudFileInfo{};
  info->format = "las";
  if (d.size() < 227 || d.substr(0, 4) != "LASF") return ParseError(name + ": not a LAS file (no 'LASF' signature or a short header)");
  const int major = Get<uint8_t>(d, 24), minor = Get<uint8_t>(d, 25);
  if (major != 1 || minor > 4) return UnimplementedError(fmt::format("{}: LAS version {}.{} (1.0 to 1.4 are read)", name, major, minor));
  const size_t header_size = Get<uint16_t>(d, 94);
  if (header_size < 227 || header_size > d.size()) return ParseError(fmt::format("{}: header size {} (227 or more, within the file)", name, header_size));
  const size_t data_offset = Get<uint32_t>(d, 96);
  const uint32_t vlrs = Get<uint32_t>(d, 100);
  const uint8_t format_byte = Get<uint8_t>(d, 104);
  const size_t record = Get<uint16_t>(d, 105);
  uint64_t count = Get<uint32_t>(d, 107);
  if (minor >= 4 && d.size() >= 255 && header_size >= 255) {
    const uint64_t count14 = Get<uint64_t>(d, 247);
    if (count14 != 0) count = count14;
  }
  // LASzip marks compressed points with the top bits of the format, and leaves a VLR.
  if (format_byte & 0xC0) return UnimplementedError(name + ": " + kLazHelp);
  for (size_t at = header_size, k = 0; k < vlrs && at + 54 <= d.size() && at + 54 <= data_offset; ++k) {
    const std::string user(d.substr(at + 2, 16).data(), strnlen(d.data() + at + 2, 16));
    if (user == "laszip encoded") return UnimplementedError(name + ": " + kLazHelp);
    at += 54 + Get<uint16_t>(d, at + 20);
  }
  const int format = format_byte & 0x3F;
  if (format > 10) return UnimplementedError(fmt::format("{}: LAS point data format {} (0 to 10 are read)", name, format));
  const LasFormat f = kLasFormats[format];
  info->encoding = fmt::format("{}.{} format {}", major, minor, format);
  info->fields = {"x", "y", "z", "intensity"};
  if (f.rgb) info->fields.insert(info->fields.end(), {"red", "green", "blue"});
  if (record < f.size) return ParseError(fmt::format("{}: point record length {} is shorter than format {}'s {} bytes", name, record, format, f.size));
  if (data_offset < header_size || data_offset > d.size()) {
    return ParseError(fmt::format("{}: offset to point data {} outside the file ({} bytes)", name, data_offset, d.size()));
  }
  const size_t room = (d.size() - data_offset) / record;
  if (count > room) {
    return DataLossError(
        fmt::format("{}: the header says {} points, the file holds {} ({} bytes of {}-byte records)", name, count, room, d.size() - data_offset, record));
  }
  double scale[3], offset[3];
  for (int k = 0; k < 3; ++k) {
    scale[k] = Get<double>(d, 131 + 8 * k);
    offset[k] = Get<double>(d, 155 + 8 * k);
    if (!(scale[k] != 0) || !std::isfinite(scale[k]) || !std::isfinite(offset[k])) {
      return ParseError(fmt::format("{}: scale {} / offset {} of axis {} are not usable", name, scale[k], offset[k], "xyz"[k]));
    }
  }
  PointCloud c;
  c.scalar_name = "intensity";
  double largest = 0;
  c.points.reserve(count);
  c.scalars.reserve(count);
  std::vector<std::array<uint16_t, 3>> rgb16;
  if (f.rgb) rgb16.reserve(count);
  uint16_t max_channel = 0;
  for (uint64_t i = 0; i < count; ++i) {
    const size_t at = data_offset + i * record;
    Eigen::Vector3d p;
    for (int k = 0; k < 3; ++k) p[k] = Get<int32_t>(d, at + 4 * k) * scale[k] + offset[k];
    if (!p.cast<float>().allFinite()) {  // A scale or offset beyond float's range: as the other readers' NaN points.
      ++info->dropped_invalid;
      continue;
    }
    largest = std::max(largest, p.cwiseAbs().maxCoeff());
    c.points.push_back(p.cast<float>());
    c.scalars.push_back(Get<uint16_t>(d, at + 12));
    if (f.rgb) {
      std::array<uint16_t, 3> v;
      for (int k = 0; k < 3; ++k) {
        v[k] = Get<uint16_t>(d, at + f.rgb + 2 * k);
        max_channel = std::max(max_channel, v[k]);
      }
      rgb16.push_back(v);
    }
  }
  // Clouds are float (as PCL's): survey coordinates (UTM, say) lose their millimetres.
  const double spacing = largest * std::numeric_limits<float>::epsilon();
  if (spacing > 1e-3) {
    info->warnings.push_back(
        fmt::format("{}: coordinates up to {:.1f} m are kept as float to {:.3g} m; move the cloud into a local "
                    "frame first (e.g. pdal translate with a transformation filter)",
                    name, largest, spacing));
  }
  // The spec asks for 16-bit colour; many writers store 8-bit values. Scaled only if any exceeds 8 bits.
  const int shift = max_channel > 255 ? 8 : 0;
  for (const auto& v : rgb16)
    c.colors.push_back({static_cast<uint8_t>(v[0] >> shift), static_cast<uint8_t>(v[1] >> shift), static_cast<uint8_t>(v[2] >> shift)});
  return c;
}

Result<PointCloud> ReadLas(const std::string& path, PointCloudFileInfo* info) {
  if (EndsWith(path, ".laz")) return UnimplementedError(path + ": " + kLazHelp);
  OMNI_ASSIGN_OR_RETURN(const std::string data, ReadFileToString(path));
  return ParseLas(path, data, info);
}

Status WriteLas(const std::string& path, const PointCloud& c) {
  OMNI_RETURN_IF_ERROR(c.Validate());
  if (c.size() > std::numeric_limits<uint32_t>::max()) return InvalidArgumentError(path + ": more points than LAS 1.2 holds");
  const bool rgb = !c.colors.empty();
  const uint8_t format = rgb ? 2 : 0;
  const uint16_t record = rgb ? 26 : 20;
  constexpr double kScale = 1e-4;  // 0.1 mm.
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(0), hi = Eigen::Vector3d::Constant(0);
  if (c.size()) {
    lo = hi = c.points[0].cast<double>();
    for (const auto& p : c.points) {
      lo = lo.cwiseMin(p.cast<double>());
      hi = hi.cwiseMax(p.cast<double>());
    }
  }
  const Eigen::Vector3d offset = lo.array().floor();
  if (((hi - offset) / kScale).maxCoeff() > 2.1e9) return InvalidArgumentError(path + ": the cloud spans more than LAS's int32 at 0.1 mm");
  std::string s(227, '\0');
  std::memcpy(&s[0], "LASF", 4);
  s[24] = 1;
  s[25] = 2;
  std::memcpy(&s[26], "OmniKit", 7);
  std::memcpy(&s[58], "OmniKit omni", 12);
  auto put = [&s](size_t at, auto v) { std::memcpy(&s[at], &v, sizeof(v)); };
  put(94, uint16_t{227});
  put(96, uint32_t{227});
  put(100, uint32_t{0});
  put(104, format);
  put(105, record);
  put(107, static_cast<uint32_t>(c.size()));
  put(111, static_cast<uint32_t>(c.size()));  // Every point is its pulse's first (and only) return.
  for (int k = 0; k < 3; ++k) {
    put(131 + 8 * k, kScale);
    put(155 + 8 * k, offset[k]);
    put(179 + 16 * k, hi[k]);
    put(187 + 16 * k, lo[k]);
  }
  s.reserve(s.size() + c.size() * record);
  for (size_t i = 0; i < c.size(); ++i) {
    char r[26] = {};
    for (int k = 0; k < 3; ++k) {
      const int32_t v = static_cast<int32_t>(std::llround((c.points[i][k] - offset[k]) / kScale));
      std::memcpy(r + 4 * k, &v, 4);
    }
    r[14] = 0x09;  // Return 1 of 1.
    if (rgb) {
      for (int k = 0; k < 3; ++k) {
        const uint16_t v = static_cast<uint16_t>(c.colors[i][k] * 257);  // 8 to 16 bits, as the spec asks.
        std::memcpy(r + 20 + 2 * k, &v, 2);
      }
    }
    s.append(r, record);
  }
  return WriteFileAtomically(path, s);
}

// ---------------------------------------------------------------------------------------------- any

Result<PointCloud> ReadPointCloud(const std::string& path, PointCloudFileInfo* info) {
  if (EndsWith(path, ".ply")) return ReadPly(path, info);
  if (EndsWith(path, ".pcd")) return ReadPcd(path, info);
  if (EndsWith(path, ".las") || EndsWith(path, ".laz")) return ReadLas(path, info);
  return InvalidArgumentError("'" + path + "': point clouds must end in .ply, .pcd or .las");
}

Status WritePointCloud(const std::string& path, const PointCloud& cloud, const PointCloudWriteOptions& o) {
  if (EndsWith(path, ".ply")) return WritePly(path, cloud, o.binary);
  if (EndsWith(path, ".pcd")) {
    return WritePcd(path, cloud, !o.binary ? PcdData::kAscii : o.pcd_compressed ? PcdData::kBinaryCompressed : PcdData::kBinary);
  }
  if (EndsWith(path, ".las")) return WriteLas(path, cloud);
  if (EndsWith(path, ".laz")) return UnimplementedError(path + ": writing LAZ needs LASzip, which is not packaged here; write .las");
  return InvalidArgumentError("'" + path + "': point clouds must end in .ply, .pcd or .las");
}

Status WriteDepthExr(const std::string& path, const DepthImage& d) {
  if (d.width <= 0 || d.height <= 0 || d.depth.size() != static_cast<size_t>(d.width) * d.height) {
    return InvalidArgumentError(fmt::format("depth image {}x{} with {} values", d.width, d.height, d.depth.size()));
  }
  return ReplaceFileAtomically(path, [&](const std::string& tmp) -> Status {
    try {
      Imf::Header header(d.width, d.height);
      header.compression() = Imf::ZIP_COMPRESSION;
      header.channels().insert("Z", Imf::Channel(Imf::FLOAT));
      Imf::OutputFile file(tmp.c_str(), header);
      Imf::FrameBuffer fb;
      fb.insert("Z", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(const_cast<float*>(d.depth.data())), sizeof(float), sizeof(float) * d.width));
      file.setFrameBuffer(fb);
      file.writePixels(d.height);
    } catch (const std::exception& e) {
      return IoError("cannot write '" + path + "': " + e.what());
    }
    return Status::Ok();
  });
}

Result<DepthImage> ReadDepthExr(const std::string& path) {
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    DepthImage d;
    d.width = dw.max.x - dw.min.x + 1;
    d.height = dw.max.y - dw.min.y + 1;
    std::string channel;
    for (const char* name : {"Z", "Y", "R"}) {
      if (file.header().channels().findChannel(name)) {
        channel = name;
        break;
      }
    }
    if (channel.empty()) return ParseError(path + ": no Z, Y or R channel");
    d.depth.assign(static_cast<size_t>(d.width) * d.height, 0.0f);
    Imf::FrameBuffer fb;
    char* base = reinterpret_cast<char*>(d.depth.data()) -
                 (static_cast<ptrdiff_t>(dw.min.x) + static_cast<ptrdiff_t>(dw.min.y) * d.width) * static_cast<ptrdiff_t>(sizeof(float));
    fb.insert(channel.c_str(), Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * d.width));
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
    return d;
  } catch (const std::exception& e) {
    return ParseError("cannot read '" + path + "' as OpenEXR: " + e.what());
  }
}

}  // namespace omni::formats
