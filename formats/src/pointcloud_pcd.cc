// PCD (PCL's format): ascii, binary and binary_compressed (LZF) read and written.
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
}  // namespace omni::formats
