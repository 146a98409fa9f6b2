#include "omni/calibration/detections.h"

#include <fmt/format.h>
#include <sys/stat.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <deque>
#include <limits>
#include <mutex>
#include <thread>

#include "omni/calibration/intrinsics.h"
#include "omni/core/file_util.h"
#include "omni/formats/grey_image.h"
#include "omni/formats/log.h"

namespace omni::calibration {
namespace {

Status FileKey(const std::string& path, uint64_t* size, int64_t* mtime_ns) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) return NotFoundError(path + ": cannot stat the log");
  *size = static_cast<uint64_t>(st.st_size);
  *mtime_ns = static_cast<int64_t>(st.st_mtim.tv_sec) * 1'000'000'000 + st.st_mtim.tv_nsec;
  return Status::Ok();
}

}  // namespace

Status DetectOptions::Validate() const {
  OMNI_RETURN_IF_ERROR(detector.Validate());
  if (every_nth < 1) return InvalidArgumentError("every_nth must be >= 1");
  if (threads < 0) return InvalidArgumentError("threads must be >= 0");
  for (int c : cameras)
    if (c < 0) return InvalidArgumentError(fmt::format("camera index {} must be >= 0", c));
  return Status::Ok();
}

std::string DescribeDetector(const DetectorOptions& o) {
  return fmt::format("shrink {} half-resolution {} contrast {} correction {} border {} completion {} min_tags {} neighbour {} every", o.max_shrink_px,
                     o.half_resolution_passes, o.min_contrast, o.max_correction_rate, o.max_border_errors, o.complete_grid, o.min_tags, o.max_neighbour_error);
}

int RecordingDetections::Entry(int camera) const {
  for (size_t i = 0; i < cameras.size(); ++i)
    if (cameras[i] == camera) return static_cast<int>(i);
  return -1;
}

std::string RecordingDetections::Summary() const {
  std::string s;
  std::vector<std::string> advice;
  const double span_s = t_ns.size() > 1 ? (t_ns.back() - t_ns.front()) * 1e-9 : 0.0;
  for (size_t e = 0; e < cameras.size(); ++e) {
    int seen = 0, tags = 0;
    size_t corners = 0;
    // Coverage: the cells of a kCoverageGrid x kCoverageGrid grid over the image that hold a corner.
    std::vector<bool> covered(kCoverageGrid * kCoverageGrid, false);
    const int w = e < widths.size() ? widths[e] : 0, h = e < heights.size() ? heights[e] : 0;
    for (const TargetObservation& v : views[e]) {
      if (v.empty()) continue;
      ++seen;
      tags += v.tags;
      corners += v.ids.size();
      if (w <= 0 || h <= 0) continue;
      for (const Eigen::Vector2d& c : v.corners) {
        const int gx = std::clamp(static_cast<int>(c.x() * kCoverageGrid / w), 0, kCoverageGrid - 1);
        const int gy = std::clamp(static_cast<int>(c.y() * kCoverageGrid / h), 0, kCoverageGrid - 1);
        covered[gy * kCoverageGrid + gx] = true;
      }
    }
    const double coverage = static_cast<double>(std::count(covered.begin(), covered.end(), true)) / covered.size();
    s += fmt::format("cam{}: target in {} of {} frame sets ({:.1f} tags, {:.0f} corners per view), corners over {:.0f}% of the image\n", cameras[e], seen,
                     t_ns.size(), seen ? static_cast<double>(tags) / seen : 0.0, seen ? static_cast<double>(corners) / seen : 0.0, 100 * coverage);
    if (seen < kAdviseMinViews) {
      advice.push_back(
          fmt::format("cam{} saw the target in {} frame sets only: record longer, turning the rig so that cam{} faces the target for "
                      "~10 s (a slow full turn takes ~60 s for four cameras)",
                      cameras[e], seen, cameras[e]));
    } else if (coverage < kAdviseMinCoverage) {
      advice.push_back(
          fmt::format("cam{}'s corners cover {:.0f}% of its image: move the target (or the rig) so that it reaches the image's borders "
                      "and corners too (a fisheye's distortion is decided there)",
                      cameras[e], 100 * coverage));
    }
  }
  if (frame_sets_without_image > 0) s += fmt::format("{} frame sets missed an image\n", frame_sets_without_image);
  if (!advice.empty()) {
    s += fmt::format("to record more of ({:.0f} s recorded):\n", span_s);
    for (const std::string& a : advice) s += "  " + a + "\n";
  }
  return s;
}

Status RecordingDetections::Save(const std::string& path) const {
  nlohmann::json j;
  j["format"] = "omnikit-target-detections-1";
  j["log"] = log;
  j["log_size"] = log_size;
  j["log_mtime_ns"] = log_mtime_ns;
  j["target"] = target;
  j["detector"] = detector;
  j["cameras"] = cameras;
  j["widths"] = widths;
  j["heights"] = heights;
  j["t_ns"] = t_ns;
  j["frame_sets_without_image"] = frame_sets_without_image;
  nlohmann::json cams = nlohmann::json::array();
  for (size_t e = 0; e < cameras.size(); ++e) {
    nlohmann::json frames = nlohmann::json::array();
    for (const TargetObservation& v : views[e]) {
      // Per view: [tags, tags by completion, [id, u, v, id, u, v, ...]] (pixels to 1e-4).
      nlohmann::json flat = nlohmann::json::array();
      for (size_t i = 0; i < v.ids.size(); ++i) {
        flat.push_back(v.ids[i]);
        flat.push_back(std::round(v.corners[i].x() * 1e4) / 1e4);
        flat.push_back(std::round(v.corners[i].y() * 1e4) / 1e4);
      }
      frames.push_back({v.tags, v.tags_from_completion, flat});
    }
    cams.push_back(frames);
  }
  j["views"] = cams;
  return WriteFileAtomically(path, j.dump());
}

Result<RecordingDetections> RecordingDetections::Load(const std::string& path) {
  OMNI_ASSIGN_OR_RETURN(const std::string text, ReadFileToString(path));
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object() || j.value("format", "") != "omnikit-target-detections-1") {
    return ParseError(path + ": not an OmniKit target-detections file");
  }
  RecordingDetections d;
  try {
    d.log = j.at("log").get<std::string>();
    d.log_size = j.at("log_size").get<uint64_t>();
    d.log_mtime_ns = j.at("log_mtime_ns").get<int64_t>();
    d.target = j.at("target").get<std::string>();
    d.detector = j.at("detector").get<std::string>();
    d.cameras = j.at("cameras").get<std::vector<int>>();
    d.widths = j.at("widths").get<std::vector<int>>();
    d.heights = j.at("heights").get<std::vector<int>>();
    d.t_ns = j.at("t_ns").get<std::vector<int64_t>>();
    d.frame_sets_without_image = j.at("frame_sets_without_image").get<int>();
    const nlohmann::json& cams = j.at("views");
    if (!cams.is_array() || cams.size() != d.cameras.size() || d.widths.size() != d.cameras.size() || d.heights.size() != d.cameras.size()) {
      return ParseError(path + ": the per-camera arrays disagree in length");
    }
    for (const nlohmann::json& frames : cams) {
      if (!frames.is_array() || frames.size() != d.t_ns.size()) return ParseError(path + ": a camera's views do not match the frame sets");
      std::vector<TargetObservation> views;
      for (const nlohmann::json& f : frames) {
        TargetObservation v;
        v.tags = f.at(0).get<int>();
        v.tags_from_completion = f.at(1).get<int>();
        const nlohmann::json& flat = f.at(2);
        if (flat.size() % 3 != 0) return ParseError(path + ": a view's corner list is not (id, u, v) triples");
        for (size_t i = 0; i < flat.size(); i += 3) {
          v.ids.push_back(flat[i].get<int>());
          v.corners.emplace_back(flat[i + 1].get<double>(), flat[i + 2].get<double>());
        }
        views.push_back(std::move(v));
      }
      d.views.push_back(std::move(views));
    }
  } catch (const nlohmann::json::exception& e) {
    return ParseError(fmt::format("{}: {}", path, e.what()));
  }
  return d;
}

Result<RecordingDetections> LoadMatchingDetections(const std::string& cache, const std::string& log, const CalibrationTarget& target,
                                                   const DetectOptions& options) {
  struct stat st;
  if (::stat(cache.c_str(), &st) != 0) return NotFoundError(cache + ": no cached detections");
  OMNI_ASSIGN_OR_RETURN(RecordingDetections d, RecordingDetections::Load(cache));
  uint64_t size = 0;
  int64_t mtime = 0;
  OMNI_RETURN_IF_ERROR(FileKey(log, &size, &mtime));
  if (d.log_size != size || d.log_mtime_ns != mtime) return NotFoundError(cache + ": made from another version of the log");
  if (d.target != target.Summary()) return NotFoundError(cache + ": made for another target (" + d.target + ")");
  if (d.detector != DescribeDetector(options.detector) + std::to_string(options.every_nth)) return NotFoundError(cache + ": made with other detector options");
  if (!options.cameras.empty() && d.cameras != options.cameras) return NotFoundError(cache + ": made for other cameras");
  return d;
}

namespace {

// Reads the log's frame sets on this thread and hands every image of the listed cameras to
// `work(frame, entry, grey)` on `threads` workers (bounded queue between). `on_set(t_ns, images
// present per entry)` runs on this thread, in order, before the set's images are handed out.
Status ForEachImage(const std::string& log, const std::vector<int>& cameras, int every_nth, int threads_opt,
                    const std::function<void(int64_t t_ns, const std::vector<const formats::CameraImage*>& images)>& on_set,
                    const std::function<Status(size_t frame, int entry, const cv::Mat& grey)>& work,
                    const std::function<void(int64_t done, int64_t total)>& progress) {
  OMNI_ASSIGN_OR_RETURN(std::unique_ptr<formats::LogReader> reader, formats::LogReader::Open(log));
  int64_t total = 0;
  if (reader->mcap().statistics()) {
    // For the progress only: the first camera's image count (each frame set has one at most).
    const auto& st = *reader->mcap().statistics();
    for (const auto& [id, ch] : reader->mcap().channels()) {
      auto n = st.channel_message_counts.find(id);
      if (ch.topic == formats::CameraTopic(cameras.empty() ? 0 : cameras.front()) && n != st.channel_message_counts.end())
        total = static_cast<int64_t>(n->second);
    }
  }
  struct Job {
    size_t frame;
    int entry;
    std::shared_ptr<const formats::FrameSet> set;
    int camera;
  };
  std::mutex mu;
  std::condition_variable cv_jobs, cv_space;
  std::deque<Job> jobs;
  bool closed = false;
  Status worker_error;
  const int threads = threads_opt > 0 ? threads_opt : std::max(1u, std::thread::hardware_concurrency());
  const size_t max_queue = static_cast<size_t>(4 * threads);
  std::vector<std::thread> workers;
  for (int w = 0; w < threads; ++w) {
    workers.emplace_back([&] {
      for (;;) {
        Job job;
        {
          std::unique_lock<std::mutex> lock(mu);
          cv_jobs.wait(lock, [&] { return closed || !jobs.empty(); });
          if (jobs.empty()) return;
          job = std::move(jobs.front());
          jobs.pop_front();
        }
        cv_space.notify_one();
        Result<cv::Mat> grey = formats::GreyImage(*job.set->images[job.camera]);
        Status st = grey.ok() ? work(job.frame, job.entry, *grey) : grey.status();
        if (!st.ok()) {
          std::lock_guard<std::mutex> lock(mu);
          if (worker_error.ok()) worker_error = st.WithContext(fmt::format("{}: cam{} at {} ns", log, job.camera, job.set->t_ns));
        }
      }
    });
  }
  int64_t seen = 0;
  size_t frame = 0;
  formats::LogReader::Callbacks cb;
  cb.on_frame_set = [&](const formats::FrameSet& fs) -> Status {
    if (seen++ % every_nth != 0) return Status::Ok();
    auto set = std::make_shared<const formats::FrameSet>(fs);
    std::vector<const formats::CameraImage*> present(cameras.size(), nullptr);
    for (size_t e = 0; e < cameras.size(); ++e) {
      const int c = cameras[e];
      if (c < static_cast<int>(set->images.size()) && set->images[c]) present[e] = &*set->images[c];
    }
    {
      std::unique_lock<std::mutex> lock(mu);
      if (!worker_error.ok()) return worker_error;
      on_set(fs.t_ns, present);
      for (size_t e = 0; e < cameras.size(); ++e) {
        if (!present[e]) continue;
        cv_space.wait(lock, [&] { return jobs.size() < max_queue; });
        jobs.push_back({frame, static_cast<int>(e), set, cameras[e]});
        cv_jobs.notify_one();
      }
    }
    if (progress && frame % 10 == 0) progress(static_cast<int64_t>(frame) * every_nth, std::max<int64_t>(total, seen));
    ++frame;
    return Status::Ok();
  };
  Status read = reader->Read(cb);
  {
    std::lock_guard<std::mutex> lock(mu);
    closed = true;
  }
  cv_jobs.notify_all();
  for (std::thread& t : workers) t.join();
  OMNI_RETURN_IF_ERROR(read);
  OMNI_RETURN_IF_ERROR(worker_error);
  if (progress) progress(seen, seen);
  return Status::Ok();
}

}  // namespace

Result<RecordingDetections> DetectInLog(const std::string& log, const CalibrationTarget& target, const DetectOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  OMNI_RETURN_IF_ERROR(target.Validate());
  RecordingDetections d;
  d.log = log;
  OMNI_RETURN_IF_ERROR(FileKey(log, &d.log_size, &d.log_mtime_ns));
  d.target = target.Summary();
  d.detector = DescribeDetector(o.detector) + std::to_string(o.every_nth);
  int num_cameras = 0;
  {
    OMNI_ASSIGN_OR_RETURN(std::unique_ptr<formats::LogReader> reader, formats::LogReader::Open(log));
    num_cameras = reader->num_cameras();
  }
  if (num_cameras == 0) return NotFoundError(log + ": the log has no camera topics");
  d.cameras = o.cameras;
  if (d.cameras.empty()) {
    for (int c = 0; c < num_cameras; ++c) d.cameras.push_back(c);
  }
  for (int c : d.cameras) {
    if (c >= num_cameras) return NotFoundError(fmt::format("{}: camera {} is not in the log (it has {})", log, c, num_cameras));
  }
  d.widths.assign(d.cameras.size(), 0);
  d.heights.assign(d.cameras.size(), 0);
  d.views.resize(d.cameras.size());
  std::mutex results;  // The workers write into views that on_set grows: both under this lock.
  OMNI_RETURN_IF_ERROR(ForEachImage(
      log, d.cameras, o.every_nth, o.threads,
      [&](int64_t t_ns, const std::vector<const formats::CameraImage*>& present) {
        std::lock_guard<std::mutex> lock(results);
        d.t_ns.push_back(t_ns);
        bool missing = false;
        for (size_t e = 0; e < present.size(); ++e) {
          d.views[e].emplace_back();
          if (!present[e]) {
            missing = true;
            continue;
          }
          d.widths[e] = present[e]->width;
          d.heights[e] = present[e]->height;
        }
        d.frame_sets_without_image += missing;
      },
      [&](size_t frame, int entry, const cv::Mat& grey) -> Status {
        OMNI_ASSIGN_OR_RETURN(TargetObservation obs, DetectTarget(target, grey, o.detector));
        std::lock_guard<std::mutex> lock(results);
        d.views[entry][frame] = std::move(obs);
        return Status::Ok();
      },
      o.progress));
  if (d.t_ns.empty()) return NotFoundError(log + ": the log has no frame sets");
  return d;
}

Result<RecordingDetections> RefineDetectionsInLog(const std::string& log, const CalibrationTarget& target, const RecordingDetections& det,
                                                  const std::vector<const CameraModel*>& models, int every_nth, int threads,
                                                  const std::function<void(int64_t done, int64_t total)>& progress) {
  if (models.size() != det.cameras.size()) return InvalidArgumentError("one model per detected camera expected");
  RecordingDetections out = det;
  size_t frames = 0;
  std::mutex results;
  OMNI_RETURN_IF_ERROR(ForEachImage(
      log, det.cameras, every_nth, threads,
      [&](int64_t t_ns, const std::vector<const formats::CameraImage*>&) {
        std::lock_guard<std::mutex> lock(results);
        if (frames < det.t_ns.size() && det.t_ns[frames] != t_ns) frames = det.t_ns.size();  // Marks a mismatch.
        ++frames;
      },
      [&](size_t frame, int entry, const cv::Mat& grey) -> Status {
        if (frame >= det.t_ns.size() || det.views[entry][frame].empty()) return Status::Ok();
        TargetObservation refined = RefineCornersUndistorted(target, grey, det.views[entry][frame], *models[entry]);
        refined = DetectTagsThroughModel(target, grey, refined, *models[entry]);
        std::lock_guard<std::mutex> lock(results);
        out.views[entry][frame] = std::move(refined);
        return Status::Ok();
      },
      progress));
  if (frames != det.t_ns.size()) return FailedPreconditionError(log + ": the log's frame sets differ from the detections' (was the log replaced?)");
  return out;
}

std::vector<int> LeaveOutOutlierCorners(const CalibrationTarget& target, const std::vector<const CameraModel*>& models, RecordingDetections* det, double min_px,
                                        int threads) {
  std::vector<int> dropped(det->cameras.size(), 0);
  if (threads <= 0) threads = std::max(1u, std::thread::hardware_concurrency());
  for (size_t e = 0; e < det->cameras.size() && e < models.size(); ++e) {
    std::vector<TargetObservation>& views = det->views[e];
    // Every view's corner errors under its own target pose (views without one are left alone).
    std::vector<std::vector<double>> errors(views.size());
    std::atomic<size_t> next{0};
    auto work = [&] {
      for (size_t f = next++; f < views.size(); f = next++) {
        if (views[f].ids.size() < 6) continue;
        Result<SE3> T = EstimateTargetPose(target, views[f], *models[e]);
        if (!T.ok()) continue;
        for (size_t k = 0; k < views[f].ids.size(); ++k) {
          Eigen::Vector2d uv;
          errors[f].push_back(models[e]->Project(*T * target.Point(views[f].ids[k]), &uv) ? (uv - views[f].corners[k]).norm()
                                                                                          : std::numeric_limits<double>::infinity());
        }
      }
    };
    std::vector<std::thread> pool;
    for (int i = 1; i < threads; ++i) pool.emplace_back(work);
    work();
    for (std::thread& t : pool) t.join();
    std::vector<double> all;
    for (const std::vector<double>& v : errors) all.insert(all.end(), v.begin(), v.end());
    if (all.empty()) continue;
    const double limit = OutlierCornerLimit(std::move(all), min_px);
    for (size_t f = 0; f < views.size(); ++f) {
      if (errors[f].empty()) continue;
      const size_t before = views[f].ids.size();
      views[f] = views[f].Filtered([&](size_t k) { return !(errors[f][k] > limit); });
      dropped[e] += static_cast<int>(before - views[f].ids.size());
    }
  }
  return dropped;
}

}  // namespace omni::calibration
