// ROS 2 bags (rosbag2): a folder with metadata.yaml and its storage files (MCAP or sqlite3 .db3),
// or one storage file alone; behind the same BagReader as ROS 1 bags.
#include <fmt/format.h>
#include <sqlite3.h>
#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <fstream>

#include "omni/formats/io.h"
#include "omni/formats/mcap_reader.h"
#include "omni/formats/rosbag.h"

namespace omni::formats {
namespace {

namespace fs = std::filesystem;

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// One storage file: its connections, counts and time span, and its messages.
class Storage {
 public:
  virtual ~Storage() = default;
  virtual Status Read(const std::map<std::string, const BagConnection*>& by_topic, const std::set<std::string>& topics,
                      const BagReader::MessageCallback& cb) = 0;
};

class McapStorage : public Storage {
 public:
  static Result<std::unique_ptr<McapStorage>> Open(const std::string& path, BagInfo* info, std::vector<BagConnection>* conns) {
    std::unique_ptr<McapStorage> s(new McapStorage());
    OMNI_ASSIGN_OR_RETURN(s->source_, FileSource::Open(path));
    OMNI_ASSIGN_OR_RETURN(s->reader_, McapIndexedReader::Open(s->source_.get()));
    for (const auto& p : s->reader_->problems()) info->warnings.push_back(path + ": " + p);
    for (const auto& [id, ch] : s->reader_->channels()) {
      BagConnection c;
      c.topic = ch.topic;
      auto schema = s->reader_->schemas().find(ch.schema_id);
      if (schema != s->reader_->schemas().end()) {
        c.type = schema->second.name;
        c.message_definition = schema->second.data;
      }
      if (ch.message_encoding != "cdr") {
        info->warnings.push_back(fmt::format("{}: topic {} is '{}' encoded (only cdr is decoded)", path, ch.topic, ch.message_encoding));
      }
      conns->push_back(c);
    }
    if (const auto& st = s->reader_->statistics()) {
      for (const auto& [id, n] : st->channel_message_counts) {
        auto ch = s->reader_->channels().find(id);
        if (ch != s->reader_->channels().end()) s->counts_[ch->second.topic] += n;
      }
      s->start_ = static_cast<int64_t>(st->message_start_time);
      s->end_ = static_cast<int64_t>(st->message_end_time);
      s->chunks_ = st->chunk_count;
    }
    return s;
  }
  Status Read(const std::map<std::string, const BagConnection*>& by_topic, const std::set<std::string>& topics,
              const BagReader::MessageCallback& cb) override {
    McapIndexedReader::MessageFilter filter;
    filter.topics = topics;
    return reader_->ReadMessages(filter, [&](const mcap::Channel& ch, const mcap::Message& m) -> Status {
      auto it = by_topic.find(ch.topic);
      if (it == by_topic.end()) return Status::Ok();
      return cb(*it->second, static_cast<int64_t>(m.log_time), m.data);
    });
  }
  std::map<std::string, uint64_t> counts_;
  int64_t start_ = 0, end_ = 0;
  uint64_t chunks_ = 0;

 private:
  McapStorage() = default;
  std::unique_ptr<FileSource> source_;
  std::unique_ptr<McapIndexedReader> reader_;
};

class SqliteStorage : public Storage {
 public:
  ~SqliteStorage() override {
    if (db_) sqlite3_close(db_);
  }
  static Result<std::unique_ptr<SqliteStorage>> Open(const std::string& path, BagInfo* info, std::vector<BagConnection>* conns) {
    std::unique_ptr<SqliteStorage> s(new SqliteStorage());
    s->path_ = path;
    if (sqlite3_open_v2(path.c_str(), &s->db_, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
      return IoError(fmt::format("cannot open '{}' as sqlite3: {}", path, s->db_ ? sqlite3_errmsg(s->db_) : "out of memory"));
    }
    std::map<std::string, std::string> definitions;
    // Jazzy and later keep message definitions in the bag; older bags do not have the table.
    (void)s->Query("SELECT topic_type, encoded_message_definition FROM message_definitions", [&](sqlite3_stmt* st) {
      definitions[Text(st, 0)] = Text(st, 1);
    });
    OMNI_RETURN_IF_ERROR(s->Query("SELECT id, name, type, serialization_format FROM topics ORDER BY id", [&](sqlite3_stmt* st) {
      BagConnection c;
      c.id = static_cast<uint32_t>(sqlite3_column_int64(st, 0));
      c.topic = Text(st, 1);
      c.type = Text(st, 2);
      c.message_definition = definitions[c.type];
      if (Text(st, 3) != "cdr") info->warnings.push_back(fmt::format("{}: topic {} is '{}' serialized (only cdr is decoded)", path, c.topic, Text(st, 3)));
      s->topic_of_id_[sqlite3_column_int64(st, 0)] = c.topic;
      conns->push_back(c);
    }).WithContext(path + " (not a rosbag2 sqlite3 file?)"));
    OMNI_RETURN_IF_ERROR(s->Query("SELECT topic_id, COUNT(*), MIN(timestamp), MAX(timestamp) FROM messages GROUP BY topic_id", [&](sqlite3_stmt* st) {
      const std::string& topic = s->topic_of_id_[sqlite3_column_int64(st, 0)];
      s->counts_[topic] += static_cast<uint64_t>(sqlite3_column_int64(st, 1));
      const int64_t lo = sqlite3_column_int64(st, 2), hi = sqlite3_column_int64(st, 3);
      s->spans_[topic] = {lo, hi};
      s->start_ = s->any_ ? std::min(s->start_, lo) : lo;
      s->end_ = s->any_ ? std::max(s->end_, hi) : hi;
      s->any_ = true;
    }).WithContext(path));
    return s;
  }
  Status Read(const std::map<std::string, const BagConnection*>& by_topic, const std::set<std::string>& topics,
              const BagReader::MessageCallback& cb) override {
    Status inner = Status::Ok();
    OMNI_RETURN_IF_ERROR(Query("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp, id", [&](sqlite3_stmt* st) {
      if (!inner.ok()) return;
      const std::string& topic = topic_of_id_[sqlite3_column_int64(st, 0)];
      if (!topics.empty() && !topics.count(topic)) return;
      auto it = by_topic.find(topic);
      if (it == by_topic.end()) return;
      const void* blob = sqlite3_column_blob(st, 2);
      const int n = sqlite3_column_bytes(st, 2);
      inner = cb(*it->second, sqlite3_column_int64(st, 1), std::string_view(static_cast<const char*>(blob), static_cast<size_t>(n)));
    }).WithContext(path_));
    return inner;
  }
  std::map<std::string, uint64_t> counts_;
  std::map<std::string, std::pair<int64_t, int64_t>> spans_;
  int64_t start_ = 0, end_ = 0;

 private:
  SqliteStorage() = default;
  static std::string Text(sqlite3_stmt* st, int col) {
    const unsigned char* t = sqlite3_column_text(st, col);
    return t ? std::string(reinterpret_cast<const char*>(t)) : std::string();
  }
  template <typename Row>
  Status Query(const char* sql, Row row) {
    sqlite3_stmt* st = nullptr;
    if (sqlite3_prepare_v2(db_, sql, -1, &st, nullptr) != SQLITE_OK) return ParseError(std::string("sqlite3: ") + sqlite3_errmsg(db_));
    int rc;
    while ((rc = sqlite3_step(st)) == SQLITE_ROW) row(st);
    sqlite3_finalize(st);
    if (rc != SQLITE_DONE) return DataLossError(std::string("sqlite3: ") + sqlite3_errmsg(db_));
    return Status::Ok();
  }
  std::string path_;
  sqlite3* db_ = nullptr;
  std::map<int64_t, std::string> topic_of_id_;
  bool any_ = false;
};

class Ros2BagReader : public BagReader {
 public:
  static Result<std::unique_ptr<Ros2BagReader>> Open(const std::string& path) {
    std::unique_ptr<Ros2BagReader> r(new Ros2BagReader());
    BagInfo& info = r->info_;
    info.path = path;
    std::vector<std::string> files;
    std::string storage;
    std::map<std::string, std::string> listed_types;  // metadata.yaml's topics.
    if (fs::is_directory(path)) {
      const std::string meta = (fs::path(path) / "metadata.yaml").string();
      YAML::Node root;
      try {
        root = YAML::LoadFile(meta)["rosbag2_bagfile_information"];
      } catch (const std::exception& e) {
        return ParseError("cannot read '" + meta + "': " + e.what());
      }
      if (!root) return ParseError(meta + ": no 'rosbag2_bagfile_information' (not a rosbag2 metadata file)");
      try {
        storage = root["storage_identifier"].as<std::string>("");
        const std::string compression = root["compression_format"].as<std::string>("");
        if (!compression.empty()) {
          return UnimplementedError(fmt::format("{}: compressed bag ({}, mode {}); decompress it first (`ros2 bag convert`)", meta,
                                                compression, root["compression_mode"].as<std::string>("")));
        }
        for (const auto& f : root["relative_file_paths"]) files.push_back((fs::path(path) / f.as<std::string>()).string());
        for (const auto& t : root["topics_with_message_count"]) {
          listed_types[t["topic_metadata"]["name"].as<std::string>()] = t["topic_metadata"]["type"].as<std::string>();
        }
      } catch (const std::exception& e) {
        return ParseError(meta + ": " + e.what());
      }
      if (files.empty()) return ParseError(meta + ": no relative_file_paths");
    } else {
      files.push_back(path);
      storage = EndsWith(path, ".db3") ? "sqlite3" : EndsWith(path, ".mcap") ? "mcap" : "";
    }
    if (storage != "sqlite3" && storage != "mcap") {
      return UnimplementedError(fmt::format("{}: storage '{}' (mcap or sqlite3)", path, storage));
    }
    info.format = "ROS 2 bag (" + storage + ")";
    std::map<std::string, BagConnection> conns;
    bool first = true;
    for (const std::string& f : files) {
      std::error_code ec;  // Names come from metadata.yaml: one too long for the file system is missing, not a throw.
      const uintmax_t size = fs::file_size(f, ec);
      if (ec) return NotFoundError(fmt::format("{}: its file '{}' is missing ({})", path, f, ec.message()));
      info.file_size += size;
      std::vector<BagConnection> c;
      std::map<std::string, uint64_t> counts;
      std::map<std::string, std::pair<int64_t, int64_t>> spans;
      int64_t start = 0, end = 0;
      if (storage == "mcap") {
        OMNI_ASSIGN_OR_RETURN(auto s, McapStorage::Open(f, &info, &c));
        counts = s->counts_, start = s->start_, end = s->end_;
        info.chunks += s->chunks_;
        r->storages_.push_back(std::move(s));
      } else {
        OMNI_ASSIGN_OR_RETURN(auto s, SqliteStorage::Open(f, &info, &c));
        counts = s->counts_, start = s->start_, end = s->end_;
        spans = s->spans_;
        r->storages_.push_back(std::move(s));
      }
      for (BagConnection& x : c) {
        if (!conns.count(x.topic)) {
          x.id = static_cast<uint32_t>(conns.size());
          conns[x.topic] = x;
        }
        info.message_counts[conns[x.topic].id] += counts[x.topic];
        if (spans.count(x.topic)) info.AddSpan(conns[x.topic].id, spans[x.topic].first, spans[x.topic].second);
      }
      if (counts.empty()) continue;
      info.start_ns = first ? start : std::min(info.start_ns, start);
      info.end_ns = first ? end : std::max(info.end_ns, end);
      first = false;
    }
    for (auto& [topic, c] : conns) {
      if (c.type.empty() && listed_types.count(topic)) c.type = listed_types[topic];
      info.connections.push_back(c);
    }
    std::sort(info.connections.begin(), info.connections.end(), [](const auto& a, const auto& b) { return a.id < b.id; });
    for (const auto& c : info.connections) r->by_topic_[c.topic] = &c;
    return r;
  }
  const BagInfo& info() const override { return info_; }
  Status Read(const MessageCallback& cb, const std::set<std::string>& topics) override {
    for (auto& s : storages_) OMNI_RETURN_IF_ERROR(s->Read(by_topic_, topics, cb));
    return Status::Ok();
  }

 private:
  Ros2BagReader() = default;
  BagInfo info_;
  std::vector<std::unique_ptr<Storage>> storages_;
  std::map<std::string, const BagConnection*> by_topic_;
};

}  // namespace

bool IsBag(const std::string& path) {
  if (fs::is_directory(path)) return fs::exists(fs::path(path) / "metadata.yaml");
  return IsRos1Bag(path) || EndsWith(path, ".db3");
}

Result<std::unique_ptr<BagReader>> OpenBag(const std::string& path) {
  if (IsRos1Bag(path)) {
    OMNI_ASSIGN_OR_RETURN(auto r, Ros1BagReader::Open(path));
    return std::unique_ptr<BagReader>(std::move(r));
  }
  if (!fs::exists(path)) return NotFoundError("'" + path + "' does not exist");
  OMNI_ASSIGN_OR_RETURN(auto r, Ros2BagReader::Open(path));
  return std::unique_ptr<BagReader>(std::move(r));
}

}  // namespace omni::formats
