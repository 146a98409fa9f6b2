// libFuzzer target: arbitrary bytes through both MCAP readers and the CDR decoders of every
// message they yield. Any crash, hang, leak or sanitizer report is a bug; error returns are fine.
#include <cstddef>
#include <cstdint>
#include <string>

#include "omni/formats/mcap_reader.h"
#include "omni/formats/ros2_messages.h"

using namespace omni::formats;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  BufferSource src(std::string(reinterpret_cast<const char*>(data), size), "fuzz");
  auto decode = [](const std::string& bytes) {
    (void)ros2::Decode<ros2::Image>(bytes);
    (void)ros2::Decode<ros2::Imu>(bytes);
    (void)ros2::Decode<ros2::PointCloud2>(bytes);
    (void)ros2::Decode<ros2::Odometry>(bytes);
  };
  (void)ReadMcapStream(src, McapStreamOptions{}, [&](const mcap::Record& r, const McapRecordPosition&) {
    if (const auto* m = std::get_if<mcap::Message>(&r)) decode(m->data);
    return omni::Status::Ok();
  });
  auto reader = McapIndexedReader::Open(&src);
  if (reader.ok()) {
    (void)(*reader)->ReadMessages({}, [&](const mcap::Channel&, const mcap::Message& m) {
      decode(m.data);
      return omni::Status::Ok();
    });
    for (const auto& a : (*reader)->attachment_indexes()) (void)(*reader)->ReadAttachment(a);
    for (const auto& m : (*reader)->metadata_indexes()) (void)(*reader)->ReadMetadata(m);
  }
  return 0;
}
