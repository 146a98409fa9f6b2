#pragma once
// The feature-track messages of a log (/vio/tracks, /sim/tracks) decoded, for tests that link
// omni::formats. A message that does not decode is a test failure.
#include <gtest/gtest.h>

#include <functional>
#include <string>
#include <vector>

#include "omni/formats/feature_tracks.h"
#include "omni/formats/log.h"
#include "omni/formats/ros2_messages.h"

namespace omni::testing {

// Calls fn(stamp_ns, points) for each message on `topic`, in log order; false where the read failed.
inline bool ForEachTrackMessage(const formats::LogReader& log, const std::string& topic,
                                const std::function<void(int64_t, const std::vector<formats::TrackPoint>&)>& fn) {
  formats::McapIndexedReader::MessageFilter filter;
  filter.topics = {topic};
  const Status s = log.mcap().ReadMessages(filter, [&](const formats::mcap::Channel&, const formats::mcap::Message& m) {
    auto pc = formats::ros2::Decode<formats::ros2::PointCloud2>(m.data);
    EXPECT_TRUE(pc.ok()) << pc.status().ToString();
    if (!pc.ok()) return Status::Ok();
    auto points = formats::DecodeTracks(*pc);
    EXPECT_TRUE(points.ok()) << points.status().ToString();
    if (points.ok()) fn(formats::ros2::TimeToNs(pc->header.stamp), *points);
    return Status::Ok();
  });
  EXPECT_TRUE(s.ok()) << s.ToString();
  return s.ok();
}

}  // namespace omni::testing
