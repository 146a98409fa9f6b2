#pragma once
// Omni-VINS front end: per camera, the fisheye image is undistorted to a cylindrical virtual camera
// (precomputed remap table; pinhole cameras are tracked in their own image), good features to
// track are detected under a per-camera budget and tracked by pyramidal Lucas-Kanade with a
// forward-backward check, and outliers are rejected by RANSAC between keyframes (on the
// translation's direction, the gyro giving the rotation; on the essential matrix without it).
// Features leave as unit bearings in their fisheye camera's frame.
//
// Work is split in two stages: Process() tracks every frame set (in time, with the
// forward-backward check); CompleteKeyframe() does what only keyframes need: re-aligning each
// track to its first appearance (which removes the frame-to-frame drift the estimator would
// otherwise see), the RANSAC against the last keyframe (a wider baseline than one frame's) and
// the cross-camera matches. The estimator calls the second through its keyframe hook.
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <vector>

#include <Eigen/Core>
#include <opencv2/core.hpp>

#include "omni/core/camera.h"
#include "omni/core/remap.h"
#include "omni/core/rig.h"
#include "omni/core/status.h"
#include "omni/formats/feature_tracks.h"
#include "omni/formats/log.h"

namespace omni::vio {
namespace internal {
class LkPyramid;
class AffineTemplate;
}  // namespace internal

struct FrontendOptions {
  int cylinder_width = 320;       // Cylindrical virtual camera width, px.
  int cylinder_height = 240;      // Height, px (f_y = f_phi).
  double cylinder_fov_deg = 190;  // Horizontal field of view, degrees.
  int max_features = 100;         // Per camera (80: 25% faster, ATE 5.3 against 3.3 cm on infinity/follow).
  double redetect_ratio = 0.8;    // New corners when fewer than this share of the budget is tracked.
  int min_distance_px = 12;       // Between features.
  double quality_level = 0.01;    // Good-features-to-track quality, relative to the best corner.
  int lk_window_px = 11;          // 11: as accurate as 21 on the simulated flights, half the time.
  int lk_levels = 3;
  // Levels of the temporal tracking where the gyro predicts each track's position (the IMU's
  // rotation since the last image, Frontend::set_rotation_predictor): only the translation's
  // part of the motion is left to search for. 2: VIO 4% fewer instructions than with 3, ATE of
  // six 30 s flights the same (mean 1.24 against 1.25 cm unpredicted); 1: 8% fewer, 1.32 cm.
  int lk_levels_predicted = 2;
  // The temporal tracking stops when an iteration moves a track less than this, px (the keyframes'
  // re-alignment and the cross-camera matches stop at 0.01 px).
  double lk_epsilon_px = 0.05;
  double fb_threshold_px = 1.0;  // Forward-backward error allowed.
  // RANSAC between keyframes: a track's largest distance from its epipolar plane (0: off). Where
  // the gyro gives the rotation between the two (the estimator's predictor) the RANSAC is on the
  // translation's direction alone (translation_ransac.h), over every track; else on the essential
  // matrix, over the tracks within 73 deg of the axis (the threshold then on the z = 1 plane).
  // The first against the second, 42 30 s flights: four cameras' mean ATE the same on 24
  // (0.283 / 0.284 cm), 3% lower on 12, 3% higher on six fast, blurred ones; omni vio 4.5% faster.
  double ransac_threshold_px = 1.5;
  bool refine_to_reference = true;  // Re-align each track to its first appearance at keyframes.
  bool cross_camera = true;         // Track features into the cameras whose views overlap theirs.
  double cross_depth_m = 3.0;       // Depth assumed to seed the cross-camera search.
  double cross_epipolar_px = 2.0;   // Cross-camera matches must lie this close to the epipolar plane.
  // Pyramid levels (OpenCV's maxLevel) of the cross-camera search from that seed and of its
  // backward check (of translation-only matches: cross_affine checks by re-aligning). Two
  // cameras 90 degrees apart see a point's surroundings differently, and the coarse levels of the
  // two pyramids mislead more than they help: with 3 and 3 (4 levels each) the front-end test
  // found 2782 matches against 3493 with 1 and 2, VIO took 9.40 against 8.80 G instructions on a
  // 6 s flight, and the mean ATE of six 30 s flights was 1.17 against 1.07 cm (RPE 1 m 1.01 and
  // 1.00 cm).
  int cross_lk_levels = 1;
  int cross_fb_levels = 2;
  double refine_max_shift_px = 2.0;  // Larger corrections are not trusted (the track is dropped).
  // The re-alignment's warp: affine (the patch's change of scale and shape followed, with a gain
  // and offset of brightness) or translation only; and its window.
  bool refine_affine = true;
  bool cross_affine = true;  // The cross-camera matches re-aligned the same way (from the cylinders' local map).
  int refine_window_px = 15;

  Status Validate() const;
  template <typename V>
  void VisitFields(V& v) {
    v.Field("cylinder_width", &cylinder_width, "cylindrical virtual camera width, px");
    v.Field("cylinder_height", &cylinder_height, "cylindrical virtual camera height, px");
    v.Field("cylinder_fov_deg", &cylinder_fov_deg, "cylinder horizontal field of view, degrees");
    v.Field("max_features", &max_features, "feature budget per camera");
    v.Field("redetect_ratio", &redetect_ratio, "detect new corners below this share of the budget");
    v.Field("min_distance_px", &min_distance_px, "minimum distance between features, px");
    v.Field("quality_level", &quality_level, "good-features-to-track quality level");
    v.Field("lk_window_px", &lk_window_px, "Lucas-Kanade window, px");
    v.Field("lk_levels", &lk_levels, "Lucas-Kanade pyramid levels");
    v.Field("lk_levels_predicted", &lk_levels_predicted, "Lucas-Kanade pyramid levels where the gyro predicts the tracks");
    v.Field("lk_epsilon_px", &lk_epsilon_px, "temporal Lucas-Kanade stops below this step, px");
    v.Field("fb_threshold_px", &fb_threshold_px, "forward-backward tracking error allowed, px");
    v.Field("ransac_threshold_px", &ransac_threshold_px, "RANSAC between keyframes: largest distance from the epipolar plane, px (0: off)");
    v.Field("refine_to_reference", &refine_to_reference, "re-align tracks to their first appearance (no drift)");
    v.Field("cross_camera", &cross_camera, "track features into the other cameras where their views overlap");
    v.Field("cross_depth_m", &cross_depth_m, "depth assumed to seed the cross-camera search, m");
    v.Field("cross_epipolar_px", &cross_epipolar_px, "cross-camera matches must lie this close to the epipolar plane, px");
    v.Field("cross_lk_levels", &cross_lk_levels, "Lucas-Kanade pyramid levels (maxLevel) of the cross-camera search");
    v.Field("cross_fb_levels", &cross_fb_levels, "pyramid levels (maxLevel) of the cross-camera backward check (translation-only matches)");
    v.Field("refine_max_shift_px", &refine_max_shift_px, "larger re-alignments drop the track, px");
    v.Field("refine_affine", &refine_affine, "re-align with an affine warp and brightness gain/offset (false: translation only)");
    v.Field("cross_affine", &cross_affine, "re-align cross-camera matches with an affine warp seeded by the rig's geometry");
    v.Field("refine_window_px", &refine_window_px, "window of the affine re-alignment, px (odd)");
  }
};

struct Feature {
  uint64_t id = 0;          // Unique over cameras and time.
  Eigen::Vector3d bearing;  // Unit, fisheye camera frame.
  Eigen::Vector2f uv;       // In the tracking image.
  int age = 0;              // Frames tracked.
  // d bearing / dt from the camera's previous frame, 1/s (zero for a new feature): the estimator
  // moves observations along it when it estimates the camera-IMU time offset.
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
};

// A feature of one camera found in another camera of the same frame set.
struct CrossObservation {
  uint64_t id = 0;          // The feature (of camera `from`).
  int from = 0, to = 0;     // Indices into Frontend::cameras().
  Eigen::Vector3d bearing;  // Unit, in camera `to`'s frame.
};

struct FrontendFrame {
  int64_t t_ns = 0;
  std::vector<std::vector<Feature>> cameras;  // Per selected camera (in Frontend::cameras() order).
  std::vector<CrossObservation> cross;
  int new_features = 0, rejected_fb = 0, rejected_ransac = 0, rejected_refine = 0;
  int predicted = 0, unpredicted = 0;  // Cameras tracked from the gyro's prediction / without one.
  bool keyframe_completed = false;     // CompleteKeyframe() ran on it.
  double ms = 0;                       // Both stages.
};

class Frontend {
 public:
  // `cameras`: rig indices to use.
  static Result<std::unique_ptr<Frontend>> Create(const Rig& rig, const std::vector<int>& cameras, const FrontendOptions& options);
  // Tracks the frame set (the first stage).
  Result<FrontendFrame> Process(const formats::FrameSet& frame_set);
  // The keyframe stage on the frame Process() returned last: tracks re-aligned to their first
  // appearance (bearings updated, failures dropped), RANSAC against the last keyframe, and
  // cross-camera matches added.
  Status CompleteKeyframe(FrontendFrame* frame);
  const std::vector<int>& cameras() const { return cameras_; }
  // Where set, the temporal tracking starts each track where the IMU's rotation between the two
  // images' stamps (R_imu(t0)_imu(t1); nothing: not known) moves its bearing, and searches
  // FrontendOptions::lk_levels_predicted levels instead of lk_levels.
  using RotationPredictor = std::function<std::optional<Eigen::Matrix3d>(int64_t t0_ns, int64_t t1_ns)>;
  void set_rotation_predictor(RotationPredictor f) { predict_rotation_ = std::move(f); }
  // An oracle in place of the tracker (the simulator's exact observations, /sim/tracks, by frame
  // set stamp): Process() takes each frame set's features from it instead of its images. A point is
  // a feature of the first selected camera that saw it (its owner) while the owner sees it; its
  // observations in the other selected cameras are the keyframe's cross-camera matches, as the
  // tracker's would be. A frame set without an entry is an error.
  using OracleTracks = std::map<int64_t, std::vector<formats::TrackPoint>>;
  void UseOracle(std::shared_ptr<const OracleTracks> tracks) { oracle_ = std::move(tracks); }
  // The oracle's observations with white noise of `sigma_px` tracking-image pixels per axis (a
  // Gaussian step of the bearing in its tangent plane, sigma_px / focal_px() rad): what the estimator
  // gives with an unbiased tracker of that accuracy. Each observation's noise is a function of
  // (seed, stamp, camera, point) alone, so runs on different camera selections see the same noise
  // on the observations they share, and a run is reproducible. Only the bearings move (ProcessOracle
  // projects them itself; the points' uv stay the exact ones).
  static OracleTracks WithNoise(const OracleTracks& tracks, double sigma_px, double focal_px, uint64_t seed);
  // The camera pairs matched across (indices into cameras(), both directions): every two whose
  // tracking images share at least kMinSharedView of their directions.
  const std::vector<std::pair<size_t, size_t>>& cross_pairs() const { return cross_pairs_; }
  // Pixels per radian of the tracking images (scales bearing residuals to pixels).
  double focal_px() const { return focal_px_; }

 private:
  using Pyramid = std::shared_ptr<const internal::LkPyramid>;  // lucas_kanade.h.
  struct Track {
    cv::Point2f pt;  // In the last processed image.
    uint64_t id = 0;
    int age = 0;
    // The feature's first appearance (image and position): tracks are re-aligned to it, so
    // frame-to-frame drift does not accumulate along a track.
    Pyramid ref_img;
    cv::Point2f ref_pt;
    cv::Matx22f ref_A = cv::Matx22f::eye();                        // The affine re-alignment's last warp of the reference patch.
    std::shared_ptr<const internal::AffineTemplate> ref_template;  // Built at the first re-alignment.
    bool at_keyframe = false;                                      // Seen in the last keyframe, along kf_bearing (the RANSAC's other view).
    Eigen::Vector3d kf_bearing = Eigen::Vector3d::Zero();
    Eigen::Vector3d bearing = Eigen::Vector3d::Zero();  // In the last processed image (its velocity's origin).
  };
  struct Camera {
    int rig_index = 0;
    std::shared_ptr<const CameraModel> model;     // The fisheye.
    std::unique_ptr<CameraModel> tracking_model;  // Cylinder, or null: the fisheye image itself.
    RemapTable remap;                             // Fisheye -> cylinder.
    cv::Mat mask;
    Pyramid prev;           // The last processed image.
    int64_t prev_t_ns = 0;  // Its time.
    // The IMU's rotation from the last keyframe (the tracks' kf_bearing) to the last processed
    // image, the gyro's frame after frame; none before a keyframe or where a frame had none.
    std::optional<Eigen::Matrix3d> R_kf_imu;
    bool in_frame = false;      // The last frame set had this camera's image.
    std::vector<Track> tracks;  // In the order of the last FrontendFrame's features.
  };
  Frontend() = default;
  bool Bearing(const Camera& c, const cv::Point2f& uv, Eigen::Vector3d* b) const;
  // What turns camera k's bearings from an earlier image into a later one, given the IMU's
  // rotation R_imu from the earlier to the later (R_earlier^T R_later).
  Eigen::Matrix3d CameraRotation(size_t k, const Eigen::Matrix3d& R_imu) const;
  Result<FrontendFrame> ProcessOracle(const formats::FrameSet& frame_set);
  // Process's steps for camera k: its image checked and made the tracking image's pyramid (the
  // cylinder's remap written straight into its base level); the tracks carried into it (the
  // gyro's prediction, Lucas-Kanade forward, the backward check); new corners topping up the
  // budget; the features out (the tracks kept index-aligned with them).
  Result<Pyramid> TrackingPyramid(const Camera& c, const formats::CameraImage& img) const;
  std::vector<Track> TrackInto(size_t k, const Camera& c, const internal::LkPyramid& pyr, const std::optional<Eigen::Matrix3d>& R_imu,
                               FrontendFrame* out) const;
  void TopUp(const Camera& c, const Pyramid& pyr, std::vector<Track>* tracks, FrontendFrame* out);
  void Emit(size_t k, Camera& c, int64_t t_ns, std::vector<Track>* tracks, FrontendFrame* out) const;
  // The tracking image position of a point in the camera frame (with in_image: only inside the image).
  bool Project(const Camera& c, const Eigen::Vector3d& p, cv::Point2f* uv, bool in_image = false) const;
  // The same, inside the image and its mask only.
  bool Pixel(const Camera& c, const Eigen::Vector3d& p, cv::Point2f* uv) const;
  // The share of camera `from`'s tracking image whose directions camera `to`'s also sees.
  double SharedView(size_t from, size_t to) const;
  static constexpr double kMinSharedView = 0.1;  // Below it two cameras are not matched across.
  void MatchAcross(size_t from, size_t to, const std::vector<Feature>& feats, FrontendFrame* out) const;
  // Re-aligns camera k's tracks to their references; returns the dropped ones' flags.
  std::vector<bool> RefineToReference(Camera& c) const;
  // Drops the marked tracks and their features (the two stay index-aligned).
  static void DropTracks(Camera& c, std::vector<Feature>* feats, const std::vector<bool>& drop);
  // RANSAC between the last keyframe and this one (on the translation's direction where the gyro
  // gives the rotation between them, R_cur_kf in the camera frame; else on the essential
  // matrix); drops the outliers.
  void RejectOutliers(Camera& c, const std::optional<Eigen::Matrix3d>& R_cur_kf, std::vector<Feature>* feats, FrontendFrame* frame) const;
  std::vector<std::pair<size_t, size_t>> cross_pairs_;  // Camera index pairs with overlapping views.
  std::vector<SE3> T_cam_imu_;
  FrontendOptions o_;
  std::vector<int> cameras_;
  std::vector<Camera> cams_;
  uint64_t next_id_ = 1;
  std::shared_ptr<const OracleTracks> oracle_;
  RotationPredictor predict_rotation_;
  std::map<uint32_t, size_t> oracle_owner_;                              // Point id -> its owner (index into cams_).
  std::vector<CrossObservation> oracle_cross_;                           // The last oracle frame's other observations.
  std::map<uint32_t, std::pair<Eigen::Vector3d, int>> oracle_bearings_;  // Point id -> last bearing, age.
  int64_t last_t_ns_ = -1;
  double focal_px_ = 0;
};

}  // namespace omni::vio
