// LAS 1.0-1.4 read (point formats 0-10), LAS 1.2 written.
#include "omni/formats/pointcloud_io.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "omni/core/file_util.h"
#include "pointcloud_common.h"

namespace omni::formats {

using namespace cloud_internal;  // NOLINT: the readers' shared helpers.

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

}  // namespace omni::formats
