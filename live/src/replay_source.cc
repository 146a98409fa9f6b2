// ReplaySource: a log played as if live, paced by its clock or in lockstep.
#include "stages.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include <fmt/format.h>

#include "omni/core/file_util.h"
#include "omni/formats/feature_tracks.h"
#include "omni/formats/pointcloud_io.h"
#include "omni/recorder/mavlink.h"
#include "omni/recorder/sources.h"

namespace omni::live::internal {
namespace {

using recorder::HostNowNs;

constexpr size_t kReadAheadFrames = 40;  // Frame sets the replay reads ahead of its clock (2 s at 20 Hz).

// The reader's callbacks as source items.
template <typename Produce>
formats::LogReader::Callbacks ItemCallbacks(Produce& produce) {
  formats::LogReader::Callbacks cb;
  cb.on_imu = [&produce](const formats::ImuSample& s) {
    SourceItem it;
    it.imu = s;
    return produce(std::move(it));
  };
  cb.on_frame_set = [&produce](const formats::FrameSet& fs) {
    SourceItem it;
    it.frame = std::make_shared<const formats::FrameSet>(fs);
    return produce(std::move(it));
  };
  return cb;
}

}  // namespace

// --- ReplaySource ---

Status ReplaySource::Run(int64_t wall0, const std::function<Status(SourceItem)>& push) { return o_.lockstep ? RunLockstep(push) : RunPaced(wall0, push); }

int64_t ReplaySource::DataNow(int64_t wall0) const {
  if (o_.lockstep) return data_now_.load();
  return t_first_ + static_cast<int64_t>((HostNowNs() - wall0) * o_.rate);
}

Status ReplaySource::RunLockstep(const std::function<Status(SourceItem)>& push) {
  const auto produce = [&](SourceItem it) {
    it.available_ns = HostNowNs();
    data_now_.store(it.t_ns());
    return push(std::move(it));
  };
  const formats::LogReader::Callbacks cb = ItemCallbacks(produce);
  return reader_->Read(cb, 0, EndNs());
}

int64_t ReplaySource::Pace(int64_t wall0, int64_t t_ns) const {
  const int64_t due = wall0 + static_cast<int64_t>((t_ns - t_first_) / o_.rate);
  for (int64_t now = HostNowNs(); now < due; now = HostNowNs()) {
    if (o_.stop && o_.stop->load()) break;
    recorder::SleepUntilNs(std::min<int64_t>(due, now + 50'000'000));  // Slices: a stop is seen within 50 ms.
  }
  return std::max(due, wall0);
}

Status ReplaySource::RunPaced(int64_t wall0, const std::function<Status(SourceItem)>& push) {
  // The reader runs ahead of the replay clock on its own thread, so that a chunk's decompression
  // does not hold frames back past their time as a camera would not.
  std::mutex mu;
  std::condition_variable cv;
  std::deque<SourceItem> ahead;
  size_t ahead_frames = 0;
  bool done = false, quit = false;
  Status read = Status::Ok();
  const auto produce = [&](SourceItem it) -> Status {
    std::unique_lock<std::mutex> l(mu);
    cv.wait(l, [&] { return ahead_frames < kReadAheadFrames || quit; });
    if (quit) return CancelledError("stopped");
    ahead_frames += it.frame != nullptr;
    ahead.push_back(std::move(it));
    cv.notify_all();
    return Status::Ok();
  };
  const formats::LogReader::Callbacks cb = ItemCallbacks(produce);
  std::thread reader([&] {
    Status r = reader_->Read(cb, 0, EndNs());
    std::lock_guard<std::mutex> l(mu);
    read = r;
    done = true;
    cv.notify_all();
  });
  // The pacer: each item leaves when the replay clock reaches its stamp.
  for (;;) {
    SourceItem it;
    {
      std::unique_lock<std::mutex> l(mu);
      cv.wait(l, [&] { return !ahead.empty() || done; });
      if (ahead.empty()) break;
      it = std::move(ahead.front());
      ahead.pop_front();
      ahead_frames -= it.frame != nullptr;
      cv.notify_all();
    }
    it.available_ns = Pace(wall0, it.t_ns());
    if (!push(std::move(it)).ok()) {  // Stopped, or a stage failed (the failure latch says why).
      std::lock_guard<std::mutex> l(mu);
      quit = true;
      cv.notify_all();
      break;
    }
  }
  reader.join();
  return read;
}

}  // namespace omni::live::internal
