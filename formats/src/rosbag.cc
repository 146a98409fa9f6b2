#include "omni/formats/rosbag.h"

#include <bzlib.h>
#include <fmt/format.h>

#include <algorithm>
#include <cstring>
#include <fstream>
#include <nlohmann/json.hpp>

#include "omni/core/time.h"
#include "omni/formats/compression.h"
#include "omni/formats/ros2_messages.h"

namespace omni::formats {
namespace {

constexpr std::string_view kMagic = "#ROSBAG V2.0\n";
enum Op : uint8_t { kMessageData = 0x02, kBagHeader = 0x03, kIndexData = 0x04, kChunk = 0x05, kChunkInfo = 0x06, kConnection = 0x07 };

template <typename T>
T Get(std::string_view d, size_t at) {
  T v;
  std::memcpy(&v, d.data() + at, sizeof(T));
  return v;
}

int64_t RosTimeNs(uint64_t packed) {  // sec (low 32 bits), nsec (high 32 bits).
  return static_cast<int64_t>(packed & 0xffffffffu) * kNsPerSecond + static_cast<int64_t>(packed >> 32);
}

// A record: its header fields ("name=value", each with a uint32 length) and its data.
struct Record {
  std::map<std::string, std::string_view, std::less<>> fields;
  std::string_view data;
  uint64_t offset = 0, size = 0;
  uint8_t op() const {
    auto it = fields.find("op");
    return it == fields.end() || it->second.size() != 1 ? 0 : static_cast<uint8_t>(it->second[0]);
  }
  template <typename T>
  Result<T> Field(std::string_view name) const {
    auto it = fields.find(name);
    if (it == fields.end() || it->second.size() != sizeof(T)) {
      return ParseError(fmt::format("record at byte {}: field '{}' missing or not {} bytes", offset, name, sizeof(T)));
    }
    return Get<T>(it->second, 0);
  }
  std::string Text(std::string_view name) const {
    auto it = fields.find(name);
    return it == fields.end() ? std::string() : std::string(it->second);
  }
};

Result<std::map<std::string, std::string_view, std::less<>>> ParseFields(std::string_view h, uint64_t offset) {
  std::map<std::string, std::string_view, std::less<>> out;
  size_t p = 0;
  while (p < h.size()) {
    if (h.size() - p < 4) return ParseError(fmt::format("record at byte {}: header field length cut off", offset));
    const uint32_t len = Get<uint32_t>(h, p);
    p += 4;
    if (len > h.size() - p) return ParseError(fmt::format("record at byte {}: header field of {} bytes past its header", offset, len));
    const std::string_view f = h.substr(p, len);
    p += len;
    const size_t eq = f.find('=');
    if (eq == std::string_view::npos) return ParseError(fmt::format("record at byte {}: header field without '='", offset));
    out.emplace(std::string(f.substr(0, eq)), f.substr(eq + 1));
  }
  return out;
}

// The record at `at` of `d`; kOutOfRange when it runs past the end (a cut-off tail).
Result<Record> ReadRecord(std::string_view d, uint64_t at, uint64_t base) {
  Record r;
  r.offset = base + at;
  if (d.size() - at < 4) return OutOfRangeError("record header length cut off");
  const uint32_t hlen = Get<uint32_t>(d, at);
  if (hlen > d.size() - at - 4) return OutOfRangeError("record header cut off");
  OMNI_ASSIGN_OR_RETURN(r.fields, ParseFields(d.substr(at + 4, hlen), r.offset));
  const uint64_t dpos = at + 4 + hlen;
  if (d.size() - dpos < 4) return OutOfRangeError("record data length cut off");
  const uint32_t dlen = Get<uint32_t>(d, dpos);
  if (dlen > d.size() - dpos - 4) return OutOfRangeError("record data cut off");
  r.data = d.substr(dpos + 4, dlen);
  r.size = 8 + uint64_t{hlen} + dlen;
  return r;
}

// A chunk's records: "none" and "lz4" (LZ4 frames, as roslz4 writes them) through the MCAP chunks'
// Decompress; "bz2" through libbz2.
Result<std::string> DecompressChunk(const std::string& compression, std::string_view in, uint32_t size, uint64_t offset) {
  const std::string where = fmt::format("chunk at byte {}", offset);
  if (compression == "none" || compression == "lz4") {
    Result<std::string> out = Decompress(compression == "none" ? Compression::kNone : Compression::kLz4, in, size);
    if (!out.ok()) return out.status().WithContext(where);
    return out;
  }
  if (compression == "bz2") {
    std::string out(size, '\0');
    unsigned int n = size;
    const int rc = BZ2_bzBuffToBuffDecompress(out.data(), &n, const_cast<char*>(in.data()), static_cast<unsigned int>(in.size()), 0, 0);
    if (rc != BZ_OK || n != size) return DataLossError(fmt::format("{}: bz2 data does not decompress (code {})", where, rc));
    return out;
  }
  return UnimplementedError(fmt::format("{}: compression '{}' (none, bz2 or lz4)", where, compression));
}

Result<BagConnection> ParseConnection(const Record& r) {
  BagConnection c;
  OMNI_ASSIGN_OR_RETURN(c.id, r.Field<uint32_t>("conn"));
  c.topic = r.Text("topic");
  OMNI_ASSIGN_OR_RETURN(auto h, ParseFields(r.data, r.offset));
  auto text = [&h](const char* k) {
    auto it = h.find(k);
    return it == h.end() ? std::string() : std::string(it->second);
  };
  c.type = text("type");
  c.md5sum = text("md5sum");
  c.message_definition = text("message_definition");
  c.callerid = text("callerid");
  if (c.topic.empty()) c.topic = text("topic");
  return c;
}

}  // namespace

uint64_t BagInfo::messages() const {
  uint64_t n = 0;
  for (const auto& [id, c] : message_counts) n += c;
  return n;
}

void BagInfo::AddSpan(uint32_t id, int64_t first, int64_t last) {
  auto [it, fresh] = time_spans.emplace(id, std::make_pair(first, last));
  if (!fresh) it->second = {std::min(it->second.first, first), std::max(it->second.second, last)};
}

std::vector<const BagConnection*> BagInfo::ConnectionsOf(const std::string& topic) const {
  std::vector<const BagConnection*> out;
  for (const auto& c : connections) {
    if (c.topic == topic) out.push_back(&c);
  }
  return out;
}

std::string BagInfo::Summary() const {
  std::string s = fmt::format("path:        {}\nformat:      {}{}\n", path, format, indexed ? "" : " -- no index: read by scanning");
  const double duration = messages() ? NsToSeconds(end_ns - start_ns) : 0.0;
  s += fmt::format("duration:    {:.3f} s\nstart:       {}\nend:         {}\nsize:        {:.1f} MB\nmessages:    {}\n", duration,
                   FormatNsAsSeconds(start_ns), FormatNsAsSeconds(end_ns), file_size / 1e6, messages());
  s += fmt::format("chunks:      {}", chunks);
  for (const auto& [c, n] : chunk_compression) s += fmt::format(" [{} {}]", n, c);
  s += "\n";
  struct Topic {
    std::string type;
    uint64_t count = 0;
    int64_t first = std::numeric_limits<int64_t>::max(), last = std::numeric_limits<int64_t>::min();
  };
  std::map<std::string, Topic> topics;
  for (const auto& c : connections) {
    Topic& t = topics[c.topic];
    t.type = c.type;
    auto it = message_counts.find(c.id);
    t.count += it == message_counts.end() ? 0 : it->second;
    auto span = time_spans.find(c.id);
    if (span != time_spans.end()) {
      t.first = std::min(t.first, span->second.first);
      t.last = std::max(t.last, span->second.second);
    }
  }
  s += "topics:\n";
  for (const auto& [name, t] : topics) {
    // The topic's own rate where its first and last times are known, else over the bag.
    const double span_s = t.last > t.first ? NsToSeconds(t.last - t.first) : duration;
    s += fmt::format("  {:<40} {:>8} msgs{:>10}  : {}\n", name, t.count,
                     span_s > 0 && t.count > 1 ? fmt::format("{:.1f} Hz", (t.count - 1) / span_s) : "", t.type);
  }
  if (bytes_lost) s += fmt::format("lost:        {} bytes at the end (cut off mid-record)\n", bytes_lost);
  for (const auto& w : warnings) s += "warning:     " + w + "\n";
  return s;
}

std::string BagInfo::ToJson() const {
  nlohmann::ordered_json j;
  j["path"] = path;
  j["format"] = format;
  j["indexed"] = indexed;
  j["start_ns"] = start_ns;
  j["end_ns"] = end_ns;
  j["messages"] = messages();
  j["chunks"] = chunks;
  j["chunk_compression"] = chunk_compression;
  j["bytes_lost"] = bytes_lost;
  j["topics"] = nlohmann::ordered_json::array();
  for (const auto& c : connections) {
    auto it = message_counts.find(c.id);
    j["topics"].push_back({{"topic", c.topic}, {"type", c.type}, {"count", it == message_counts.end() ? 0 : it->second}});
  }
  j["warnings"] = warnings;
  return j.dump(2) + "\n";
}

bool IsRos1Bag(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  char b[13] = {};
  f.read(b, 13);
  return f.gcount() == 13 && std::string_view(b, 13) == kMagic;
}

Ros1BagReader::~Ros1BagReader() = default;

Result<std::unique_ptr<Ros1BagReader>> Ros1BagReader::Open(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return IoError("cannot open '" + path + "'");
  std::string data((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  if (f.bad()) return IoError("cannot read '" + path + "'");
  return FromBytes(path, std::move(data));
}

Result<std::unique_ptr<Ros1BagReader>> Ros1BagReader::FromBytes(const std::string& path, std::string data) {
  std::unique_ptr<Ros1BagReader> r(new Ros1BagReader());
  r->path_ = path;
  r->data_ = std::move(data);
  const std::string_view d = r->data_;
  BagInfo& info = r->info_;
  info.path = path;
  info.file_size = d.size();
  if (d.substr(0, kMagic.size()) != kMagic) {
    if (d.substr(0, 9) == "#ROSBAG V") {
      return UnimplementedError(path + ": ROS bag version '" + std::string(d.substr(9, 3)) + "' (2.0 is read; `rosbag fix` converts 1.2)");
    }
    return ParseError(path + ": not a ROS 1 bag (no '#ROSBAG V2.0' line)");
  }
  Result<Record> header = ReadRecord(d, kMagic.size(), 0);
  if (!header.ok() || header->op() != kBagHeader) return ParseError(path + ": no bag header record after the magic line");
  r->first_record_ = kMagic.size() + header->size;
  Result<uint64_t> index_pos = header->Field<uint64_t>("index_pos");
  Result<uint32_t> conn_count = header->Field<uint32_t>("conn_count");
  Result<uint32_t> chunk_count = header->Field<uint32_t>("chunk_count");
  if (!index_pos.ok() || !conn_count.ok() || !chunk_count.ok()) return ParseError(path + ": bag header without index_pos, conn_count, chunk_count");
  // The index: connection records then chunk infos, from index_pos to the end.
  bool indexed = *index_pos >= r->first_record_ && *index_pos < d.size() && *chunk_count > 0;
  if (indexed) {
    std::map<uint32_t, BagConnection> conns;
    int64_t start = std::numeric_limits<int64_t>::max(), end = std::numeric_limits<int64_t>::min();
    uint64_t chunk_infos = 0;
    for (uint64_t at = *index_pos; at < d.size() && indexed;) {
      Result<Record> rec = ReadRecord(d, at, 0);
      if (!rec.ok()) {
        indexed = false;
        break;
      }
      if (rec->op() == kConnection) {
        Result<BagConnection> c = ParseConnection(*rec);
        if (!c.ok()) return c.status().WithContext(path);
        conns[c->id] = *c;
      } else if (rec->op() == kChunkInfo) {
        ++chunk_infos;
        Result<uint64_t> st = rec->Field<uint64_t>("start_time"), et = rec->Field<uint64_t>("end_time");
        Result<uint32_t> n = rec->Field<uint32_t>("count");
        if (!st.ok() || !et.ok() || !n.ok() || rec->data.size() < 8ull * *n) return ParseError(fmt::format("{}: chunk info at byte {} is damaged", path, at));
        start = std::min(start, RosTimeNs(*st));
        end = std::max(end, RosTimeNs(*et));
        for (uint32_t k = 0; k < *n; ++k) info.message_counts[Get<uint32_t>(rec->data, 8 * k)] += Get<uint32_t>(rec->data, 8 * k + 4);
      }
      at += rec->size;
    }
    if (indexed && chunk_infos == *chunk_count && conns.size() == *conn_count) {
      for (auto& [id, c] : conns) info.connections.push_back(c);
      info.chunks = chunk_infos;
      info.start_ns = start == std::numeric_limits<int64_t>::max() ? 0 : start;
      info.end_ns = end == std::numeric_limits<int64_t>::min() ? 0 : end;
      // Chunk compression from the chunk headers (no decompression).
      for (uint64_t at = r->first_record_; at < *index_pos;) {
        Result<Record> rec = ReadRecord(d, at, 0);
        if (!rec.ok()) break;
        if (rec->op() == kChunk) ++info.chunk_compression[rec->Text("compression")];
        if (rec->op() == kIndexData) {  // (time, offset) of each of a connection's messages in the chunk before.
          Result<uint32_t> conn = rec->Field<uint32_t>("conn"), n = rec->Field<uint32_t>("count");
          if (conn.ok() && n.ok() && *n > 0 && rec->data.size() >= 12ull * *n) {
            info.AddSpan(*conn, RosTimeNs(Get<uint64_t>(rec->data, 0)), RosTimeNs(Get<uint64_t>(rec->data, 12ull * (*n - 1))));
          }
        }
        at += rec->size;
      }
      return r;
    }
    info.message_counts.clear();
    indexed = false;
  }
  // No index (a bag cut off while recording, or never closed): scan every chunk, as rosbag reindex.
  info.indexed = false;
  info.warnings.push_back(path + ": no index (the bag was not closed: cut off or still recording); read by scanning its chunks");
  OMNI_RETURN_IF_ERROR(r->Scan(nullptr, {}, true));
  return r;
}

Status Ros1BagReader::Read(const MessageCallback& callback, const std::set<std::string>& topics) {
  return Scan(&callback, topics, false);
}

Status Ros1BagReader::Scan(const MessageCallback* callback, const std::set<std::string>& topics, bool collect) {
  const std::string_view d = data_;
  std::map<uint32_t, BagConnection> conns;
  for (const auto& c : info_.connections) conns[c.id] = c;
  int64_t start = std::numeric_limits<int64_t>::max(), end = std::numeric_limits<int64_t>::min();
  auto on_record = [&](const Record& rec) -> Status {
    if (rec.op() == kConnection) {
      OMNI_ASSIGN_OR_RETURN(BagConnection c, ParseConnection(rec));
      conns[c.id] = c;
    } else if (rec.op() == kMessageData) {
      OMNI_ASSIGN_OR_RETURN(const uint32_t id, rec.Field<uint32_t>("conn"));
      OMNI_ASSIGN_OR_RETURN(const uint64_t t, rec.Field<uint64_t>("time"));
      auto it = conns.find(id);
      if (it == conns.end()) return ParseError(fmt::format("message at byte {} names connection {} before its record", rec.offset, id));
      const int64_t t_ns = RosTimeNs(t);
      if (collect) {
        ++info_.message_counts[id];
        start = std::min(start, t_ns);
        end = std::max(end, t_ns);
        info_.AddSpan(id, t_ns, t_ns);
      }
      if (callback && (topics.empty() || topics.count(it->second.topic))) OMNI_RETURN_IF_ERROR((*callback)(it->second, t_ns, rec.data));
    }
    return Status::Ok();
  };
  uint64_t at = first_record_, lost = 0;
  while (at < d.size()) {
    Result<Record> rec = ReadRecord(d, at, 0);
    if (!rec.ok()) {
      if (rec.status().code() != StatusCode::kOutOfRange) return rec.status().WithContext(path_);
      lost = d.size() - at;  // A cut-off tail.
      break;
    }
    if (rec->op() == kChunk) {
      const std::string compression = rec->Text("compression");
      Result<uint32_t> size = rec->Field<uint32_t>("size");
      if (!size.ok()) return size.status().WithContext(path_);
      // A chunk whole by its lengths that does not decompress is damage, not a cut-off tail: an error.
      Result<std::string> inner = DecompressChunk(compression, rec->data, *size, rec->offset);
      if (!inner.ok()) return inner.status().WithContext(path_);
      if (collect) {
        ++info_.chunks;
        ++info_.chunk_compression[compression];
      }
      for (uint64_t p = 0; p < inner->size();) {
        Result<Record> r = ReadRecord(*inner, p, rec->offset);
        if (!r.ok()) return DataLossError(fmt::format("{}: chunk at byte {} holds a damaged record ({})", path_, rec->offset, r.status().message()));
        OMNI_RETURN_IF_ERROR(on_record(*r).WithContext(path_));
        p += r->size;
      }
    } else {
      OMNI_RETURN_IF_ERROR(on_record(*rec).WithContext(path_));
    }
    at += rec->size;
  }
  if (collect) {
    info_.connections.clear();
    for (auto& [id, c] : conns) info_.connections.push_back(c);
    info_.start_ns = start == std::numeric_limits<int64_t>::max() ? 0 : start;
    info_.end_ns = end == std::numeric_limits<int64_t>::min() ? 0 : end;
    info_.bytes_lost = lost;
    if (lost) info_.warnings.push_back(fmt::format("{}: the last {} bytes are a record cut off (lost)", path_, lost));
  }
  return Status::Ok();
}

// ---------------------------------------------------------------------------------------------- ROS 1 messages

namespace ros1 {
namespace {

class Cursor {
 public:
  explicit Cursor(std::string_view d) : d_(d) {}
  template <typename T>
  bool Read(T* v) {
    if (d_.size() - p_ < sizeof(T)) return fail_ = true, false;
    std::memcpy(v, d_.data() + p_, sizeof(T));
    p_ += sizeof(T);
    return true;
  }
  double F64() {
    double v = 0;
    Read(&v);
    return v;
  }
  uint32_t U32() {
    uint32_t v = 0;
    Read(&v);
    return v;
  }
  std::string_view Bytes() {
    const uint32_t n = U32();
    if (fail_ || n > d_.size() - p_) {
      fail_ = true;
      return {};
    }
    const std::string_view s = d_.substr(p_, n);
    p_ += n;
    return s;
  }
  void Skip(size_t n) {
    if (n > d_.size() - p_) fail_ = true;
    else p_ += n;
  }
  Header ReadHeader() {
    Header h;
    h.seq = U32();
    const uint32_t sec = U32(), nsec = U32();
    h.stamp_ns = static_cast<int64_t>(sec) * kNsPerSecond + nsec;
    h.frame_id = std::string(Bytes());
    return h;
  }
  Eigen::Vector3d Vec3() {
    Eigen::Vector3d v;
    for (int k = 0; k < 3; ++k) v[k] = F64();
    return v;
  }
  SE3 Pose() {  // position, then orientation x y z w.
    const Eigen::Vector3d p = Vec3();
    double q[4];
    for (double& x : q) x = F64();
    Eigen::Quaterniond quat(q[3], q[0], q[1], q[2]);
    if (!(quat.norm() > 1e-9)) quat = Eigen::Quaterniond::Identity(), bad_rotation_ = true;
    return SE3(quat.normalized(), p);
  }
  bool failed() const { return fail_; }
  bool bad_rotation() const { return bad_rotation_; }

 private:
  std::string_view d_;
  size_t p_ = 0;
  bool fail_ = false, bad_rotation_ = false;
};

template <typename T>
Result<T> Done(const Cursor& c, T value, const char* type) {
  if (c.failed()) return DataLossError(std::string(type) + ": message shorter than its fields");
  if (c.bad_rotation()) return ParseError(std::string(type) + ": zero quaternion");
  return value;
}

}  // namespace

Result<Imu> DecodeImu(std::string_view data) {
  Cursor c(data);
  Imu m;
  m.header = c.ReadHeader();
  c.Skip(4 * 8 + 9 * 8);  // orientation, its covariance
  m.sample.gyro = c.Vec3();
  c.Skip(9 * 8);
  m.sample.accel = c.Vec3();
  c.Skip(9 * 8);
  m.sample.t_ns = m.header.stamp_ns;
  return Done(c, m, "sensor_msgs/Imu");
}

Result<Image> DecodeImage(std::string_view data) {
  Cursor c(data);
  Image m;
  m.header = c.ReadHeader();
  m.image.height = static_cast<int>(c.U32());
  m.image.width = static_cast<int>(c.U32());
  m.image.encoding = std::string(c.Bytes());
  uint8_t big = 0;
  c.Read(&big);
  m.image.step = c.U32();
  const std::string_view px = c.Bytes();
  m.image.data.assign(px.begin(), px.end());
  if (!c.failed() && (m.image.width < 0 || m.image.height < 0 || uint64_t{m.image.step} * static_cast<uint64_t>(m.image.height) > px.size())) {
    return DataLossError(fmt::format("sensor_msgs/Image: {}x{} with step {} needs more than its {} bytes", m.image.width, m.image.height, m.image.step, px.size()));
  }
  return Done(c, m, "sensor_msgs/Image");
}

Result<CompressedImage> DecodeCompressedImage(std::string_view data) {
  Cursor c(data);
  CompressedImage m;
  m.header = c.ReadHeader();
  m.format = std::string(c.Bytes());
  m.data = std::string(c.Bytes());
  return Done(c, m, "sensor_msgs/CompressedImage");
}

Result<StampedPose> DecodePose(const std::string& type, std::string_view data, std::string* frame_id, std::string* child_frame_id) {
  Cursor c(data);
  const Header h = c.ReadHeader();
  std::string child;
  if (type == "nav_msgs/Odometry" || type == "geometry_msgs/TransformStamped") child = std::string(c.Bytes());
  else if (type != "geometry_msgs/PoseStamped" && type != "geometry_msgs/PoseWithCovarianceStamped") {
    return InvalidArgumentError("'" + type + "' is not a pose type (PoseStamped, PoseWithCovarianceStamped, Odometry, TransformStamped)");
  }
  StampedPose p{h.stamp_ns, c.Pose()};  // Pose and Transform share the layout: 3 + 4 doubles.
  if (frame_id) *frame_id = h.frame_id;
  if (child_frame_id) *child_frame_id = child;
  return Done(c, p, type.c_str());
}

Result<Transform> DecodeTransformStamped(std::string_view data) {
  Transform t;
  OMNI_ASSIGN_OR_RETURN(const StampedPose p, DecodePose("geometry_msgs/TransformStamped", data, &t.header.frame_id, &t.child_frame_id));
  t.header.stamp_ns = p.t_ns;
  t.T_parent_child = p.pose;
  return t;
}

Result<std::vector<Transform>> DecodeTfMessage(std::string_view data) {
  Cursor c(data);
  const uint32_t n = c.U32();
  if (c.failed() || n > data.size() / 8) return DataLossError("tf2_msgs/TFMessage: transform count past the message");
  std::vector<Transform> out;
  for (uint32_t i = 0; i < n; ++i) {
    Transform t;
    t.header = c.ReadHeader();
    t.child_frame_id = std::string(c.Bytes());
    t.T_parent_child = c.Pose();
    out.push_back(t);
  }
  return Done(c, out, "tf2_msgs/TFMessage");
}

}  // namespace ros1

// ---------------------------------------------------------------------------------------------- either ROS

std::string BareType(const std::string& type) {
  const size_t p = type.find("/msg/");
  return p == std::string::npos ? type : type.substr(0, p) + type.substr(p + 4);
}

bool IsRos2Type(const std::string& type) { return type.find("/msg/") != std::string::npos; }

namespace {

SE3 ToSe3(const ros2::Point& p, const ros2::Quaternion& q, bool* bad) {
  Eigen::Quaterniond quat(q.w, q.x, q.y, q.z);
  if (!(quat.norm() > 1e-9)) {
    *bad = true;
    return SE3();
  }
  return SE3(quat.normalized(), Eigen::Vector3d(p.x, p.y, p.z));
}
}  // namespace

bool IsImageType(const std::string& t) {
  const std::string b = BareType(t);
  return b == "sensor_msgs/Image" || b == "sensor_msgs/CompressedImage";
}
bool IsImuType(const std::string& t) { return BareType(t) == "sensor_msgs/Imu"; }
bool IsPoseType(const std::string& t) {
  const std::string b = BareType(t);
  return b == "geometry_msgs/PoseStamped" || b == "geometry_msgs/PoseWithCovarianceStamped" || b == "nav_msgs/Odometry" ||
         b == "geometry_msgs/TransformStamped";
}
bool IsTfType(const std::string& t) {
  const std::string b = BareType(t);
  return b == "tf2_msgs/TFMessage" || b == "tf/tfMessage";
}

Result<ImuSample> DecodeImuMessage(const std::string& type, std::string_view data) {
  if (!IsImuType(type)) return InvalidArgumentError("'" + type + "' is not sensor_msgs/Imu");
  if (!IsRos2Type(type)) {
    OMNI_ASSIGN_OR_RETURN(const ros1::Imu m, ros1::DecodeImu(data));
    return m.sample;
  }
  OMNI_ASSIGN_OR_RETURN(const ros2::Imu m, ros2::Decode<ros2::Imu>(data));
  ImuSample s;
  s.t_ns = ros2::TimeToNs(m.header.stamp);
  s.gyro = {m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z};
  s.accel = {m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z};
  return s;
}

Result<StampedPose> DecodePoseMessage(const std::string& type, std::string_view data) {
  if (!IsPoseType(type)) {
    return InvalidArgumentError("'" + type + "' is not a pose type (PoseStamped, PoseWithCovarianceStamped, Odometry, TransformStamped)");
  }
  const std::string bare = BareType(type);
  if (!IsRos2Type(type)) return ros1::DecodePose(bare, data);
  bool bad = false;
  StampedPose p;
  if (bare == "geometry_msgs/PoseStamped") {
    OMNI_ASSIGN_OR_RETURN(const auto m, ros2::Decode<ros2::PoseStamped>(data));
    p = {ros2::TimeToNs(m.header.stamp), ToSe3(m.pose.position, m.pose.orientation, &bad)};
  } else if (bare == "geometry_msgs/PoseWithCovarianceStamped") {
    OMNI_ASSIGN_OR_RETURN(const auto m, ros2::Decode<ros2::PoseWithCovarianceStamped>(data));
    p = {ros2::TimeToNs(m.header.stamp), ToSe3(m.pose.pose.position, m.pose.pose.orientation, &bad)};
  } else if (bare == "nav_msgs/Odometry") {
    OMNI_ASSIGN_OR_RETURN(const auto m, ros2::Decode<ros2::Odometry>(data));
    p = {ros2::TimeToNs(m.header.stamp), ToSe3(m.pose.pose.position, m.pose.pose.orientation, &bad)};
  } else {
    OMNI_ASSIGN_OR_RETURN(const auto m, ros2::Decode<ros2::TransformStamped>(data));
    const auto& t = m.transform;
    p = {ros2::TimeToNs(m.header.stamp), ToSe3(ros2::Point{t.translation.x, t.translation.y, t.translation.z}, t.rotation, &bad)};
  }
  if (bad) return ParseError(type + ": zero quaternion");
  return p;
}

Result<std::vector<BagTransform>> DecodeTfMessage(const std::string& type, std::string_view data) {
  if (!IsTfType(type)) return InvalidArgumentError("'" + type + "' is not tf2_msgs/TFMessage");
  std::vector<BagTransform> out;
  if (!IsRos2Type(type)) {
    OMNI_ASSIGN_OR_RETURN(const auto tfs, ros1::DecodeTfMessage(data));
    for (const auto& t : tfs) out.push_back({t.header.frame_id, t.child_frame_id, {t.header.stamp_ns, t.T_parent_child}});
    return out;
  }
  OMNI_ASSIGN_OR_RETURN(const auto m, ros2::Decode<ros2::TFMessage>(data));
  for (const auto& t : m.transforms) {
    bool bad = false;
    const auto& tr = t.transform;
    const SE3 T = ToSe3(ros2::Point{tr.translation.x, tr.translation.y, tr.translation.z}, tr.rotation, &bad);
    if (bad) return ParseError(type + ": zero quaternion");
    out.push_back({t.header.frame_id, t.child_frame_id, {ros2::TimeToNs(t.header.stamp), T}});
  }
  return out;
}

}  // namespace omni::formats
