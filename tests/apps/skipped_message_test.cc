// One undecodable image in an otherwise good flight (the MCAP record and its chunk's CRC intact,
// the CDR payload garbage, as a damaged or foreign writer leaves it): omni vio and omni depth
// process the rest and their summaries name the skipped message; --strict stops at it.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include <fmt/format.h>

#include "omni/formats/io.h"
#include "omni/formats/mcap_reader.h"
#include "omni/formats/mcap_writer.h"
#include "test_data.h"

namespace omni {
namespace {

std::string RunOmni(const std::string& args, int* rc) {
  std::string out;
  *rc = testing::RunCommand(std::string(OMNI_BINARY) + " " + args, &out);
  return out;
}

// Copies an MCAP log record by record (schemas, channels, messages in log-time order,
// attachments, metadata), the n-th message of `topic` with `payload` instead of its own.
// Returns that message's log time.
Result<uint64_t> CopyReplacingMessage(const std::string& in, const std::string& out, const std::string& topic, int n,
                                      const std::string& payload) {
  OMNI_ASSIGN_OR_RETURN(auto src, formats::FileSource::Open(in));
  OMNI_ASSIGN_OR_RETURN(auto reader, formats::McapIndexedReader::Open(src.get()));
  OMNI_ASSIGN_OR_RETURN(auto sink, formats::FileSink::Open(out));
  formats::McapWriter w(sink.get(), formats::McapWriterOptions{});
  OMNI_RETURN_IF_ERROR(w.Open());
  for (const auto& [id, s] : reader->schemas()) OMNI_RETURN_IF_ERROR(w.AddSchema(s));
  for (const auto& [id, c] : reader->channels()) OMNI_RETURN_IF_ERROR(w.AddChannel(c));
  int seen = 0;
  uint64_t replaced = 0;
  OMNI_RETURN_IF_ERROR(reader->ReadMessages({}, [&](const formats::mcap::Channel& c, const formats::mcap::Message& m) -> Status {
    formats::mcap::Message copy = m;
    if (c.topic == topic && seen++ == n) {
      copy.data = payload;
      replaced = m.log_time;
    }
    return w.WriteMessage(copy);
  }));
  for (const auto& a : reader->attachment_indexes()) {
    OMNI_ASSIGN_OR_RETURN(formats::mcap::Attachment att, reader->ReadAttachment(a));
    att.crc = 0;
    OMNI_RETURN_IF_ERROR(w.WriteAttachment(att));
  }
  for (const auto& mi : reader->metadata_indexes()) {
    OMNI_ASSIGN_OR_RETURN(formats::mcap::Metadata md, reader->ReadMetadata(mi));
    OMNI_RETURN_IF_ERROR(w.WriteMetadata(md));
  }
  OMNI_RETURN_IF_ERROR(w.Close());
  OMNI_RETURN_IF_ERROR(sink->Close());
  if (replaced == 0) return NotFoundError(fmt::format("{}: fewer than {} messages on {}", in, n + 1, topic));
  return replaced;
}

TEST(SkippedMessage, VioAndDepthProcessTheRestAndNameIt) {
  const std::string dir = testing::MakeTempDir();
  int rc = 0;
  std::string out = RunOmni(fmt::format("sim --scenario circle --duration 6 --resolution 320x180 --seed 5 --out {0}/good.mcap --gt-tum {0}/gt.tum", dir), &rc);
  ASSERT_EQ(rc, 0) << out;
  // Frame set 40 of 121: camera 2's image is twelve bytes of nothing a CDR Image decodes from.
  Result<uint64_t> t = CopyReplacingMessage(dir + "/good.mcap", dir + "/bad.mcap", "/cam2/image_raw", 40, std::string("\x00\x01\x00\x00garbage!", 12));
  ASSERT_TRUE(t.ok()) << t.status().ToString();
  const std::string where = "/cam2/image_raw at log time " + std::to_string(*t / 1000000000) + ".";

  out = RunOmni(fmt::format("vio {0}/bad.mcap --out {0}/bad.tum", dir), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("1 message skipped"), std::string::npos) << out;
  EXPECT_NE(out.find(where), std::string::npos) << "the summary should name " << where << ":\n" << out;
  out = RunOmni(fmt::format("vio {0}/good.mcap --out {0}/good.tum", dir), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_EQ(out.find("skipped (did not decode"), std::string::npos) << out;
  // Every frame set still gives a pose (the damaged one from three cameras).
  auto lines = [](const std::string& path) {
    std::string text;
    EXPECT_EQ(testing::RunCommand("grep -vc '^#' " + path, &text), 0);
    return std::stoi(text);
  };
  EXPECT_EQ(lines(dir + "/bad.tum"), lines(dir + "/good.tum"));
  out = RunOmni(fmt::format("eval ate --ref {0}/gt.tum --est {0}/bad.tum --json {0}/ate.json", dir), &rc);
  EXPECT_EQ(rc, 0) << out;

  out = RunOmni(fmt::format("vio {0}/bad.mcap --out {0}/strict.tum --strict", dir), &rc);
  EXPECT_NE(rc, 0) << out;
  EXPECT_NE(out.find(where), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(dir + "/strict.tum"));

  out = RunOmni(fmt::format("depth {0}/bad.mcap --poses {0}/gt.tum --out-cloud {0}/c.ply --every 10", dir), &rc);
  ASSERT_EQ(rc, 0) << out;
  EXPECT_NE(out.find("1 message skipped"), std::string::npos) << out;
  EXPECT_NE(out.find(where), std::string::npos) << out;
  EXPECT_TRUE(std::filesystem::exists(dir + "/c.ply"));
  out = RunOmni(fmt::format("depth {0}/bad.mcap --poses {0}/gt.tum --out-cloud {0}/strict.ply --strict", dir), &rc);
  EXPECT_NE(rc, 0) << out;
  EXPECT_NE(out.find(where), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(dir + "/strict.ply"));
}

}  // namespace
}  // namespace omni
