#include "omni/formats/rosbag_import.h"

#include <fmt/format.h>

#include <algorithm>
#include <limits>
#include <map>
#include <set>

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
  std::string s = fmt::format("{} frame sets from {} cameras ({} incomplete), {} images, {} IMU samples ({}), {} poses\n", frame_sets, cameras,
                              incomplete_frame_sets, images, imu_samples, imu_topic.empty() ? "no IMU topic" : imu_topic, poses);
  for (int i = 0; i < cameras; ++i) s += fmt::format("  cam{}: {}\n", i, camera_topics[i]);
  if (spread_frame_sets)
    s += fmt::format("  {} sets had images with different stamps (up to {:.3f} ms): stamped with the first\n", spread_frame_sets, max_spread_ms);
  if (undecodable) s += fmt::format("  {} messages did not decode and were skipped\n", undecodable);
  if (bytes_lost) s += fmt::format("  {} bytes lost at the end of a cut-off bag\n", bytes_lost);
  for (const auto& c : converted) s += "  converted: " + c + "\n";
  for (const auto& d : dropped) s += "  not imported: " + d + "\n";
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

// The bags, opened, and the type of every topic in them.
struct Bags {
  std::vector<std::unique_ptr<BagReader>> readers;
  std::map<std::string, std::string> types;  // Topic -> type over every bag.
  std::string names;                         // "a.bag, b.bag" for messages.
  // "topic (type), ..." of the topics whose type passes `pred`, or "none".
  template <typename Pred>
  std::string List(Pred pred) const {
    std::vector<std::string> out;
    for (const auto& [t, ty] : types) {
      if (pred(ty)) out.push_back(t + " (" + ty + ")");
    }
    return out.empty() ? std::string("none") : fmt::format("{}", fmt::join(out, ", "));
  }
};

Result<Bags> OpenBags(const RosbagImportOptions& o, RosbagImportSummary* sum) {
  Bags b;
  for (const std::string& path : o.bags) {
    OMNI_ASSIGN_OR_RETURN(auto r, OpenBag(path));
    for (const auto& c : r->info().connections) b.types[c.topic] = c.type;
    sum->warnings.insert(sum->warnings.end(), r->info().warnings.begin(), r->info().warnings.end());
    b.readers.push_back(std::move(r));
  }
  b.names = fmt::format("{}", fmt::join(o.bags, ", "));
  return b;
}

// Which topics the log takes: a camera's (given, or the camchain's rostopic), the IMU (given, or
// the only one), the poses (given, or all of them).
struct ImportTopics {
  std::map<std::string, int> camera_of;  // Image topic -> rig camera.
  std::set<std::string> poses;
  std::set<std::string> All(const std::string& imu) const {
    std::set<std::string> all = poses;
    for (const auto& [t, i] : camera_of) all.insert(t);
    if (!imu.empty()) all.insert(imu);
    return all;
  }
};

Result<ImportTopics> SelectTopics(const RosbagImportOptions& o, const Rig& rig, const Bags& bags, RosbagImportSummary* sum) {
  const int n = rig.num_cameras();
  const auto& types = bags.types;
  if (!o.camera_topics.empty() && static_cast<int>(o.camera_topics.size()) != n) {
    return InvalidArgumentError(fmt::format("--topics gives {} camera topics, {} has {} cameras", o.camera_topics.size(), o.calib_path, n));
  }
  ImportTopics sel;
  for (int i = 0; i < n; ++i) {
    const std::string want = o.camera_topics.empty() ? rig.cameras[i].rostopic : o.camera_topics[i];
    if (want.empty()) {
      return InvalidArgumentError(fmt::format("{}: cam{} has no rostopic; give the camera topics with --topics (image topics in {}: {})", o.calib_path, i,
                                              bags.names, bags.List(IsImageType)));
    }
    const std::string topic = FindTopic(want, types);
    if (topic.empty()) {
      return NotFoundError(fmt::format("cam{}: topic '{}' is not in {} (image topics there: {})", i, want, bags.names, bags.List(IsImageType)));
    }
    if (!IsImageType(types.at(topic))) return InvalidArgumentError(fmt::format("cam{}: topic '{}' is {}, not an image", i, topic, types.at(topic)));
    if (sel.camera_of.count(topic)) return InvalidArgumentError(fmt::format("cam{} and cam{} both read '{}'", sel.camera_of[topic], i, topic));
    sel.camera_of[topic] = i;
    sum->camera_topics.push_back(topic);
  }
  if (!o.imu_topic.empty()) {
    if (!types.count(o.imu_topic)) {
      return NotFoundError(fmt::format("IMU topic '{}' is not in {} (IMU topics there: {})", o.imu_topic, bags.names, bags.List(IsImuType)));
    }
    if (!IsImuType(types.at(o.imu_topic))) return InvalidArgumentError(fmt::format("IMU topic '{}' is {}", o.imu_topic, types.at(o.imu_topic)));
    sum->imu_topic = o.imu_topic;
  } else {
    std::vector<std::string> imus;
    for (const auto& [t, ty] : types) {
      if (IsImuType(ty)) imus.push_back(t);
    }
    if (imus.size() > 1) {
      return InvalidArgumentError(fmt::format("{} has several IMU topics ({}): choose one with --imu-topic", bags.names, fmt::join(imus, ", ")));
    }
    if (imus.empty())
      sum->warnings.push_back(bags.names + ": no sensor_msgs/Imu topic: the log has no IMU (omni vio needs one)");
    else
      sum->imu_topic = imus[0];
  }
  sel.poses.insert(o.pose_topics.begin(), o.pose_topics.end());
  for (const auto& t : sel.poses) {
    if (!types.count(t) || !IsPoseType(types.at(t))) {
      return NotFoundError(fmt::format("pose topic '{}' is not a pose topic of {} (pose topics there: {})", t, bags.names, bags.List(IsPoseType)));
    }
  }
  if (o.pose_topics.empty()) {
    for (const auto& [t, ty] : types) {
      if (IsPoseType(ty)) sel.poses.insert(t);
    }
  }
  return sel;
}

// The bags' connections, so that what the messages were stays with the log.
Status WriteConnections(const Bags& bags, LogWriter* writer) {
  mcap::StringMap meta;
  meta["bags"] = bags.names;
  for (const auto& r : bags.readers) {
    for (const auto& c : r->info().connections) {
      meta["topic:" + c.topic] = c.type + " md5sum=" + c.md5sum;
      meta["definition:" + c.type] = c.message_definition;
    }
  }
  return writer->WriteMetadata("ros1_connections", meta);
}

// The messages into the log in time order. Frame sets wait until no later image can join them;
// IMU and poses are written before the first set after them. A set goes out once every camera is
// in and the IMU and the pose topics have passed its stamp (a bag may record them later than the
// images), or once the bags are a second past it.
class ImportAssembler {
 public:
  ImportAssembler(const RosbagImportOptions& o, const Rig& rig, const ImportTopics& topics, LogWriter* writer, RosbagImportSummary* sum)
      : o_(o), rig_(rig), topics_(topics), writer_(writer), sum_(sum), tolerance_(SecondsToNs(o.set_tolerance_s)) {}
  // One message of the bags (a camera's, the IMU's or a pose topic's).
  Status Add(const BagConnection& c, int64_t t, std::string_view data) {
    auto cam = topics_.camera_of.find(c.topic);
    if (cam != topics_.camera_of.end()) return AddImage(c, t, data, cam->second);
    if (c.topic == sum_->imu_topic) {
      Result<ImuSample> m = DecodeImuMessage(c.type, data);
      if (!m.ok()) return Skip(c, t, m.status());
      imu_.push_back(*m);
      ++sum_->imu_samples;
      newest_imu_ = std::max(newest_imu_, m->t_ns);
      newest_ = std::max(newest_, m->t_ns);
      return Flush(false);
    }
    Result<StampedPose> p = DecodePoseMessage(c.type, data);
    if (!p.ok()) return Skip(c, t, p.status());
    poses_.emplace_back(c.topic, *p);
    ++sum_->poses;
    newest_pose_[c.topic] = std::max(newest_pose_.count(c.topic) ? newest_pose_[c.topic] : p->t_ns, p->t_ns);
    newest_ = std::max(newest_, p->t_ns);
    return Flush(false);
  }
  // The end of the bags: every set and every sample left.
  Status Finish() {
    OMNI_RETURN_IF_ERROR(Flush(true));
    return WriteUntil(std::numeric_limits<int64_t>::max());
  }

 private:
  static constexpr int64_t kHoldNs = 1'000'000'000;  // How far behind the newest message a set is complete for sure.

  Status Skip(const BagConnection& c, int64_t t, const Status& why) {
    ++sum_->undecodable;
    if (sum_->undecodable <= 20) sum_->warnings.push_back(fmt::format("{} at {} s: skipped ({})", c.topic, FormatNsAsSeconds(t), why.message()));
    return Status::Ok();
  }

  Status AddImage(const BagConnection& c, int64_t t, std::string_view data, int camera) {
    int64_t stamp = 0;
    Result<CameraImage> img = DecodeMono8Image(c.type, data, &stamp);
    if (!img.ok()) return Skip(c, t, img.status());
    const RigCamera& rc = rig_.cameras[camera];
    if (img->width != rc.model->width() || img->height != rc.model->height()) {
      return InvalidArgumentError(fmt::format("{}: images are {}x{}, {} says cam{} is {}x{}", c.topic, img->width, img->height, o_.calib_path, camera,
                                              rc.model->width(), rc.model->height()));
    }
    ++sum_->images;
    newest_ = std::max(newest_, stamp);
    // The pending set within the tolerance whose slot is free, else a new set.
    FrameSet* set = nullptr;
    for (auto it = pending_.lower_bound(stamp - tolerance_); it != pending_.end() && it->first <= stamp + tolerance_; ++it) {
      if (!it->second.images[camera]) {
        set = &it->second;
        spread_[it->first] = std::max(spread_[it->first], stamp);
        break;
      }
    }
    if (!set) {
      if (pending_.count(stamp)) return Skip(c, t, DataLossError("a second image of this camera at the same stamp"));
      set = &pending_[stamp];
      set->t_ns = stamp;
      set->images.resize(rig_.num_cameras());
      spread_[stamp] = stamp;
    }
    set->images[camera] = std::move(*img);
    return Flush(false);
  }

  // IMU samples and poses before t_ns, merged by stamp (IMU first on a tie).
  Status WriteUntil(int64_t t_ns) {
    std::stable_sort(imu_.begin(), imu_.end(), [](const ImuSample& a, const ImuSample& b) { return a.t_ns < b.t_ns; });
    std::stable_sort(poses_.begin(), poses_.end(), [](const auto& a, const auto& b) { return a.second.t_ns < b.second.t_ns; });
    size_t i = 0, k = 0;
    while ((i < imu_.size() && imu_[i].t_ns < t_ns) || (k < poses_.size() && poses_[k].second.t_ns < t_ns)) {
      const bool take_imu = i < imu_.size() && imu_[i].t_ns < t_ns && (k >= poses_.size() || imu_[i].t_ns <= poses_[k].second.t_ns);
      if (take_imu) {
        OMNI_RETURN_IF_ERROR(writer_->WriteImu(imu_[i++]));
      } else {
        OMNI_RETURN_IF_ERROR(writer_->WritePose(poses_[k].first, poses_[k].second.t_ns, poses_[k].second.pose));
        ++k;
      }
    }
    imu_.erase(imu_.begin(), imu_.begin() + i);
    poses_.erase(poses_.begin(), poses_.begin() + k);
    return Status::Ok();
  }

  Status Flush(bool all) {
    while (!pending_.empty()) {
      auto it = pending_.begin();
      const bool complete = std::all_of(it->second.images.begin(), it->second.images.end(), [](const auto& im) { return im.has_value(); });
      bool passed = sum_->imu_topic.empty() || newest_imu_ >= it->first;
      for (const std::string& t : topics_.poses) passed = passed && newest_pose_.count(t) && newest_pose_[t] >= it->first;
      if (!all && !(complete && passed) && it->first > newest_ - kHoldNs) break;
      if (!complete) {
        it->second.integrity = FrameSet::Integrity::kIncomplete;
        ++sum_->incomplete_frame_sets;
      }
      const int64_t d = spread_[it->first] - it->first;
      if (d > 0) {
        ++sum_->spread_frame_sets;
        sum_->max_spread_ms = std::max(sum_->max_spread_ms, d * 1e-6);
      }
      OMNI_RETURN_IF_ERROR(WriteUntil(it->first));
      OMNI_RETURN_IF_ERROR(writer_->WriteFrameSet(it->second));
      ++sum_->frame_sets;
      spread_.erase(it->first);
      pending_.erase(it);
    }
    return Status::Ok();
  }

  const RosbagImportOptions& o_;
  const Rig& rig_;
  const ImportTopics& topics_;
  LogWriter* writer_;
  RosbagImportSummary* sum_;
  const int64_t tolerance_;
  std::map<int64_t, FrameSet> pending_;
  std::map<int64_t, int64_t> spread_;  // Set stamp -> latest image stamp in it.
  std::vector<ImuSample> imu_;
  std::vector<std::pair<std::string, StampedPose>> poses_;
  int64_t newest_ = std::numeric_limits<int64_t>::min();      // Newest header stamp of any message.
  int64_t newest_imu_ = std::numeric_limits<int64_t>::min();  // A set waits for the IMU to pass it,
  std::map<std::string, int64_t> newest_pose_;                // and every pose topic.
};

}  // namespace

Result<RosbagImportSummary> ImportRosbag(const RosbagImportOptions& o, const std::string& out_log) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  OMNI_ASSIGN_OR_RETURN(Rig rig, LoadRig(o.calib_path, o.imu_path));
  if (rig.num_cameras() == 0) return InvalidArgumentError(o.calib_path + ": no cameras");
  RosbagImportSummary sum;
  sum.cameras = rig.num_cameras();
  OMNI_ASSIGN_OR_RETURN(Bags bags, OpenBags(o, &sum));
  OMNI_ASSIGN_OR_RETURN(const ImportTopics topics, SelectTopics(o, rig, bags, &sum));
  OMNI_ASSIGN_OR_RETURN(auto writer, LogWriter::Create(out_log, rig, o.log));
  OMNI_RETURN_IF_ERROR(WriteConnections(bags, writer.get()));
  ImportAssembler assembler(o, rig, topics, writer.get(), &sum);
  const std::set<std::string> wanted = topics.All(sum.imu_topic);
  for (const auto& [topic, full_type] : bags.types) {
    std::string type = full_type;  // ROS 2's "pkg/msg/Name" as ROS 1's "pkg/Name".
    if (const size_t m = type.find("/msg/"); m != std::string::npos) type.erase(m, 4);
    if (!wanted.count(topic)) {
      const bool tf = type == "tf2_msgs/TFMessage" || type == "tf/tfMessage";
      const bool image = IsImageType(type);
      sum.dropped.push_back(fmt::format("{} ({}): {}", topic, type,
                                        tf      ? "tf is not imported; evaluate against it from the bag itself (omni eval ate --ref BAG --ref-topic /tf "
                                                  "--ref-frame PARENT --child-frame CHILD)"
                                        : image ? "no camera of the camchain reads it (its rostopic fields, or --topics)"
                                        : IsImuType(type)  ? "another IMU than the one imported (--imu-topic)"
                                        : IsPoseType(type) ? "not among --pose-topics"
                                                           : "a type the log has no place for"));
    } else if (IsPoseType(type) && type != "geometry_msgs/PoseStamped") {
      sum.converted.push_back(fmt::format("{} ({}): written as geometry_msgs/msg/PoseStamped, the pose only{}", topic, type,
                                          type == "nav_msgs/Odometry"                         ? " (its twist and covariances are not kept)"
                                          : type == "geometry_msgs/PoseWithCovarianceStamped" ? " (its covariance is not kept)"
                                                                                              : ""));
    }
  }
  for (auto& reader : bags.readers) {
    OMNI_RETURN_IF_ERROR(reader->Read([&](const BagConnection& c, int64_t t, std::string_view data) { return assembler.Add(c, t, data); }, wanted));
    sum.bytes_lost += reader->info().bytes_lost;
  }
  OMNI_RETURN_IF_ERROR(assembler.Finish());
  if (sum.undecodable > 20) sum.warnings.push_back(fmt::format("... and {} more skipped messages", sum.undecodable - 20));
  if (sum.frame_sets == 0) return NotFoundError(fmt::format("{}: no images on the camera topics", bags.names));
  OMNI_RETURN_IF_ERROR(writer->Close());
  return sum;
}

}  // namespace omni::formats
