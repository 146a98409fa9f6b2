// DepthStage: Omni-Depth on the newest posed frame set, the world map, its snapshots and files.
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

using recorder::HostNowNs;

// --- DepthStage ---

Result<std::unique_ptr<DepthStage>> DepthStage::Create(const Rig& rig, const LiveOptions& o, ResultsWriter* results, FailureLatch* failure) {
  std::unique_ptr<DepthStage> d(new DepthStage(o, results, failure));
  OMNI_ASSIGN_OR_RETURN(d->kernel_, depth::DepthEstimator::Create(rig, o.depth_config.depth));
  OMNI_ASSIGN_OR_RETURN(d->world_, depth::WorldMap::Create(o.depth_config.mapping, /*cloud=*/true, !o.out_octomap.empty()));
  d->map_period_ns_ = static_cast<int64_t>(o.map_interval_s * 1e9);
  d->next_map_ns_ = HostNowNs() + d->map_period_ns_;
  failure->WakeOnFailure(&d->mu_, &d->cv_);
  return d;
}

DepthStage::~DepthStage() { Finish(); }

void DepthStage::Offer(DepthJob job) {
  std::lock_guard<std::mutex> l(mu_);
  if (slot_) ++dropped_;  // Depth is still on an older frame set: this one replaces the waiting one.
  slot_ = std::move(job);
  cv_.notify_one();
}

void DepthStage::Start() {
  thread_ = std::thread([this] { Run(); });
}

void DepthStage::Run() {
  // Depth yields to VIO: a lower priority for this thread and the pair workers it starts (Linux
  // threads inherit the nice value of their creator).
  setpriority(PRIO_PROCESS, static_cast<id_t>(gettid()), 10);
  for (;;) {
    DepthJob job;
    {
      std::unique_lock<std::mutex> l(mu_);
      cv_.wait(l, [&] { return slot_ || done_ || failure_->failed(); });
      if (!slot_ || failure_->failed()) return;
      job = std::move(*slot_);
      slot_.reset();
    }
    if (Status s = Step(job); !s.ok()) {
      failure_->Set(s, "depth");
      return;
    }
  }
}

Status DepthStage::RunWaiting() {
  std::optional<DepthJob> job;
  {
    std::lock_guard<std::mutex> l(mu_);
    job.swap(slot_);
  }
  return job ? Step(*job) : Status::Ok();
}

void DepthStage::Finish() {
  {
    std::lock_guard<std::mutex> l(mu_);
    done_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

Status DepthStage::Step(const DepthJob& job) {
  OMNI_ASSIGN_OR_RETURN(depth::DepthFrame frame, kernel_->Process(*job.frame));
  world_->Add(&frame, kernel_->pairs(), job.T_world_body);
  if (map_period_ns_ > 0 && HostNowNs() >= next_map_ns_) {
    next_map_ns_ = HostNowNs() + map_period_ns_;
    OMNI_RETURN_IF_ERROR(WriteSnapshot(job.frame->t_ns));
  }
  const size_t cloud_bytes = frame.points_body.size() * 16;
  auto cloud = std::make_shared<const depth::DepthFrame>(std::move(frame));
  OMNI_RETURN_IF_ERROR(results_->Write(cloud_bytes, [t = job.frame->t_ns, cloud](formats::LogWriter* w) {
    return w->WritePointCloud(formats::kDepthPointsTopic, t, cloud->points_body, cloud->pair_of_point, "pair", "imu");
  }));
  std::lock_guard<std::mutex> l(mu_);
  ++frames_;
  latency_.Add((HostNowNs() - job.available_ns) * 1e-6);
  return Status::Ok();
}

// The map as it grows (after a fusion): the world cloud into the results, the files replaced
// whole (written beside, then renamed: a reader never sees half a file).
Status DepthStage::WriteSnapshot(int64_t t_ns) {
  auto cloud = std::make_shared<const formats::PointCloud>(world_->Cloud());
  OMNI_RETURN_IF_ERROR(results_->Write(cloud->points.size() * 12, [t_ns, cloud](formats::LogWriter* w) {
    return w->WritePointCloud(formats::kMapPointsTopic, t_ns, cloud->points, {}, "", "world");
  }));
  OMNI_RETURN_IF_ERROR(WriteMapFiles(*cloud));
  std::lock_guard<std::mutex> l(mu_);
  ++map_updates_;
  return Status::Ok();
}

Status DepthStage::WriteMapFiles(const formats::PointCloud& cloud) {
  if (!o_.out_cloud.empty())
    OMNI_RETURN_IF_ERROR(ReplaceFileAtomically(o_.out_cloud, [&](const std::string& f) { return formats::WritePointCloud(f, cloud); }));
  if (const depth::OccupancyMap* octomap = world_->octomap()) {
    OMNI_RETURN_IF_ERROR(ReplaceFileAtomically(o_.out_octomap, [&](const std::string& f) { return octomap->WriteBinary(f); }));
  }
  return Status::Ok();
}

DepthStage::Figures DepthStage::TakeFigures() {
  std::lock_guard<std::mutex> l(mu_);
  return {frames_, dropped_, latency_.Window()};
}

void DepthStage::Count(LiveSummary* sum) {
  std::lock_guard<std::mutex> l(mu_);
  sum->depth_frames = frames_;
  sum->depth_dropped = dropped_;
  sum->map_updates = map_updates_;
  sum->depth_latency = latency_.All();
}

Status DepthStage::Close(double wall_s, LiveSummary* sum) {
  Count(sum);
  sum->depth_hz = wall_s > 0 ? sum->depth_frames / wall_s : 0;
  const formats::PointCloud cloud = world_->Cloud();
  sum->cloud_points = cloud.points.size();
  OMNI_RETURN_IF_ERROR(WriteMapFiles(cloud));
  if (const depth::OccupancyMap* octomap = world_->octomap()) sum->octomap_leaves = octomap->num_leaves(), sum->octomap_occupied = octomap->num_occupied();
  return Status::Ok();
}

}  // namespace omni::live::internal
