// PLY: ascii and binary (little and big endian) read, binary and ascii written.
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

// Where the body starts: after the line "end_header" (LF or CRLF); npos without one.
size_t PlyBodyStart(std::string_view data) {
  for (size_t p = data.find("end_header"); p != std::string_view::npos; p = data.find("end_header", p + 1)) {
    if (p > 0 && data[p - 1] != '\n') continue;
    size_t q = p + 10;
    while (q < data.size() && (data[q] == ' ' || data[q] == '\r' || data[q] == '\t')) ++q;
    if (q < data.size() && data[q] == '\n') return q + 1;
    if (q == data.size()) return q;
  }
  return std::string_view::npos;
}

// The header's format and elements with their properties (errors name the line).
Status ParsePlyHeader(const std::string& name, std::string_view header_text, std::string* format, std::vector<PlyElement>* elements) {
  std::istringstream header{std::string(header_text)};
  std::string line;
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
      ls >> *format >> version;
    } else if (word == "element") {
      PlyElement e;
      if (!(ls >> e.name >> e.count)) return ParseError(where + ": 'element' needs a name and a count");
      elements->push_back(e);
    } else if (word == "property") {
      if (elements->empty()) return ParseError(where + ": 'property' before any 'element'");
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
      elements->back().props.push_back(f);
    } else if (word != "ply" && word != "comment" && word != "obj_info" && word != "end_header" && !word.empty()) {
      return ParseError(where + ": unknown PLY header line '" + line + "'");
    }
  }
  if (*format != "ascii" && *format != "binary_little_endian" && *format != "binary_big_endian") {
    return UnimplementedError(name + ": PLY format '" + *format + "' (ascii, binary_little_endian or binary_big_endian)");
  }
  return Status::Ok();
}

// An ascii body up to the end of the vertices (elements before them read past, a line each).
Status ReadPlyAscii(const std::string& name, std::string_view body, const std::vector<PlyElement>& elements, const PlyElement& vertex, PointBuilder* builder) {
  Tokens tokens(body);
  std::vector<double> v;
  for (const PlyElement& e : elements) {
    const bool is_vertex = &e == &vertex;
    if (is_vertex) builder->Reserve(Capacity(body.size(), 2 * e.props.size(), e.count));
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
      builder->Add([&](int i) { return v[i]; }, [&](int i) { return static_cast<uint32_t>(v[i]); });
    }
    if (is_vertex) break;  // Elements after the vertices are not needed.
  }
  return Status::Ok();
}

// A binary body (either byte order) up to the end of the vertices.
Status ReadPlyBinary(const std::string& name, std::string_view body, size_t body_start, bool big, const std::vector<PlyElement>& elements,
                     const PlyElement& vertex, PointBuilder* builder) {
  size_t pos = 0;
  std::vector<double> v;
  for (const PlyElement& e : elements) {
    const bool is_vertex = &e == &vertex;
    v.assign(e.props.size(), 0.0);
    size_t min_bytes = 0;
    for (const Field& f : e.props) min_bytes += f.is_list ? ScalarSize(f.list_count_type) : ScalarSize(f.type);
    if (min_bytes == 0 && e.count > 0) return ParseError(fmt::format("{}: element '{}' has no properties", name, e.name));
    if (is_vertex) builder->Reserve(Capacity(body.size() - pos, min_bytes, e.count));
    for (uint64_t k = 0; k < e.count; ++k) {
      if (!ReadBinaryElement(e, body, &pos, big, &v)) {
        return DataLossError(fmt::format("{}: {} {} of {} is cut off (the file ends at byte {})", name, e.name, k, e.count, body_start + body.size()));
      }
      if (is_vertex) {
        builder->Add([&](int i) { return v[i]; },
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
  return Status::Ok();
}

}  // namespace

Result<PointCloud> ParsePly(const std::string& name, std::string_view data, PointCloudFileInfo* info) {
  PointCloudFileInfo local;
  if (!info) info = &local;
  *info = PointCloudFileInfo{};
  info->format = "ply";
  if (data.substr(0, 3) != "ply") return ParseError(name + ": not a PLY file (no 'ply' magic)");
  const size_t body_start = PlyBodyStart(data);
  if (body_start == std::string_view::npos) return ParseError(name + ": PLY header without 'end_header'");
  std::string format;
  std::vector<PlyElement> elements;
  OMNI_RETURN_IF_ERROR(ParsePlyHeader(name, data.substr(0, body_start), &format, &elements));
  info->encoding = format;
  const auto vertex_it = std::find_if(elements.begin(), elements.end(), [](const PlyElement& e) { return e.name == "vertex"; });
  if (vertex_it == elements.end()) return ParseError(name + ": no 'vertex' element");
  PointCloud c;
  PointBuilder builder(vertex_it->props, &c, info);
  OMNI_RETURN_IF_ERROR(builder.Check(name));
  const std::string_view body = data.substr(body_start);
  if (format == "ascii") {
    OMNI_RETURN_IF_ERROR(ReadPlyAscii(name, body, elements, *vertex_it, &builder));
  } else {
    OMNI_RETURN_IF_ERROR(ReadPlyBinary(name, body, body_start, format == "binary_big_endian", elements, *vertex_it, &builder));
  }
  return c;
}

Result<PointCloud> ReadPly(const std::string& path, PointCloudFileInfo* info) {
  OMNI_ASSIGN_OR_RETURN(const std::string data, ReadFileToString(path));
  return ParsePly(path, data, info);
}
}  // namespace omni::formats
