#include "omni/formats/rosbag_import.h"

#include <fmt/format.h>

#include <algorithm>
#include <map>

#include "omni/core/logging.h"
#include "omni/core/time.h"
#include "omni/formats/rosbag.h"

namespace omni::formats {

Status RosbagImportOptions::Validate() const {
  if (bags.empty()) return InvalidArgumentError("no bag given");
  if (calib_path.empty()) return InvalidArgumentError("--calib: a camchain is needed (the cameras' models and topics)");
  if (!(set_tolerance_s >= 0 && set_tolerance_s < 1)) return InvalidArgumentError(fmt::format("set tolerance {} s: must be in [0, 1)", set_tolerance_s));
  return Status::Ok();
}

std::string RosbagImportSummary::ToText() const {
  std::string s = fmt::format("{} frame sets from {} cameras ({} incomplete), {} images, {} IMU samples ({}), {} poses\n", frame_sets,
                              cameras, incomplete_frame_sets, images, imu_samples, imu_topic.empty() ? "no IMU topic" : imu_topic, poses);
  for (int i = 0; i < cameras; ++i) s += fmt::format("  cam{}: {}\n", i, camera_topics[i]);
  if (spread_frame_sets) s += fmt::format("  {} sets had images with different stamps (up to {:.3f} ms): stamped with the first\n", spread_frame_sets, max_spread_ms);
  if (undecodable) s += fmt::format("  {} messages did not decode and were skipped\n", undecodable);
  if (bytes_lost) s += fmt::format("  {} bytes lost at the end of a cut-off bag\n", bytes_lost);
  for (const auto& w : warnings) s += "  warning: " + w + "\n";
  return s;
}

namespace {

// The topic a camera's rostopic names in the bags: as written, or its /compressed transport.
std::string FindTopic(const std::string& want, const std::map<std::string, std::string>& types) {
  if (types.count(want)) return want;
  if (types.count(want + "/compressed")) return want + "/compressed";
  return "";
}

}  // namespace

Result<RosbagImportSummary> ImportRosbag(const RosbagImportOptions& o, const std::string& out_log) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  OMNI_ASSIGN_OR_RETURN(Rig rig, LoadRig(o.calib_path, o.imu_path));
  const int n = rig.num_cameras();
  if (n == 0) return InvalidArgumentError(o.calib_path + ": no cameras");
  std::vector<std::unique_ptr<BagReader>> readers;
  std::map<std::string, std::string> types;  // Topic -> type over every bag.
  RosbagImportSummary sum;
  sum.cameras = n;
  for (const std::string& path : o.bags) {
    OMNI_ASSIGN_OR_RETURN(auto r, OpenBag(path));
    for (const auto& c : r->info().connections) types[c.topic] = c.type;
    sum.warnings.insert(sum.warnings.end(), r->info().warnings.begin(), r->info().warnings.end());
    readers.push_back(std::move(r));
  }
  auto list = [&](auto pred) {
    std::vector<std::string> out;
    for (const auto& [t, ty] : types) {
      if (pred(ty)) out.push_back(t + " (" + ty + ")");
    }
    return out.empty() ? std::string("none") : fmt::format("{}", fmt::join(out, ", "));
  };
  const std::string bag_names = fmt::format("{}", fmt::join(o.bags, ", "));
  // Cameras: given topics or the camchain's rostopic fields.
  if (!o.camera_topics.empty() && static_cast<int>(o.camera_topics.size()) != n) {
    return InvalidArgumentError(fmt::format("--topics gives {} camera topics, {} has {} cameras", o.camera_topics.size(), o.calib_path, n));
  }
  std::map<std::string, int> camera_of;
  for (int i = 0; i < n; ++i) {
    const std::string want = o.camera_topics.empty() ? rig.cameras[i].rostopic : o.camera_topics[i];
    if (want.empty()) {
      return InvalidArgumentError(fmt::format("{}: cam{} has no rostopic; give the camera topics with --topics (image topics in {}: {})",
                                              o.calib_path, i, bag_names, list(IsImageType)));
    }
    const std::string topic = FindTopic(want, types);
    if (topic.empty()) {
      return NotFoundError(fmt::format("cam{}: topic '{}' is not in {} (image topics there: {})", i, want, bag_names, list(IsImageType)));
    }
    if (!IsImageType(types[topic])) return InvalidArgumentError(fmt::format("cam{}: topic '{}' is {}, not an image", i, topic, types[topic]));
    if (camera_of.count(topic)) return InvalidArgumentError(fmt::format("cam{} and cam{} both read '{}'", camera_of[topic], i, topic));
    camera_of[topic] = i;
    sum.camera_topics.push_back(topic);
  }
  // IMU.
  if (!o.imu_topic.empty()) {
    if (!types.count(o.imu_topic)) return NotFoundError(fmt::format("IMU topic '{}' is not in {} (IMU topics there: {})", o.imu_topic, bag_names, list(IsImuType)));
    if (!IsImuType(types[o.imu_topic])) return InvalidArgumentError(fmt::format("IMU topic '{}' is {}", o.imu_topic, types[o.imu_topic]));
    sum.imu_topic = o.imu_topic;
  } else {
    std::vector<std::string> imus;
    for (const auto& [t, ty] : types) {
      if (IsImuType(ty)) imus.push_back(t);
    }
    if (imus.size() > 1) return InvalidArgumentError(fmt::format("{} has several IMU topics ({}): choose one with --imu-topic", bag_names, fmt::join(imus, ", ")));
    if (imus.empty()) sum.warnings.push_back(bag_names + ": no sensor_msgs/Imu topic: the log has no IMU (omni vio needs one)");
    else sum.imu_topic = imus[0];
  }
  std::set<std::string> pose_topics(o.pose_topics.begin(), o.pose_topics.end());
  for (const auto& t : pose_topics) {
    if (!types.count(t) || !IsPoseType(types[t])) {
      return NotFoundError(fmt::format("pose topic '{}' is not a pose topic of {} (pose topics there: {})", t, bag_names, list(IsPoseType)));
    }
  }
  if (o.pose_topics.empty()) {
    for (const auto& [t, ty] : types) {
      if (IsPoseType(ty)) pose_topics.insert(t);
    }
  }

  OMNI_ASSIGN_OR_RETURN(auto writer, LogWriter::Create(out_log, rig, o.log));
  // The bags' connections, so that what the messages were stays with the log.
  {
    mcap::StringMap meta;
    meta["bags"] = bag_names;
    for (const auto& r : readers) {
      for (const auto& c : r->info().connections) {
        meta["topic:" + c.topic] = c.type + " md5sum=" + c.md5sum;
        meta["definition:" + c.type] = c.message_definition;
      }
    }
    OMNI_RETURN_IF_ERROR(writer->WriteMetadata("ros1_connections", meta));
  }

  // Frame sets wait until no later image can join them; IMU and poses are written before the first
  // set after them, so the log is in time order.
  const int64_t tolerance = SecondsToNs(o.set_tolerance_s);
  constexpr int64_t kHoldNs = 1'000'000'000;  // How far behind the newest message a set is complete for sure.
  std::map<int64_t, FrameSet> pending;
  std::map<int64_t, int64_t> spread;  // Set stamp -> latest image stamp in it.
  std::vector<ImuSample> imu;
  std::vector<std::pair<std::string, StampedPose>> poses;
  int64_t newest = std::numeric_limits<int64_t>::min();      // Newest header stamp of any message.
  int64_t newest_imu = std::numeric_limits<int64_t>::min();  // A set waits for the IMU to pass it,
  std::map<std::string, int64_t> newest_pose;                 // and every pose topic.
  auto write_until = [&](int64_t t_ns) -> Status {
    std::stable_sort(imu.begin(), imu.end(), [](const ImuSample& a, const ImuSample& b) { return a.t_ns < b.t_ns; });
    std::stable_sort(poses.begin(), poses.end(), [](const auto& a, const auto& b) { return a.second.t_ns < b.second.t_ns; });
    // The two merged by stamp (IMU first on a tie), so that the file is in time order.
    size_t i = 0, k = 0;
    while ((i < imu.size() && imu[i].t_ns < t_ns) || (k < poses.size() && poses[k].second.t_ns < t_ns)) {
      const bool take_imu = i < imu.size() && imu[i].t_ns < t_ns && (k >= poses.size() || imu[i].t_ns <= poses[k].second.t_ns);
      if (take_imu) {
        OMNI_RETURN_IF_ERROR(writer->WriteImu(imu[i++]));
      } else {
        OMNI_RETURN_IF_ERROR(writer->WritePose(poses[k].first, poses[k].second.t_ns, poses[k].second.pose));
        ++k;
      }
    }
    imu.erase(imu.begin(), imu.begin() + i);
    poses.erase(poses.begin(), poses.begin() + k);
    return Status::Ok();
  };
  auto flush = [&](bool all) -> Status {
    while (!pending.empty()) {
      auto it = pending.begin();
      const bool complete = std::all_of(it->second.images.begin(), it->second.images.end(), [](const auto& im) { return im.has_value(); });
      // A set goes out once every camera is in and the IMU and the pose topics have passed its stamp
      // (a bag may record them later than the images), or once the bag is a second past it.
      bool passed = sum.imu_topic.empty() || newest_imu >= it->first;
      for (const std::string& t : pose_topics) passed = passed && newest_pose.count(t) && newest_pose[t] >= it->first;
      if (!all && !(complete && passed) && it->first > newest - kHoldNs) break;
      if (!complete) {
        it->second.integrity = FrameSet::Integrity::kIncomplete;
        ++sum.incomplete_frame_sets;
      }
      const int64_t d = spread[it->first] - it->first;
      if (d > 0) {
        ++sum.spread_frame_sets;
        sum.max_spread_ms = std::max(sum.max_spread_ms, d * 1e-6);
      }
      OMNI_RETURN_IF_ERROR(write_until(it->first));
      OMNI_RETURN_IF_ERROR(writer->WriteFrameSet(it->second));
      ++sum.frame_sets;
      spread.erase(it->first);
      pending.erase(it);
    }
    return Status::Ok();
  };
  std::set<std::string> wanted = pose_topics;
  for (const auto& [t, i] : camera_of) wanted.insert(t);
  if (!sum.imu_topic.empty()) wanted.insert(sum.imu_topic);
  auto skip = [&](const BagConnection& c, int64_t t, const Status& why) {
    ++sum.undecodable;
    if (sum.undecodable <= 20) sum.warnings.push_back(fmt::format("{} at {} s: skipped ({})", c.topic, FormatNsAsSeconds(t), why.message()));
  };
  for (auto& reader : readers) {
    Status s = reader->Read(
        [&](const BagConnection& c, int64_t t, std::string_view data) -> Status {
          auto cam = camera_of.find(c.topic);
          if (cam != camera_of.end()) {
            int64_t stamp = 0;
            Result<CameraImage> img = DecodeMono8Image(c.type, data, &stamp);
            if (!img.ok()) return skip(c, t, img.status()), Status::Ok();
            const RigCamera& rc = rig.cameras[cam->second];
            if (img->width != rc.model->width() || img->height != rc.model->height()) {
              return InvalidArgumentError(fmt::format("{}: images are {}x{}, {} says cam{} is {}x{}", c.topic, img->width, img->height,
                                                      o.calib_path, cam->second, rc.model->width(), rc.model->height()));
            }
            ++sum.images;
            newest = std::max(newest, stamp);
            // The pending set within the tolerance whose slot is free, else a new set.
            FrameSet* set = nullptr;
            auto lo = pending.lower_bound(stamp - tolerance);
            for (auto it = lo; it != pending.end() && it->first <= stamp + tolerance; ++it) {
              if (!it->second.images[cam->second]) {
                set = &it->second;
                spread[it->first] = std::max(spread[it->first], stamp);
                break;
              }
            }
            if (!set) {
              if (pending.count(stamp)) return skip(c, t, DataLossError("a second image of this camera at the same stamp")), Status::Ok();
              set = &pending[stamp];
              set->t_ns = stamp;
              set->images.resize(n);
              spread[stamp] = stamp;
            }
            set->images[cam->second] = std::move(*img);
            return flush(false);
          }
          if (c.topic == sum.imu_topic) {
            Result<ImuSample> m = DecodeImuMessage(c.type, data);
            if (!m.ok()) return skip(c, t, m.status()), Status::Ok();
            imu.push_back(*m);
            ++sum.imu_samples;
            newest_imu = std::max(newest_imu, m->t_ns);
            newest = std::max(newest, m->t_ns);
            return flush(false);
          }
          Result<StampedPose> p = DecodePoseMessage(c.type, data);
          if (!p.ok()) return skip(c, t, p.status()), Status::Ok();
          poses.emplace_back(c.topic, *p);
          ++sum.poses;
          newest_pose[c.topic] = std::max(newest_pose.count(c.topic) ? newest_pose[c.topic] : p->t_ns, p->t_ns);
          newest = std::max(newest, p->t_ns);
          return flush(false);
        },
        wanted);
    if (!s.ok()) return s;
    sum.bytes_lost += reader->info().bytes_lost;
  }
  OMNI_RETURN_IF_ERROR(flush(true));
  OMNI_RETURN_IF_ERROR(write_until(std::numeric_limits<int64_t>::max()));
  if (sum.undecodable > 20) sum.warnings.push_back(fmt::format("... and {} more skipped messages", sum.undecodable - 20));
  if (sum.frame_sets == 0) return NotFoundError(fmt::format("{}: no images on the camera topics", bag_names));
  OMNI_RETURN_IF_ERROR(writer->Close());
  return sum;
}

}  // namespace omni::formats
