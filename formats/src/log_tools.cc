#include "omni/formats/log_tools.h"

#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "omni/core/time.h"
#include "omni/formats/log.h"

namespace omni::formats {

using namespace mcap;

Result<LogInfo> InspectLog(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const std::unique_ptr<FileSource> src, FileSource::Open(path));
  LogInfo info;
  info.path = path;
  info.file_size = src->Size();
  std::map<uint16_t, Schema> schemas;
  std::map<uint16_t, Channel> channels;
  std::map<uint16_t, TopicInfo> per_channel;
  std::map<std::string, uint64_t> compressions;
  bool any_message = false;
  auto on_record = [&](const Record& r, const McapRecordPosition&) -> Status {
    if (auto* s = std::get_if<Schema>(&r)) schemas[s->id] = *s;
    if (auto* c = std::get_if<Channel>(&r)) channels[c->id] = *c;
    if (auto* ch = std::get_if<Chunk>(&r)) ++compressions[ch->compression.empty() ? "none" : ch->compression];
    if (auto* md = std::get_if<Metadata>(&r)) info.metadata.emplace_back(md->name, md->metadata);
    if (auto* m = std::get_if<Message>(&r)) {
      const int64_t t = static_cast<int64_t>(m->log_time);
      TopicInfo& ti = per_channel[m->channel_id];
      if (ti.count == 0) ti.first_ns = ti.last_ns = t;
      ti.first_ns = std::min(ti.first_ns, t);
      ti.last_ns = std::max(ti.last_ns, t);
      ++ti.count;
      ++info.message_count;
      if (!any_message) info.start_ns = info.end_ns = t;
      info.start_ns = std::min(info.start_ns, t);
      info.end_ns = std::max(info.end_ns, t);
      any_message = true;
    }
    return Status::Ok();
  };
  OMNI_ASSIGN_OR_RETURN(const McapStreamSummary stream, ReadMcapStream(*src, McapStreamOptions{}, on_record));
  info.problems = stream.problems;
  for (const std::string& p : stream.problems) {
    if (p.find("CRC") != std::string::npos) info.crc_ok = false;
  }
  info.chunk_count = stream.chunks + stream.chunks_damaged;
  if (compressions.empty()) {
    info.compression = "none";
  } else if (compressions.size() == 1) {
    info.compression = compressions.begin()->first;
  } else {
    info.compression = "mixed";
  }
  for (auto& [id, ti] : per_channel) {
    auto c = channels.find(id);
    if (c != channels.end()) {
      ti.topic = c->second.topic;
      ti.encoding = c->second.message_encoding;
      auto s = schemas.find(c->second.schema_id);
      if (s != schemas.end()) ti.schema = s->second.name;
    } else {
      ti.topic = "<channel " + std::to_string(id) + ">";
    }
    if (ti.count > 1 && ti.last_ns > ti.first_ns) ti.rate_hz = (ti.count - 1) * 1e9 / (ti.last_ns - ti.first_ns);
    info.topics.push_back(ti);
  }
  std::sort(info.topics.begin(), info.topics.end(), [](const auto& a, const auto& b) { return a.topic < b.topic; });

  // Time-ordered pass: frame sets and IMU continuity.
  Result<std::unique_ptr<LogReader>> reader = LogReader::Open(path);
  if (!reader.ok()) {
    info.problems.push_back("cannot index the log: " + reader.status().message());
    return info;
  }
  info.has_summary = (*reader)->mcap().used_summary();
  info.has_rig = (*reader)->rig().ok();
  double nominal_ns = 0;
  if (info.has_rig && (*reader)->rig()->imu && (*reader)->rig()->imu->update_rate_hz > 0) {
    nominal_ns = 1e9 / (*reader)->rig()->imu->update_rate_hz;
  }
  std::vector<int64_t> imu_t;
  LogReader::Callbacks cb;
  cb.on_imu = [&](const ImuSample& s) {
    imu_t.push_back(s.t_ns);
    return Status::Ok();
  };
  cb.on_frame_set = [&](const FrameSet& f) {
    switch (f.integrity) {
      case FrameSet::Integrity::kComplete: ++info.frame_sets_complete; break;
      case FrameSet::Integrity::kIncomplete: ++info.frame_sets_incomplete; break;
      case FrameSet::Integrity::kMismatched: ++info.frame_sets_mismatched; break;
    }
    return Status::Ok();
  };
  Status read = (*reader)->Read(cb);
  if (!read.ok()) info.problems.push_back("reading in time order stopped: " + read.message());
  info.imu_samples = imu_t.size();
  if (imu_t.size() > 2) {
    std::vector<int64_t> dt;
    for (size_t i = 1; i < imu_t.size(); ++i) dt.push_back(imu_t[i] - imu_t[i - 1]);
    if (nominal_ns <= 0) {
      std::vector<int64_t> sorted = dt;
      std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
      nominal_ns = static_cast<double>(sorted[sorted.size() / 2]);
    }
    for (int64_t d : dt) {
      if (d > 1.5 * nominal_ns) {
        ++info.imu_gaps;
        info.imu_max_gap_ns = std::max(info.imu_max_gap_ns, d);
      }
    }
  }
  return info;
}

std::string LogInfo::ToJson() const {
  nlohmann::ordered_json j;
  j["file"] = path;
  j["file_size"] = file_size;
  j["message_count"] = message_count;
  j["start_ns"] = start_ns;
  j["end_ns"] = end_ns;
  j["duration_s"] = (end_ns - start_ns) * 1e-9;
  j["chunk_count"] = chunk_count;
  j["compression"] = compression;
  j["topics"] = nlohmann::ordered_json::array();
  for (const auto& t : topics) {
    j["topics"].push_back({{"topic", t.topic}, {"schema", t.schema}, {"encoding", t.encoding}, {"count", t.count}, {"rate_hz", t.rate_hz}});
  }
  j["frame_sets"] = {{"complete", frame_sets_complete}, {"incomplete", frame_sets_incomplete}, {"mismatched", frame_sets_mismatched}};
  j["imu_samples"] = imu_samples;
  j["imu_gaps"] = imu_gaps;
  j["imu_max_gap_ns"] = imu_max_gap_ns;
  j["crc_ok"] = crc_ok;
  j["has_summary"] = has_summary;
  j["has_rig"] = has_rig;
  j["metadata"] = nlohmann::ordered_json::object();
  for (const auto& [name, values] : metadata) j["metadata"][name] = values;
  j["problems"] = problems;
  return j.dump(2) + "\n";
}

std::string LogInfo::ToText() const {
  std::string s = fmt::format("{}: {:.1f} MB, {} messages, {:.3f} s ({} .. {})\n", path, file_size / 1e6, message_count,
                              (end_ns - start_ns) * 1e-9, FormatNsAsSeconds(start_ns), FormatNsAsSeconds(end_ns));
  s += fmt::format("  {} chunks, compression {}, summary {}, rig {}\n", chunk_count, compression,
                   has_summary ? "ok" : "missing (indexed by a scan)", has_rig ? "attached" : "missing");
  s += "  topics:\n";
  for (const auto& t : topics) {
    s += fmt::format("    {:<24} {:<34} {:>8} msgs {:>9.2f} Hz\n", t.topic, t.schema.empty() ? t.encoding : t.schema, t.count, t.rate_hz);
  }
  s += fmt::format("  frame sets: {} complete, {} with a camera missing, {} with a stamp mismatch\n", frame_sets_complete,
                   frame_sets_incomplete, frame_sets_mismatched);
  s += fmt::format("  imu: {} samples, {} gaps{}\n", imu_samples, imu_gaps,
                   imu_gaps ? fmt::format(" (longest {:.1f} ms)", imu_max_gap_ns * 1e-6) : "");
  s += fmt::format("  CRCs: {}\n", crc_ok ? "ok" : "MISMATCH");
  for (const auto& [name, values] : metadata) {
    s += "  metadata " + name + ":\n";
    for (const auto& [k, v] : values) {
      // Multi-line values (configs, lists) show their first line and how many follow.
      const size_t nl = v.find('\n');
      const size_t more = nl == std::string::npos ? 0 : static_cast<size_t>(std::count(v.begin() + nl + 1, v.end(), '\n'));
      s += fmt::format("    {}: {}{}\n", k, v.substr(0, nl), more > 0 ? fmt::format(" (+{} lines)", more) : "");
    }
  }
  if (problems.empty()) {
    s += "  problems: none\n";
  } else {
    s += fmt::format("  problems ({}):\n", problems.size());
    for (const auto& p : problems) s += "    " + p + "\n";
  }
  return s;
}

Result<RecoverSummary> RecoverLog(const std::string& in_path, const std::string& out_path, const McapWriterOptions& options) {
  OMNI_ASSIGN_OR_RETURN(const std::unique_ptr<FileSource> src, FileSource::Open(in_path));
  const std::string tmp = out_path + ".partial";
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<FileSink> sink, FileSink::Open(tmp));
  std::unique_ptr<McapWriter> writer;
  RecoverSummary out;
  bool first_message = true;
  McapWriterOptions o = options;
  auto ensure_writer = [&](const Header* h) -> Status {
    if (writer) return Status::Ok();
    if (h) {
      o.profile = h->profile;
      o.library = h->library;
    }
    writer = std::make_unique<McapWriter>(sink.get(), o);
    return writer->Open();
  };
  auto on_record = [&](const Record& r, const McapRecordPosition&) -> Status {
    if (auto* h = std::get_if<Header>(&r)) return ensure_writer(h);
    OMNI_RETURN_IF_ERROR(ensure_writer(nullptr));
    if (auto* s = std::get_if<Schema>(&r)) return writer->AddSchema(*s);
    if (auto* c = std::get_if<Channel>(&r)) return writer->AddChannel(*c);
    if (auto* m = std::get_if<Message>(&r)) {
      Status st = writer->WriteMessage(*m);
      if (!st.ok()) {
        out.problems.push_back("message dropped: " + st.message());
        return Status::Ok();
      }
      const int64_t t = static_cast<int64_t>(m->log_time);
      if (first_message) out.saved_start_ns = out.saved_end_ns = t;
      out.saved_start_ns = std::min(out.saved_start_ns, t);
      out.saved_end_ns = std::max(out.saved_end_ns, t);
      first_message = false;
      ++out.messages_saved;
      return Status::Ok();
    }
    if (auto* a = std::get_if<Attachment>(&r)) {
      ++out.attachments_saved;
      return writer->WriteAttachment(*a);
    }
    if (auto* md = std::get_if<Metadata>(&r)) {
      ++out.metadata_saved;
      return writer->WriteMetadata(*md);
    }
    if (auto* st = std::get_if<Statistics>(&r)) out.messages_declared = static_cast<int64_t>(st->message_count);
    return Status::Ok();
  };
  Result<McapStreamSummary> stream = ReadMcapStream(*src, McapStreamOptions{}, on_record);
  if (!stream.ok()) {
    std::remove(tmp.c_str());
    return stream.status();
  }
  out.lost = stream->lost;
  out.problems.insert(out.problems.begin(), stream->problems.begin(), stream->problems.end());
  Status closed = ensure_writer(nullptr);
  if (closed.ok()) closed = writer->Close();
  if (!closed.ok()) {
    std::remove(tmp.c_str());
    return closed;
  }
  if (std::rename(tmp.c_str(), out_path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return IoError("cannot move '" + tmp + "' to '" + out_path + "'");
  }
  return out;
}

std::string RecoverSummary::ToText() const {
  std::string s = fmt::format("saved {} messages ({} .. {}), {} attachments, {} metadata records\n", messages_saved,
                              FormatNsAsSeconds(saved_start_ns), FormatNsAsSeconds(saved_end_ns), attachments_saved,
                              metadata_saved);
  if (!anything_lost()) return s + "nothing lost\n";
  if (messages_declared >= 0) {
    s += fmt::format("the file declared {} messages: {} lost\n", messages_declared,
                     messages_declared - static_cast<int64_t>(messages_saved));
  }
  for (const auto& l : lost) {
    s += fmt::format("lost: {} bytes at byte {} ({})", l.bytes, l.offset, l.reason);
    if (l.has_time_range) s += fmt::format(", messages from {} to {}", FormatNsAsSeconds(l.start_time), FormatNsAsSeconds(l.end_time));
    s += "\n";
  }
  return s;
}

}  // namespace omni::formats
