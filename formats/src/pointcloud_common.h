#pragma once
// What the cloud readers and writers share (PLY, PCD, LAS: pointcloud_ply.cc, pointcloud_pcd.cc,
// pointcloud_las.cc): little-endian appends, scalar types and their loads, the fields a file
// declares, the builder that turns rows of fields into a PointCloud, a whitespace tokenizer.
// Internal to formats/.
#include <fmt/format.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <string_view>
#include <vector>

#include "omni/formats/pointcloud_io.h"

namespace omni::formats::cloud_internal {

template <typename T>
inline void Append(std::string* out, T v) {
  char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  out->append(b, sizeof(T));
}

inline bool EndsWith(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  for (size_t i = 0; i < suffix.size(); ++i) {
    if (std::tolower(static_cast<unsigned char>(s[s.size() - suffix.size() + i])) != suffix[i]) return false;
  }
  return true;
}

// A point's field as stored: its scalar type and size, and how many values it holds.
enum class Scalar { kI8, kU8, kI16, kU16, kI32, kU32, kI64, kU64, kF32, kF64 };

inline size_t ScalarSize(Scalar t) {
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

inline bool IsFloat(Scalar t) { return t == Scalar::kF32 || t == Scalar::kF64; }

// A value of type t at p (big_endian: bytes swapped first).
inline double Load(Scalar t, const char* p, bool big_endian = false) {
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
inline uint32_t LoadBits(const char* p) {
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
inline bool Reserved(const std::string& n) {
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
inline size_t Capacity(size_t available, size_t stride, size_t n) { return stride == 0 ? 0 : std::min(n, available / stride); }

}  // namespace omni::formats::cloud_internal
