#include "omni/formats/pointcloud_io.h"

#include <fmt/format.h>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <cstring>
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
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

struct Property {
  std::string name;
  std::string type;
  size_t size;
};

size_t PlyTypeSize(const std::string& t) {
  if (t == "char" || t == "uchar" || t == "int8" || t == "uint8") return 1;
  if (t == "short" || t == "ushort" || t == "int16" || t == "uint16") return 2;
  if (t == "int" || t == "uint" || t == "float" || t == "int32" || t == "uint32" || t == "float32") return 4;
  if (t == "double" || t == "float64") return 8;
  return 0;
}

double ReadAs(const std::string& t, const char* p) {
  auto get = [p](auto v) {
    std::memcpy(&v, p, sizeof(v));
    return static_cast<double>(v);
  };
  if (t == "char" || t == "int8") return get(int8_t{});
  if (t == "uchar" || t == "uint8") return get(uint8_t{});
  if (t == "short" || t == "int16") return get(int16_t{});
  if (t == "ushort" || t == "uint16") return get(uint16_t{});
  if (t == "int" || t == "int32") return get(int32_t{});
  if (t == "uint" || t == "uint32") return get(uint32_t{});
  if (t == "float" || t == "float32") return get(float{});
  return get(double{});
}

// Assigns one vertex's values (by property name) into the cloud.
void Assign(PointCloud* c, const std::vector<Property>& props, const std::vector<double>& v, bool has_color, bool has_normal,
            int scalar_index) {
  Eigen::Vector3f p, n;
  std::array<uint8_t, 3> rgb{};
  for (size_t i = 0; i < props.size(); ++i) {
    const std::string& name = props[i].name;
    if (name == "x") p.x() = static_cast<float>(v[i]);
    else if (name == "y") p.y() = static_cast<float>(v[i]);
    else if (name == "z") p.z() = static_cast<float>(v[i]);
    else if (name == "red") rgb[0] = static_cast<uint8_t>(v[i]);
    else if (name == "green") rgb[1] = static_cast<uint8_t>(v[i]);
    else if (name == "blue") rgb[2] = static_cast<uint8_t>(v[i]);
    else if (name == "nx") n.x() = static_cast<float>(v[i]);
    else if (name == "ny") n.y() = static_cast<float>(v[i]);
    else if (name == "nz") n.z() = static_cast<float>(v[i]);
  }
  c->points.push_back(p);
  if (has_color) c->colors.push_back(rgb);
  if (has_normal) c->normals.push_back(n);
  if (scalar_index >= 0) c->scalars.push_back(static_cast<float>(v[scalar_index]));
}

}  // namespace

Status WritePly(const std::string& path, const PointCloud& c, bool binary) {
  OMNI_RETURN_IF_ERROR(c.Validate());
  std::string s = fmt::format("ply\nformat {} 1.0\ncomment written by OmniKit\nelement vertex {}\n",
                              binary ? "binary_little_endian" : "ascii", c.size());
  s += "property float x\nproperty float y\nproperty float z\n";
  if (!c.colors.empty()) s += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (!c.normals.empty()) s += "property float nx\nproperty float ny\nproperty float nz\n";
  if (!c.scalars.empty()) s += "property float " + c.scalar_name + "\n";
  s += "end_header\n";
  for (size_t i = 0; i < c.size(); ++i) {
    if (binary) {
      for (int k = 0; k < 3; ++k) Append(&s, c.points[i][k]);
      if (!c.colors.empty()) for (int k = 0; k < 3; ++k) Append(&s, c.colors[i][k]);
      if (!c.normals.empty()) for (int k = 0; k < 3; ++k) Append(&s, c.normals[i][k]);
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

Result<PointCloud> ReadPly(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const std::string data, ReadFileToString(path));
  const size_t header_end = data.find("end_header\n");
  if (data.rfind("ply", 0) != 0 || header_end == std::string::npos) return ParseError(path + ": not a PLY file");
  std::istringstream header(data.substr(0, header_end));
  std::string line, format;
  size_t vertices = 0;
  bool in_vertex = false;
  std::vector<Property> props;
  std::vector<std::pair<std::string, size_t>> elements_before;  // Elements preceding "vertex" are not supported.
  while (std::getline(header, line)) {
    std::istringstream ls(line);
    std::string word;
    ls >> word;
    if (word == "format") {
      ls >> format;
    } else if (word == "element") {
      std::string name;
      size_t count;
      ls >> name >> count;
      in_vertex = name == "vertex";
      if (in_vertex) vertices = count;
      else if (vertices == 0) return UnimplementedError(path + ": element '" + name + "' before 'vertex'");
    } else if (word == "property" && in_vertex) {
      std::string type, name;
      ls >> type;
      if (type == "list") return UnimplementedError(path + ": list properties in 'vertex'");
      ls >> name;
      const size_t size = PlyTypeSize(type);
      if (size == 0) return ParseError(path + ": unknown property type '" + type + "'");
      props.push_back({name, type, size});
    }
  }
  auto has = [&](const char* n) {
    for (const auto& p : props) if (p.name == n) return true;
    return false;
  };
  if (!has("x") || !has("y") || !has("z")) return ParseError(path + ": vertex has no x, y, z");
  const bool color = has("red") && has("green") && has("blue");
  const bool normal = has("nx") && has("ny") && has("nz");
  int scalar = -1;
  PointCloud c;
  for (size_t i = 0; i < props.size(); ++i) {
    const std::string& n = props[i].name;
    if (n != "x" && n != "y" && n != "z" && n != "red" && n != "green" && n != "blue" && n != "nx" && n != "ny" &&
        n != "nz" && n != "alpha" && scalar < 0) {
      scalar = static_cast<int>(i);
      c.scalar_name = n;
    }
  }
  const char* body = data.data() + header_end + 11;
  const size_t body_size = data.size() - header_end - 11;
  std::vector<double> v(props.size());
  if (format == "binary_little_endian") {
    size_t stride = 0;
    for (const auto& p : props) stride += p.size;
    if (body_size < stride * vertices) {
      return DataLossError(fmt::format("{}: {} vertices need {} bytes, the file has {}", path, vertices, stride * vertices, body_size));
    }
    for (size_t k = 0; k < vertices; ++k) {
      const char* p = body + k * stride;
      for (size_t i = 0; i < props.size(); ++i) {
        v[i] = ReadAs(props[i].type, p);
        p += props[i].size;
      }
      Assign(&c, props, v, color, normal, scalar);
    }
  } else if (format == "ascii") {
    std::istringstream bs(std::string(body, body_size));
    for (size_t k = 0; k < vertices; ++k) {
      for (size_t i = 0; i < props.size(); ++i) {
        if (!(bs >> v[i])) return DataLossError(fmt::format("{}: vertex {} of {} is missing or malformed", path, k, vertices));
      }
      Assign(&c, props, v, color, normal, scalar);
    }
  } else {
    return UnimplementedError(path + ": PLY format '" + format + "' (ascii or binary_little_endian only)");
  }
  return c;
}

Status WritePcd(const std::string& path, const PointCloud& c, bool binary) {
  OMNI_RETURN_IF_ERROR(c.Validate());
  std::string fields = "x y z", sizes = "4 4 4", types = "F F F", counts = "1 1 1";
  if (!c.colors.empty()) {
    fields += " rgb"; sizes += " 4"; types += " F"; counts += " 1";
  }
  if (!c.normals.empty()) {
    fields += " normal_x normal_y normal_z"; sizes += " 4 4 4"; types += " F F F"; counts += " 1 1 1";
  }
  if (!c.scalars.empty()) {
    fields += " " + c.scalar_name; sizes += " 4"; types += " F"; counts += " 1";
  }
  std::string s = fmt::format("# .PCD v0.7 - written by OmniKit\nVERSION 0.7\nFIELDS {}\nSIZE {}\nTYPE {}\nCOUNT {}\nWIDTH {}\n"
                              "HEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {}\nDATA {}\n",
                              fields, sizes, types, counts, c.size(), c.size(), binary ? "binary" : "ascii");
  for (size_t i = 0; i < c.size(); ++i) {
    std::vector<float> v = {c.points[i].x(), c.points[i].y(), c.points[i].z()};
    if (!c.colors.empty()) {
      // PCL packs rgb as the bits of a float: 0x00RRGGBB.
      const uint32_t packed = (uint32_t{c.colors[i][0]} << 16) | (uint32_t{c.colors[i][1]} << 8) | c.colors[i][2];
      float f;
      std::memcpy(&f, &packed, 4);
      v.push_back(f);
    }
    if (!c.normals.empty()) v.insert(v.end(), {c.normals[i].x(), c.normals[i].y(), c.normals[i].z()});
    if (!c.scalars.empty()) v.push_back(c.scalars[i]);
    if (binary) {
      for (float f : v) Append(&s, f);
    } else {
      for (size_t k = 0; k < v.size(); ++k) {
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
  }
  return WriteFileAtomically(path, s);
}

Result<PointCloud> ReadPcd(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const std::string data, ReadFileToString(path));
  std::istringstream in(data);
  std::string line;
  std::vector<std::string> fields;
  std::vector<size_t> sizes;
  std::vector<char> types;
  size_t points = 0;
  std::string mode;
  size_t body = 0;
  while (std::getline(in, line)) {
    body += line.size() + 1;
    if (line.empty() || line[0] == '#') continue;
    std::istringstream ls(line);
    std::string key;
    ls >> key;
    if (key == "FIELDS") {
      std::string f;
      while (ls >> f) fields.push_back(f);
    } else if (key == "SIZE") {
      size_t s;
      while (ls >> s) sizes.push_back(s);
    } else if (key == "TYPE") {
      char t;
      while (ls >> t) types.push_back(t);
    } else if (key == "COUNT") {
      size_t n;
      while (ls >> n) {
        if (n != 1) return UnimplementedError(path + ": PCD fields with COUNT > 1");
      }
    } else if (key == "POINTS") {
      ls >> points;
    } else if (key == "DATA") {
      ls >> mode;
      break;
    }
  }
  if (fields.empty() || fields.size() != sizes.size() || fields.size() != types.size()) {
    return ParseError(path + ": FIELDS, SIZE and TYPE must list the same number of fields");
  }
  if (mode != "ascii" && mode != "binary") {
    return UnimplementedError(path + ": PCD DATA '" + mode + "' (ascii or binary only)");
  }
  std::vector<Property> props;
  for (size_t i = 0; i < fields.size(); ++i) {
    std::string type;
    if (types[i] == 'F') type = sizes[i] == 8 ? "double" : "float";
    else if (types[i] == 'U') type = sizes[i] == 1 ? "uchar" : sizes[i] == 2 ? "ushort" : "uint";
    else type = sizes[i] == 1 ? "char" : sizes[i] == 2 ? "short" : "int";
    std::string name = fields[i];
    if (name == "normal_x") name = "nx";
    if (name == "normal_y") name = "ny";
    if (name == "normal_z") name = "nz";
    props.push_back({name, type, sizes[i]});
  }
  PointCloud c;
  int rgb = -1, scalar = -1;
  bool normal = false;
  for (size_t i = 0; i < props.size(); ++i) {
    const std::string& n = props[i].name;
    if (n == "rgb" || n == "rgba") rgb = static_cast<int>(i);
    else if (n == "nx") normal = true;
    else if (n != "x" && n != "y" && n != "z" && n != "ny" && n != "nz" && n != "curvature" && scalar < 0) {
      scalar = static_cast<int>(i);
      c.scalar_name = n;
    }
  }
  std::vector<double> v(props.size());
  auto add = [&](const char* raw_rgb) {
    Assign(&c, props, v, false, normal, scalar);
    if (rgb >= 0) {
      uint32_t packed;
      if (raw_rgb) {
        std::memcpy(&packed, raw_rgb, 4);
      } else {
        packed = static_cast<uint32_t>(v[rgb]);
      }
      c.colors.push_back({static_cast<uint8_t>(packed >> 16), static_cast<uint8_t>(packed >> 8), static_cast<uint8_t>(packed)});
    }
  };
  if (mode == "binary") {
    size_t stride = 0;
    for (const auto& p : props) stride += p.size;
    if (data.size() - body < stride * points) {
      return DataLossError(fmt::format("{}: {} points need {} bytes, the file has {}", path, points, stride * points, data.size() - body));
    }
    for (size_t k = 0; k < points; ++k) {
      const char* p = data.data() + body + k * stride;
      const char* raw_rgb = nullptr;
      for (size_t i = 0; i < props.size(); ++i) {
        if (static_cast<int>(i) == rgb) raw_rgb = p;
        v[i] = ReadAs(props[i].type, p);
        p += props[i].size;
      }
      add(raw_rgb);
    }
  } else {
    for (size_t k = 0; k < points; ++k) {
      for (size_t i = 0; i < props.size(); ++i) {
        if (!(in >> v[i])) return DataLossError(fmt::format("{}: point {} of {} is missing or malformed", path, k, points));
      }
      add(nullptr);
    }
  }
  return c;
}

Result<PointCloud> ReadPointCloud(const std::string& path) {
  if (EndsWith(path, ".ply")) return ReadPly(path);
  if (EndsWith(path, ".pcd")) return ReadPcd(path);
  return InvalidArgumentError("'" + path + "': point clouds must end in .ply or .pcd");
}

Status WritePointCloud(const std::string& path, const PointCloud& cloud) {
  if (EndsWith(path, ".ply")) return WritePly(path, cloud);
  if (EndsWith(path, ".pcd")) return WritePcd(path, cloud);
  return InvalidArgumentError("'" + path + "': point clouds must end in .ply or .pcd");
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
      fb.insert("Z", Imf::Slice(Imf::FLOAT, reinterpret_cast<char*>(const_cast<float*>(d.depth.data())), sizeof(float),
                                sizeof(float) * d.width));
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
