#include "omni/formats/log_tools.h"

#include <fmt/format.h>

#include <algorithm>
#include <cstdio>
#include <nlohmann/json.hpp>

#include "omni/core/file_util.h"
#include "omni/core/time.h"
#include "omni/formats/log.h"

namespace omni::formats {

using namespace mcap;

namespace {

// Names, schemas and rates of the per-channel counts, sorted by topic.
void FinishTopics(std::map<uint16_t, TopicInfo> per_channel, const std::map<uint16_t, Schema>& schemas, const std::map<uint16_t, Channel>& channels,
                  LogInfo* info) {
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
    info->topics.push_back(ti);
  }
  std::sort(info->topics.begin(), info->topics.end(), [](const auto& a, const auto& b) { return a.topic < b.topic; });
}

void CountMessage(uint16_t channel, int64_t t, std::map<uint16_t, TopicInfo>* per_channel) {
  TopicInfo& ti = (*per_channel)[channel];
  if (ti.count == 0) ti.first_ns = ti.last_ns = t;
  ti.first_ns = std::min(ti.first_ns, t);
  ti.last_ns = std::max(ti.last_ns, t);
  ++ti.count;
}

std::string CompressionOf(const std::map<std::string, uint64_t>& compressions) {
  if (compressions.empty()) return "none";
  return compressions.size() == 1 ? compressions.begin()->first : "mixed";
}

// Gaps longer than 1.5 nominal periods (the rig's IMU rate, else the median interval).
void CountImuGaps(const std::vector<int64_t>& imu_t, double nominal_ns, LogInfo* info) {
  info->imu_samples = imu_t.size();
  if (imu_t.size() <= 2) return;
  std::vector<int64_t> dt;
  for (size_t i = 1; i < imu_t.size(); ++i) dt.push_back(imu_t[i] - imu_t[i - 1]);
  if (nominal_ns <= 0) {
    std::vector<int64_t> sorted = dt;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    nominal_ns = static_cast<double>(sorted[sorted.size() / 2]);
  }
  for (int64_t d : dt) {
    if (d > 1.5 * nominal_ns) {
      ++info->imu_gaps;
      info->imu_max_gap_ns = std::max(info->imu_max_gap_ns, d);
    }
  }
}

double NominalImuPeriodNs(const LogReader& reader) {
  if (reader.rig().ok() && reader.rig()->imu && reader.rig()->imu->update_rate_hz > 0) return 1e9 / reader.rig()->imu->update_rate_hz;
  return 0;
}

// LogReader::Read's frame-set rules on (stamp, camera) in time order: images of one stamp are a
// set; a camera twice in a set, or the next stamp within the mismatch window, mismatches it; a set
// short of a camera is incomplete.
void CountFrameSets(const std::vector<std::pair<int64_t, int>>& images, int num_cams, int64_t window_ns, LogInfo* info) {
  bool open = false;
  int64_t open_t = 0;
  std::vector<bool> have;
  bool mismatched = false;
  auto close = [&] {
    if (!open) return;
    if (mismatched)
      ++info->frame_sets_mismatched;
    else if (std::find(have.begin(), have.end(), false) != have.end())
      ++info->frame_sets_incomplete;
    else
      ++info->frame_sets_complete;
    open = false;
  };
  for (const auto& [t, cam] : images) {
    if (open && t == open_t) {
      if (have[cam]) mismatched = true;
      have[cam] = true;
      continue;
    }
    const bool mismatch = open && t > open_t && t - open_t < window_ns;
    if (mismatch) mismatched = true;
    close();
    open = true;
    open_t = t;
    have.assign(num_cams, false);
    have[cam] = true;
    mismatched = mismatch;
  }
  close();
}

// From the summary, chunk and message indexes and metadata alone; false where the log lacks them
// (then the caller reads it whole).
Result<bool> InspectFromIndexes(const LogReader& reader, LogInfo* info) {
  const McapIndexedReader& mcap = reader.mcap();
  if (!mcap.used_summary() || !mcap.statistics()) return false;
  for (const ChunkIndex& c : mcap.chunk_indexes()) {
    if (c.message_index_length == 0 && c.uncompressed_size > 0) return false;
  }
  const Statistics& stats = *mcap.statistics();
  // What the summary must hold for the description to be whole: every metadata record indexed,
  // every channel's schema (the channels are checked against the message indexes below).
  if (stats.metadata_count != mcap.metadata_indexes().size()) return false;
  for (const auto& [id, ch] : mcap.channels()) {
    if (ch.schema_id != 0 && mcap.schemas().count(ch.schema_id) == 0) return false;
  }
  info->problems = mcap.problems();
  info->message_count = stats.message_count;
  info->start_ns = static_cast<int64_t>(stats.message_start_time);
  info->end_ns = static_cast<int64_t>(stats.message_end_time);
  info->chunk_count = mcap.chunk_indexes().size();
  std::map<std::string, uint64_t> compressions;
  for (const ChunkIndex& c : mcap.chunk_indexes()) ++compressions[c.compression.empty() ? "none" : c.compression];
  info->compression = CompressionOf(compressions);
  for (const MetadataIndex& m : mcap.metadata_indexes()) {
    Result<Metadata> md = mcap.ReadMetadata(m);
    if (!md.ok()) {
      info->problems.push_back("metadata '" + m.name + "': " + md.status().message());
      continue;
    }
    info->metadata.emplace_back(md->name, md->metadata);
  }
  // Every message's log time and place, per channel, from the message indexes.
  struct Entry {
    uint64_t t, chunk, offset;
    int cam;  // -1: the IMU.
  };
  std::vector<Entry> entries;
  std::map<uint16_t, TopicInfo> per_channel;
  std::map<uint16_t, int> cam_of;  // Camera or IMU channels: their camera index, or -1 for the IMU.
  const int num_cams = reader.num_cameras();
  for (const auto& [id, ch] : mcap.channels()) {
    const int cam = CameraIndexOfTopic(ch.topic);
    if (cam >= 0 && cam < num_cams) cam_of[id] = cam;
    if (ch.topic == kImuTopic) cam_of[id] = -1;
  }
  std::vector<std::pair<uint64_t, std::vector<MessageIndex>>> chunks;  // (chunk offset, its indexes)
  for (const ChunkIndex& c : mcap.chunk_indexes()) {
    OMNI_ASSIGN_OR_RETURN(std::vector<MessageIndex> indexes, mcap.ReadMessageIndexes(c));
    for (const MessageIndex& mi : indexes) {
      // A channel the summary does not list (its Channel record only inside the chunks): the names
      // need the chunks, so the log is read whole.
      if (mcap.channels().count(mi.channel_id) == 0) return false;
    }
    chunks.emplace_back(c.chunk_start_offset, std::move(indexes));
  }
  uint64_t indexed = 0;
  for (const auto& [chunk_offset, indexes] : chunks) {
    for (const MessageIndex& mi : indexes) {
      const auto role = cam_of.find(mi.channel_id);
      for (const auto& [t, offset] : mi.records) {
        CountMessage(mi.channel_id, static_cast<int64_t>(t), &per_channel);
        if (role != cam_of.end()) entries.push_back({t, chunk_offset, offset, role->second});
        ++indexed;
      }
    }
  }
  if (indexed != stats.message_count) {
    info->problems.push_back(
        fmt::format("the message indexes hold {} messages, the statistics {} (omni info --check reads them all)", indexed, stats.message_count));
  }
  FinishTopics(std::move(per_channel), mcap.schemas(), mcap.channels(), info);
  // Time order, ties in file order, as LogReader::Read delivers them.
  std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) { return std::tie(a.t, a.chunk, a.offset) < std::tie(b.t, b.chunk, b.offset); });
  std::vector<std::pair<int64_t, int>> images;
  std::vector<int64_t> imu_t;
  for (const Entry& e : entries) {
    if (e.cam >= 0)
      images.emplace_back(static_cast<int64_t>(e.t), e.cam);
    else
      imu_t.push_back(static_cast<int64_t>(e.t));
  }
  CountFrameSets(images, num_cams, reader.options().mismatch_window_ns, info);
  CountImuGaps(imu_t, NominalImuPeriodNs(reader), info);
  return true;
}

}  // namespace

Result<LogInfo> InspectLog(const std::string& path, const InspectOptions& options) {
  OMNI_ASSIGN_OR_RETURN(const std::unique_ptr<FileSource> src, FileSource::Open(path));
  LogInfo info;
  info.path = path;
  info.file_size = src->Size();
  if (!options.check) {
    Result<std::unique_ptr<LogReader>> reader = LogReader::Open(path);
    if (reader.ok()) {
      info.has_summary = (*reader)->mcap().used_summary();
      info.has_rig = (*reader)->rig().ok();
      OMNI_ASSIGN_OR_RETURN(const bool done, InspectFromIndexes(**reader, &info));
      if (done) return info;
      info = LogInfo{};
      info.path = path;
      info.file_size = src->Size();
    }
  }
  info.checked = true;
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
      CountMessage(m->channel_id, t, &per_channel);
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
  info.compression = CompressionOf(compressions);
  FinishTopics(std::move(per_channel), schemas, channels, &info);

  // Time-ordered pass: frame sets and IMU continuity.
  Result<std::unique_ptr<LogReader>> reader = LogReader::Open(path);
  if (!reader.ok()) {
    info.problems.push_back("cannot index the log: " + reader.status().message());
    return info;
  }
  info.has_summary = (*reader)->mcap().used_summary();
  info.has_rig = (*reader)->rig().ok();
  std::vector<int64_t> imu_t;
  LogReader::Callbacks cb;
  cb.on_imu = [&](const ImuSample& s) {
    imu_t.push_back(s.t_ns);
    return Status::Ok();
  };
  cb.on_frame_set = [&](const FrameSet& f) {
    switch (f.integrity) {
      case FrameSet::Integrity::kComplete:
        ++info.frame_sets_complete;
        break;
      case FrameSet::Integrity::kIncomplete:
        ++info.frame_sets_incomplete;
        break;
      case FrameSet::Integrity::kMismatched:
        ++info.frame_sets_mismatched;
        break;
    }
    return Status::Ok();
  };
  Status read = (*reader)->Read(cb);
  if (!read.ok()) info.problems.push_back("reading in time order stopped: " + read.message());
  CountImuGaps(imu_t, NominalImuPeriodNs(**reader), &info);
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
  j["checked"] = checked;
  if (checked)
    j["crc_ok"] = crc_ok;
  else
    j["crc_ok"] = nullptr;  // Not known without reading every chunk (--check).
  j["has_summary"] = has_summary;
  j["has_rig"] = has_rig;
  j["metadata"] = nlohmann::ordered_json::object();
  for (const auto& [name, values] : metadata) j["metadata"][name] = values;
  j["problems"] = problems;
  return j.dump(2) + "\n";
}

std::string LogInfo::ToText() const {
  std::string s = fmt::format("{}: {:.1f} MB, {} messages, {:.3f} s ({} .. {})\n", path, file_size / 1e6, message_count, (end_ns - start_ns) * 1e-9,
                              FormatNsAsSeconds(start_ns), FormatNsAsSeconds(end_ns));
  s += fmt::format("  {} chunks, compression {}, summary {}, rig {}\n", chunk_count, compression, has_summary ? "ok" : "missing (indexed by a scan)",
                   has_rig ? "attached" : "missing");
  s += "  topics:\n";
  for (const auto& t : topics) {
    s += fmt::format("    {:<24} {:<34} {:>8} msgs {:>9.2f} Hz\n", t.topic, t.schema.empty() ? t.encoding : t.schema, t.count, t.rate_hz);
  }
  s += fmt::format("  frame sets: {} complete, {} with a camera missing, {} with a stamp mismatch{}\n", frame_sets_complete, frame_sets_incomplete,
                   frame_sets_mismatched, checked ? "" : " (by indexed log time)");
  s += fmt::format("  imu: {} samples, {} gaps{}\n", imu_samples, imu_gaps, imu_gaps ? fmt::format(" (longest {:.1f} ms)", imu_max_gap_ns * 1e-6) : "");
  s += checked ? fmt::format("  CRCs: {}\n", crc_ok ? "ok" : "MISMATCH")
               : "  CRCs: not checked (from the summary and indexes; --check reads every byte, stamps and CRCs)\n";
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

Result<RecoverSummary> RecoverLog(const std::string& in_path, const std::string& out_path, const McapWriterOptions& options, bool keep_compression) {
  OMNI_ASSIGN_OR_RETURN(const std::unique_ptr<FileSource> src, FileSource::Open(in_path));
  OMNI_RETURN_IF_ERROR(CheckOutputPath(out_path));
  const std::string tmp = out_path + ".partial";
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<FileSink> sink, FileSink::Open(tmp));
  std::unique_ptr<McapWriter> writer;
  RecoverSummary out;
  bool first_message = true;
  McapWriterOptions o = options;
  if (keep_compression) {
    // The first chunk's compression: a read that stops there (the status below only ends it).
    std::optional<Compression> found;
    const Status stop = CancelledError("first chunk found");
    Result<McapStreamSummary> pre = ReadMcapStream(*src, McapStreamOptions{false}, [&](const Record& r, const McapRecordPosition&) -> Status {
      if (auto* c = std::get_if<Chunk>(&r)) {
        Result<Compression> comp = CompressionFromMcapName(c->compression);
        if (comp.ok()) found = *comp;
        return stop;
      }
      return Status::Ok();
    });
    (void)pre;  // Its errors are the main read's to report.
    if (found) {
      o.compression = *found;
      out.compression_kept = true;
    }
  }
  out.compression = ToString(o.compression);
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
  std::string s = fmt::format("saved {} messages ({} .. {}), {} attachments, {} metadata records\n", messages_saved, FormatNsAsSeconds(saved_start_ns),
                              FormatNsAsSeconds(saved_end_ns), attachments_saved, metadata_saved);
  s += fmt::format("written with {} chunks{}\n", compression, compression_kept ? " (as the input)" : "");
  if (!anything_lost()) return s + "nothing lost\n";
  if (messages_declared >= 0) {
    s += fmt::format("the file declared {} messages: {} lost\n", messages_declared, messages_declared - static_cast<int64_t>(messages_saved));
  }
  for (const auto& l : lost) {
    s += fmt::format("lost: {} bytes at byte {} ({})", l.bytes, l.offset, l.reason);
    if (l.has_time_range) s += fmt::format(", messages from {} to {}", FormatNsAsSeconds(l.start_time), FormatNsAsSeconds(l.end_time));
    s += "\n";
  }
  return s;
}

}  // namespace omni::formats
