#include "omni/depth/batch_depth.h"

#include <filesystem>

#include <fmt/format.h>

#include "omni/core/file_util.h"
#include "omni/core/logging.h"
#include "omni/formats/pointcloud_io.h"
#include "omni/formats/scene_messages.h"
#include "omni/formats/trajectory_io.h"

namespace omni::depth {

Status DepthConfig::Validate() const {
  OMNI_RETURN_IF_ERROR(depth.Validate());
  return mapping.Validate();
}

std::string BatchDepthSummary::BriefReport() const {
  std::string s = fmt::format("frame sets: {} in the log, {} processed, {} skipped (incomplete), {} skipped (no pose)\n", frame_sets, processed,
                              skipped_incomplete, skipped_no_pose);
  s += fmt::format("backend: {}\n", backend);
  s += "pair   baseline   frames   valid pixels   points\n";
  for (const PairSummary& p : pairs) {
    s += fmt::format("{:<6} {:6.3f} m  {:7d}   {:11.1f}%  {:8}\n", p.name, p.baseline_m, p.frames, 100 * p.mean_valid_fraction, p.points);
  }
  s += fmt::format("time per pair: remap {:.2f} ms, disparity {:.2f} ms, cloud {:.2f} ms; per frame set {:.1f} ms ({:.1f} Hz)\n", mean_remap_ms,
                   mean_disparity_ms, mean_cloud_ms, mean_frame_ms, mean_frame_ms > 0 ? 1000 / mean_frame_ms : 0.0);
  if (world_points) s += fmt::format("world cloud: {} points\n", world_points);
  if (octomap_leaves) s += fmt::format("octomap: {} leaves, {} occupied\n", octomap_leaves, octomap_occupied);
  if (skipped.count) s += skipped.Summary() + "\n";
  return s;
}

namespace {

// What RunBatchDepth checks before any work.
Status CheckBatchDepthOptions(const BatchDepthOptions& o) {
  OMNI_RETURN_IF_ERROR(o.config.Validate());
  if (o.every < 1) return InvalidArgumentError("--every must be >= 1");
  const bool need_poses = !o.out_cloud.empty() || !o.octomap_path.empty();
  if (!o.poses_path.empty() && !o.poses_topic.empty()) return InvalidArgumentError("give --poses or --poses-topic, not both");
  if (need_poses && o.poses_path.empty() && o.poses_topic.empty()) {
    return InvalidArgumentError("--out-cloud and --octomap need poses: --poses TRAJ or --poses-topic TOPIC");
  }
  if (o.out_cloud.empty() && o.octomap_path.empty() && o.depth_dir.empty() && o.out_log.empty()) {
    return InvalidArgumentError("nothing to write: give --out-cloud, --octomap, --depth-dir or --out-log");
  }
  return CheckOutputPaths({o.out_cloud, o.octomap_path, o.out_log});  // Before the work, not after it.
}

// The poses to fuse with: --poses' trajectory or the log's --poses-topic (a pass of its own),
// sorted by stamp (interpolation needs increasing stamps: the first of a repeated stamp kept).
Result<std::vector<formats::StampedPose>> ReadPoses(const BatchDepthOptions& o, formats::LogReader& reader, formats::SkippedMessages* skipped) {
  std::vector<formats::StampedPose> poses;
  if (!o.poses_path.empty()) {
    OMNI_ASSIGN_OR_RETURN(poses, formats::ReadTrajectory(o.poses_path));
  } else if (!o.poses_topic.empty()) {
    formats::LogReader::Callbacks cb;
    cb.skipped = skipped;
    cb.on_pose = [&](const std::string& topic, const formats::StampedPose& p) {
      if (topic == o.poses_topic) poses.push_back(p);
      return Status::Ok();
    };
    OMNI_RETURN_IF_ERROR(reader.Read(cb));
    if (poses.empty()) return NotFoundError(o.log_path + ": no poses on topic '" + o.poses_topic + "'");
  }
  if (const size_t dropped = formats::SortByStamp(&poses)) LogWarning("poses: {} repeated stamps dropped", dropped);
  return poses;
}

// One pass over the log's frame sets: stereo on each (every `every`-th), its pairs' figures, the
// depth images and the results log written, the cloud fused with the pose at the images' time.
class DepthRun {
 public:
  DepthRun(const BatchDepthOptions& o, const Rig& rig, const std::vector<formats::StampedPose>& poses, DepthEstimator* estimator, WorldMap* world,
           formats::LogWriter* out_log, BatchDepthSummary* sum)
      : o_(o),
        poses_(poses),
        estimator_(estimator),
        world_(world),
        out_log_(out_log),
        sum_(sum),
        need_poses_(!o.out_cloud.empty() || !o.octomap_path.empty()),
        imu_lag_ns_(rig.num_cameras() ? std::llround(rig.cameras.front().timeshift_cam_imu_s * 1e9) : 0) {}

  Status OnFrameSet(const formats::FrameSet& fs, int64_t t_first, int64_t t_last) {
    const int index = sum_->frame_sets++;
    if (o_.progress) o_.progress(fs.t_ns - t_first, t_last - t_first);
    last_t_ns_ = fs.t_ns;
    if (index % o_.every != 0) return Status::Ok();
    if (fs.integrity == formats::FrameSet::Integrity::kMismatched) {
      ++sum_->skipped_incomplete;
      return Status::Ok();
    }
    std::optional<SE3> T_world_body;
    if (!poses_.empty()) {
      // Trajectories are on the IMU clock: the images' time there is the stamp plus the timeshift.
      T_world_body = formats::InterpolatePose(poses_, fs.t_ns + imu_lag_ns_);
      if (!T_world_body && need_poses_) {
        ++sum_->skipped_no_pose;
        return Status::Ok();
      }
    }
    OMNI_ASSIGN_OR_RETURN(DepthFrame frame, estimator_->Process(fs));
    OMNI_ASSIGN_OR_RETURN(const bool any, TallyPairs(fs.t_ns, frame));
    if (!any) {
      ++sum_->skipped_incomplete;
      return Status::Ok();
    }
    if (out_log_ && T_world_body) {  // Where the body was: the cloud's place in the world (a 3D view).
      OMNI_RETURN_IF_ERROR(out_log_->WriteTransform(formats::kTfTopic, fs.t_ns, formats::kWorldFrame, formats::kImuFrame, *T_world_body));
    }
    if (out_log_) OMNI_RETURN_IF_ERROR(out_log_->WritePointCloud(formats::kDepthPointsTopic, fs.t_ns, frame.points_body, frame.pair_of_point, "pair", "imu"));
    if (T_world_body) world_->Add(&frame, estimator_->pairs(), *T_world_body);
    ++sum_->processed;
    wall_ += frame.wall_ms;
    return Status::Ok();
  }

  // The means over the run.
  void Finish() {
    if (pair_runs_) sum_->mean_remap_ms = remap_ / pair_runs_, sum_->mean_disparity_ms = disparity_ / pair_runs_, sum_->mean_cloud_ms = cloud_ / pair_runs_;
    sum_->mean_frame_ms = wall_ / sum_->processed;
  }
  int64_t last_t_ns() const { return last_t_ns_; }

 private:
  // Each computed pair's figures and depth image; whether any pair was computed.
  Result<bool> TallyPairs(int64_t t_ns, const DepthFrame& frame) {
    bool any = false;
    for (size_t k = 0; k < frame.pairs.size(); ++k) {
      const PairResult& pr = frame.pairs[k];
      if (!pr.computed) continue;
      any = true;
      PairSummary& ps = sum_->pairs[k];
      ps.mean_valid_fraction += (pr.valid_fraction - ps.mean_valid_fraction) / ++ps.frames;
      ps.points += pr.points_body.size();
      remap_ += pr.remap_ms, disparity_ += pr.disparity_ms, cloud_ += pr.cloud_ms, ++pair_runs_;
      if (!o_.depth_dir.empty()) {
        formats::DepthImage di;
        di.width = pr.depth.cols;
        di.height = pr.depth.rows;
        di.depth.assign(pr.depth.begin<float>(), pr.depth.end<float>());
        const auto path = std::filesystem::path(o_.depth_dir) / ("pair_" + estimator_->pairs()[k].Name()) / (std::to_string(t_ns) + ".exr");
        OMNI_RETURN_IF_ERROR(formats::WriteDepthExr(path.string(), di));
      }
    }
    return any;
  }

  const BatchDepthOptions& o_;
  const std::vector<formats::StampedPose>& poses_;
  DepthEstimator* estimator_;
  WorldMap* world_;
  formats::LogWriter* out_log_;
  BatchDepthSummary* sum_;
  const bool need_poses_;
  const int64_t imu_lag_ns_;
  int64_t last_t_ns_ = 0;
  double remap_ = 0, disparity_ = 0, cloud_ = 0, wall_ = 0;
  int pair_runs_ = 0;
};

// The fused cloud, the OctoMap and the results log's end (the world cloud once, the metadata).
Status WriteOutputs(const BatchDepthOptions& o, WorldMap* world, formats::LogWriter* out_log, int64_t last_t_ns, BatchDepthSummary* sum) {
  if (!o.out_cloud.empty()) {
    formats::PointCloud c = world->Cloud();
    sum->world_points = c.size();
    OMNI_RETURN_IF_ERROR(formats::WritePointCloud(o.out_cloud, c, o.cloud_format));
    if (out_log) {  // The fused world cloud, once, at the end (live's /map/points as it grows).
      OMNI_RETURN_IF_ERROR(out_log->WritePointCloud(formats::kMapPointsTopic, last_t_ns, c.points, {}, "", formats::kWorldFrame));
    }
  }
  if (const OccupancyMap* octomap = world->octomap()) {
    sum->octomap_leaves = octomap->num_leaves();
    sum->octomap_occupied = octomap->num_occupied();
    OMNI_RETURN_IF_ERROR(octomap->WriteBinary(o.octomap_path));
  }
  if (out_log) {
    OMNI_RETURN_IF_ERROR(out_log->WriteMetadata("omni_depth", {{"backend", sum->backend}, {"source", o.log_path}}));
    OMNI_RETURN_IF_ERROR(out_log->Close());
  }
  return Status::Ok();
}

}  // namespace

Result<BatchDepthSummary> RunBatchDepth(const BatchDepthOptions& o) {
  OMNI_RETURN_IF_ERROR(CheckBatchDepthOptions(o));
  formats::LogReaderOptions read_options;
  read_options.strict = o.strict;
  OMNI_ASSIGN_OR_RETURN(auto reader, formats::LogReader::Open(o.log_path, read_options));
  OMNI_RETURN_IF_ERROR(formats::CheckLogIntact(*reader, o.log_path, o.allow_damaged));
  if (!reader->rig().ok()) return reader->rig().status();
  const Rig& rig = *reader->rig();
  OMNI_RETURN_IF_ERROR(CheckRigExtrinsics(rig, o.log_path + " (its rig)", o.strict));
  formats::SkippedMessages pose_skipped;  // The poses pass's (a --poses-topic of the log).
  OMNI_ASSIGN_OR_RETURN(const std::vector<formats::StampedPose> poses, ReadPoses(o, *reader, &pose_skipped));

  OMNI_ASSIGN_OR_RETURN(auto estimator, DepthEstimator::Create(rig, o.config.depth));
  const auto& pairs = estimator->pairs();
  // Fusion (and the OctoMap) on its own thread: the next frame set's stereo runs beside it.
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<WorldMap> world, WorldMap::Create(o.config.mapping, !o.out_cloud.empty(), !o.octomap_path.empty()));
  std::unique_ptr<formats::LogWriter> out_log;
  if (!o.out_log.empty()) {
    OMNI_ASSIGN_OR_RETURN(out_log, formats::LogWriter::Create(o.out_log, rig));
  }
  if (!o.depth_dir.empty()) {
    for (const auto& p : pairs) {
      std::error_code ec;
      std::filesystem::create_directories(std::filesystem::path(o.depth_dir) / ("pair_" + p.Name()), ec);
      if (ec) return IoError("cannot create '" + o.depth_dir + "': " + ec.message());
    }
  }

  BatchDepthSummary sum;
  sum.skipped = pose_skipped;
  sum.backend = o.config.depth.backend;
  sum.pairs.resize(pairs.size());
  for (size_t k = 0; k < pairs.size(); ++k) sum.pairs[k].name = pairs[k].Name(), sum.pairs[k].baseline_m = pairs[k].baseline_m;
  int64_t t_first = 0, t_last = 0;
  if (const auto& st = reader->mcap().statistics()) t_first = static_cast<int64_t>(st->message_start_time), t_last = static_cast<int64_t>(st->message_end_time);
  DepthRun run(o, rig, poses, estimator.get(), world.get(), out_log.get(), &sum);
  formats::LogReader::Callbacks cb;
  cb.skipped = &sum.skipped;
  cb.on_frame_set = [&](const formats::FrameSet& fs) { return run.OnFrameSet(fs, t_first, t_last); };
  OMNI_RETURN_IF_ERROR(reader->Read(cb));
  if (sum.processed == 0) return FailedPreconditionError(o.log_path + ": no frame set could be processed (" + std::to_string(sum.frame_sets) + " in the log)");
  run.Finish();
  OMNI_RETURN_IF_ERROR(WriteOutputs(o, world.get(), out_log.get(), run.last_t_ns(), &sum));
  return sum;
}

}  // namespace omni::depth
