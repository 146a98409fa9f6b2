#pragma once
// Omni-VINS sliding-window estimator: keyframes with pose, velocity and biases, IMU
// preintegration factors between them, bearing reprojection factors of inverse-depth landmarks
// (one camera over two keyframes, or two cameras over two keyframes), and a marginalization prior
// (Schur complement at first estimates) for the keyframes that leave the window; solved by
// Levenberg-Marquardt with the landmarks eliminated (window_solver.h: Ceres cost functions and
// manifolds, Huber loss, iteration and time caps). Fed sample by sample, no I/O inside.
#include <array>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "omni/core/rig.h"
#include "omni/core/se3.h"
#include "omni/core/status.h"
#include "omni/formats/log.h"
#include "omni/vio/frontend.h"
#include "omni/vio/imu_preintegration.h"

namespace omni::vio {
namespace internal {
class WindowSolver;
}

struct EstimatorOptions {
  int window = 10;  // Keyframes in the window.
  // Feature noise in the tracking image, px. The front end's tracks against the simulator's scene
  // (Frontend.TracksAgreeWithTheSceneGeometry): median error 0.11 px after 8 frames, 0.16 px after
  // 40, cross-camera matches 0.11 px (p90 0.28-0.46 px), i.e. about 0.1-0.15 px per axis with
  // heavier tails; 0.2 px keeps the covariance consistent (NEES in BatchVio's test).
  double pixel_sigma = 0.2;
  // Growth of the noise with the time between the two observations of a factor, px/s: what is
  // left of the tracks' drift after the affine re-alignment to their first appearance (0.11 ->
  // 0.16 px from 0.4 s to 2 s).
  double pixel_sigma_per_s = 0.1;
  // Huber threshold, px. The tracks' errors have heavy tails (above: p90 2-4x the median), so a
  // threshold near the noise itself (0.75 sigma: an L1-like cost beyond it) weighs them better
  // than a loose one. Four cameras' mean ATE / RPE 1 m against 2 px, 30 s flights: six cases on
  // four rigs (seed 913) 0.326 / 0.255 -> 0.284 / 0.227 cm; six cases on two rigs (seed 5)
  // 0.421 / 0.292 -> 0.328 / 0.211; six fast, blurred, noisier, biased flights with a dark wall
  // 0.533 / 0.292 -> 0.482 / 0.258. 0.1 gives the same, 0.3 about two thirds of the gain.
  double huber_px = 0.15;
  double outlier_px = 6.0;  // Observations with a larger error after a solve are dropped, px.
  // Solver steps per solve (kept or not). A robust cost this tight converges over more steps (3.7
  // a solve with 10 allowed, against 2.1 with huber_px 2), but the window is solved again at
  // every keyframe: 2 steps give the same ATE on all 42 flights above as 10 (and 3), and the
  // solver the time per keyframe it had with the loose threshold.
  int max_iterations = 2;
  double max_solver_time_s = 0.0;  // Solver time cap per solve, s (0: none, so that batch results do not depend on the machine's load).
  // The solve stops when a kept step changes the cost by less than this fraction. 1e-4 against
  // 1e-6 (measured with Ceres' solver, before window_solver.h): 2.6 against 5.2 iterations a
  // solve, 19% fewer instructions for the whole run, ATE within -1.5..+6.8% (mean +1.2%) on the
  // six simulated cases (25 s each).
  double function_tolerance = 1e-4;
  double keyframe_parallax_px = 8.0;     // Mean rotation-compensated parallax that makes a keyframe, px.
  double keyframe_track_ratio = 0.6;     // Or when fewer of the last keyframe's features are still tracked.
  double keyframe_max_interval_s = 0.3;  // Or after this long.
  double init_window_s = 0.5;            // IMU averaged for the initialization from rest, s.
  // The start's prior on the accelerometer bias (each axis, around zero), m/s^2. While the
  // attitude barely changes (a fixed-yaw flight) the bias across gravity and a tilt of the whole
  // trajectory cannot be told apart: nothing but this prior holds that direction, and a loose one
  // (0.1) let the window's tilt wander by +-5 mrad over a 30 s circle with exact features, each
  // keyframe's position following it by its distance times the tilt (0.69 cm ATE; 0.02: 0.2 cm).
  // A wrong bias within it costs little: the tilt takes it up, a constant that the alignment
  // removes (measured with omni sim --accel-bias).
  double init_accel_bias_sigma = 0.02;
  // Landmark depth bounds, m. The simulated rooms have surfaces that the flights pass within 0.1 m
  // of: with exact features and a perfect IMU a 0.1 m bound held such landmarks off their depth and
  // cost 0.17 cm ATE on a 30 s circle (0.02 cm with 0.05 m); tracked runs are the same either way.
  double min_landmark_depth_m = 0.05;
  double max_landmark_depth_m = 50.0;
  double max_speed_mps = 15.0;           // Failure detection: speed, gyro bias, accel bias limits.
  double max_gyro_bias = 0.3;            // rad/s.
  double max_accel_bias = 1.5;           // m/s^2.
  int min_tracked = 8;                   // Fewer tracked features in a keyframe: failure.
  double repropagate_gyro_bias = 0.005;  // Re-integrate when the gyro bias moved this far, rad/s.
  double repropagate_accel_bias = 0.05;  // Or the accelerometer bias, m/s^2.
  // Landmarks anchored in a marginalized keyframe continue from their next observation (VINS-Mono's
  // depth shift; it reuses information already in the prior) or start again as new landmarks.
  bool reanchor_landmarks = false;
  // After each solve, the newest keyframe's marginal covariance (position, attitude, velocity)
  // from the window's Gauss-Newton information, the landmarks eliminated (the live mode sends it
  // in ODOMETRY). Off in batch: it costs a Jacobian evaluation per keyframe.
  bool estimate_covariance = false;
  // Online calibration (both off by default: a good Kalibr calibration is better held fixed on
  // short logs). Extrinsics: every camera's T_imu_cam joins the window as a parameter block, held
  // near the calibration by a prior of these standard deviations and refined by the landmarks.
  bool estimate_extrinsics = false;
  double extrinsic_sigma_m = 0.02;   // Prior on each camera's position on the rig, m.
  double extrinsic_sigma_deg = 1.0;  // On its orientation, degrees.
  // Camera-IMU time offset: td (s) beyond the calibration's timeshift_cam_imu (an image stamped t
  // was taken at t + timeshift + td on the IMU clock), one for the rig (the cameras are
  // triggered together); observations move along their image velocity (VINS-Mono's model).
  bool estimate_time_offset = false;
  double time_offset_sigma_s = 0.01;  // Prior on td around 0, s.
  double max_time_offset_s = 0.05;    // td is kept within +-this, s.

  Status Validate() const;
  template <typename V>
  void VisitFields(V& v) {
    v.Field("window", &window, "keyframes in the sliding window");
    v.Field("pixel_sigma", &pixel_sigma, "feature noise, px");
    v.Field("pixel_sigma_per_s", &pixel_sigma_per_s, "noise growth with the time between two observations, px/s");
    v.Field("huber_px", &huber_px, "Huber loss threshold, px");
    v.Field("outlier_px", &outlier_px, "observations with a larger error after a solve are dropped, px");
    v.Field("max_iterations", &max_iterations, "solver steps per window solve");
    v.Field("max_solver_time_s", &max_solver_time_s, "solver time cap per window solve, s (0: none; batch results then do not depend on load)");
    v.Field("function_tolerance", &function_tolerance, "the solver stops when a step changes the cost by less than this fraction");
    v.Field("keyframe_parallax_px", &keyframe_parallax_px, "rotation-compensated parallax that makes a keyframe, px");
    v.Field("keyframe_track_ratio", &keyframe_track_ratio, "keyframe when fewer of the last keyframe's features survive");
    v.Field("keyframe_max_interval_s", &keyframe_max_interval_s, "keyframe at least this often, s");
    v.Field("init_window_s", &init_window_s, "IMU averaged for the initialization, s");
    v.Field("init_accel_bias_sigma", &init_accel_bias_sigma, "prior on the accelerometer bias at the start (each axis), m/s^2");
    v.Field("min_landmark_depth_m", &min_landmark_depth_m, "nearest landmark depth, m");
    v.Field("max_landmark_depth_m", &max_landmark_depth_m, "farthest landmark depth, m");
    v.Field("max_speed_mps", &max_speed_mps, "failure detection: speed limit, m/s");
    v.Field("max_gyro_bias", &max_gyro_bias, "failure detection: gyro bias limit, rad/s");
    v.Field("max_accel_bias", &max_accel_bias, "failure detection: accelerometer bias limit, m/s^2");
    v.Field("min_tracked", &min_tracked, "failure detection: fewest tracked features in a keyframe");
    v.Field("repropagate_gyro_bias", &repropagate_gyro_bias, "re-integrate the IMU when the gyro bias moved this far, rad/s");
    v.Field("repropagate_accel_bias", &repropagate_accel_bias, "re-integrate when the accelerometer bias moved this far, m/s^2");
    v.Field("reanchor_landmarks", &reanchor_landmarks, "landmarks of a marginalized keyframe continue re-anchored (true) or start anew");
    v.Field("estimate_covariance", &estimate_covariance, "the newest keyframe's covariance after each solve (live ODOMETRY)");
    v.Field("estimate_extrinsics", &estimate_extrinsics, "refine every camera's T_imu_cam online");
    v.Field("extrinsic_sigma_m", &extrinsic_sigma_m, "prior on a camera's position on the rig (estimate_extrinsics), m");
    v.Field("extrinsic_sigma_deg", &extrinsic_sigma_deg, "prior on a camera's orientation on the rig (estimate_extrinsics), degrees");
    v.Field("estimate_time_offset", &estimate_time_offset, "estimate the camera-IMU time offset online (beyond the calibration's timeshift)");
    v.Field("time_offset_sigma_s", &time_offset_sigma_s, "prior on the time offset (estimate_time_offset), s");
    v.Field("max_time_offset_s", &max_time_offset_s, "the time offset is kept within +-this, s");
  }
};

struct NavState {
  int64_t t_ns = 0;  // IMU clock.
  SE3 T_world_imu;
  Eigen::Vector3d v_world = Eigen::Vector3d::Zero();
  Eigen::Vector3d bg = Eigen::Vector3d::Zero(), ba = Eigen::Vector3d::Zero();
  Eigen::Vector3d omega = Eigen::Vector3d::Zero();  // Bias-corrected angular rate, body frame.
  // With estimate_covariance: the covariance of (position, attitude, velocity), world frame; the
  // attitude as a rotation vector of a world-side perturbation (R = Exp(d) R_est). It is the
  // newest optimized keyframe's, also for the frames predicted from it.
  bool has_covariance = false;
  Eigen::Matrix<double, 9, 9> covariance = Eigen::Matrix<double, 9, 9>::Zero();
};

struct FrameUpdate {
  NavState state;
  bool keyframe = false;
  bool reinitialized = false;  // The estimator failed and started again at this frame.
  std::string failure;         // Why, when reinitialized.
  int tracked = 0;             // Features of this frame.
  int landmarks = 0;           // Landmarks in the window's problem.
  int iterations = 0;
  double solve_ms = 0;
  double preintegration_ms = 0;  // Integrating the IMU since the last keyframe.
  // Set by VioPipeline: the front end's tracking, its keyframe stage, and the estimator's whole
  // step (preintegration, solve, outliers, the previous keyframe's bookkeeping), ms.
  double track_ms = 0, keyframe_stage_ms = 0, estimator_ms = 0;
};

// The calibration the estimator works with: the rig's, or its online estimate.
struct VioCalibration {
  std::vector<SE3> T_imu_cam;  // Per selected camera (the estimator's camera order).
  double time_offset_s = 0;    // t_imu = t_cam + time_offset_s: the rig's timeshift plus the estimate.
  double td_s = 0;             // The estimated part (0 without estimate_time_offset).
};

class Estimator {
 public:
  // `cameras`: rig indices the front end tracks (its FrontendFrame order). `focal_px` scales
  // bearing errors to pixels.
  static Result<std::unique_ptr<Estimator>> Create(const Rig& rig, const std::vector<int>& cameras, double focal_px, const EstimatorOptions& options);
  // IMU samples in time order (IMU clock).
  void AddImu(const formats::ImuSample& sample);
  // A frame (camera clock; the rig's timeshift maps it to the IMU clock) in steps, so that its pose
  // can leave before the window is solved (VioPipeline runs them; the live mode solves the window
  // on another thread):
  //   Predict -> (keyframe) AddKeyframe -> the front end's keyframe stage -> Observe -> Optimize.
  // Predict and AddImu/Propagate read only the window's head (the newest keyframe's state and
  // bearings, under a lock), so they may run while Observe/Optimize work on another thread; a
  // keyframe's AddKeyframe needs the window idle (the previous keyframe optimized). Before the
  // first keyframe everything must run on one thread.
  struct Step {
    std::optional<FrameUpdate> update;    // The predicted state; nothing while initializing.
    bool keyframe = false;                // The frame makes a keyframe (AddKeyframe .. Optimize follow).
    bool first = false;                   // Internal: the initialization made it (it is in the window already).
    std::unique_ptr<Preintegration> pre;  // Internal: the IMU since the newest keyframe (mean only until AddKeyframe).
    Eigen::Vector3d p, v;                 // Internal: the prediction as integrated.
    Eigen::Quaterniond q;
    bool have_gyro = false;  // Internal: the newest IMU sample's rate.
    Eigen::Vector3d gyro = Eigen::Vector3d::Zero();
  };
  Result<Step> Predict(const FrontendFrame& frame);
  void AddKeyframe(Step* step);
  // The keyframe's observations (after the front end's keyframe stage on it); its bearings become
  // the reference of the next keyframe decisions.
  void Observe(const FrontendFrame& frame);
  // The window solve with the new keyframe, outlier removal, failure detection (re-initialization
  // from the last state), then marginalization of the oldest keyframe of a full window and
  // re-integration where the biases moved. Returns the keyframe's update.
  FrameUpdate Optimize(Step step);

  // The latest state propagated with the IMU to t_ns (IMU clock), for IMU-rate output.
  std::optional<NavState> Propagate(int64_t t_ns) const;
  // The IMU's rotation between two frames' stamps (camera clock; R_imu(t0)_imu(t1)), from the
  // gyro less the newest keyframe's bias (zero before the first); nothing unless the samples so
  // far cover [t0, t1]. Reads what AddImu does (the same thread) and the head, like Propagate.
  std::optional<Eigen::Matrix3d> RotationBetweenFrames(int64_t t0_ns, int64_t t1_ns) const;
  // Landmarks of the window in the world frame (with their camera), for inspection.
  void Landmarks(std::vector<Eigen::Vector3f>* points, std::vector<float>* cameras) const;
  bool initialized() const;
  // The current calibration (its estimate after the last solve, when estimated).
  VioCalibration calibration() const;
  const EstimatorOptions& options() const { return o_; }
  // Whether the (last) initialization found the rig at rest; false: it started moving.
  bool still_start() const { return still_start_; }

  ~Estimator();

 private:
  struct KeyFrame;
  struct Landmark;
  struct Prior;
  Estimator() = default;
  bool Initialize(int64_t t_ns);
  std::unique_ptr<Preintegration> Integrate(int64_t t0, int64_t t1, const Eigen::Vector3d& bg, const Eigen::Vector3d& ba, bool mean_only = false) const;
  void Solve(FrameUpdate* update);
  // The marginalization of the oldest keyframe, in steps: the factors that touch it and the
  // blocks to eliminate (its pose, speed/biases and the landmarks anchored in it), their
  // linearization (H, g in tangent space), the Schur complement onto the kept blocks as the new
  // prior, and the keyframe dropped (its landmarks re-anchored).
  struct MarginalTerm;
  struct Linearization;
  void Marginalize();
  std::vector<MarginalTerm> MarginalTerms(std::vector<double*>* eliminated);
  Linearization Linearize(const std::vector<MarginalTerm>& terms, const std::vector<double*>& eliminated) const;
  void DropOldestKeyframe();
  void FinishKeyframe();
  void UpdateHead();  // After the window changed: its newest keyframe becomes the head.
  void RemoveOutliers();
  std::string CheckFailure(int tracked) const;
  double Sigma(const KeyFrame& anchor, const KeyFrame& obs) const;  // Pixel noise of a factor.
  void Reset();
  NavState StateOf(const KeyFrame& kf) const;

  Rig rig_;
  std::vector<int> cameras_;
  // Per selected camera: the extrinsics in use (the estimate, when estimated; written under
  // head_mu_, which Predict reads them under) and the calibration's.
  std::vector<SE3> T_imu_cam_, T_imu_cam_calib_;
  // The calibration's parameter blocks (estimate_extrinsics / estimate_time_offset).
  std::vector<std::array<double, 7>> ext_;  // t_imu_cam, q_imu_cam (x, y, z, w).
  double td_ = 0;
  double head_td_ = 0;
  struct BearingCost;
  // The residual of one observation of a landmark with its parameter blocks (the same factor for
  // the solve, the outlier check and the marginalization).
  BearingCost MakeBearingCost(Landmark& l, const std::pair<int64_t, int>& key_o, KeyFrame& anchor, KeyFrame& obs);

  double focal_px_ = 1;
  double timeshift_ns_ = 0;
  EstimatorOptions o_;
  Eigen::Vector3d gravity_{0, 0, -9.81};
  std::deque<formats::ImuSample> imu_;
  bool initialized_ = false;
  bool still_start_ = true;
  bool image_moving_ = false;                                // Before initialization: features moved.
  std::map<uint64_t, Eigen::Vector3d> prev_frame_bearings_;  // Before initialization.
  std::deque<std::unique_ptr<KeyFrame>> kfs_;
  std::map<uint64_t, Landmark> landmarks_;
  std::unique_ptr<Prior> prior_;
  int64_t next_kf_id_ = 0;
  // The head: what the pose path reads (guarded by head_mu_; the window's own data is used by
  // one thread at a time).
  mutable std::mutex head_mu_;
  bool head_initialized_ = false;
  struct Head {  // The newest keyframe (its predicted state until optimized), as stored.
    int64_t t_ns = 0;
    Eigen::Vector3d p, v, bg, ba;
    Eigen::Quaterniond q;
    bool has_cov = false;
    Eigen::Matrix<double, 9, 9> cov;
  } head_;
  // The covariance the last solve found for the newest keyframe (window data; to the head by UpdateHead).
  bool window_has_cov_ = false;
  Eigen::Matrix<double, 9, 9> window_cov_;
  void EstimateCovariance(internal::WindowSolver* solver);  // At the solver's current point.
  uint64_t head_version_ = 0;                               // Bumped whenever the head changes.
  // Propagate's state after the samples up to done_t_ns from the head of head_version: the next
  // call for a later time goes on from it (the same operations in the same order as from the
  // keyframe), so IMU-rate output costs one step per sample, not one per sample since the keyframe.
  struct Propagation {
    uint64_t head_version = ~uint64_t{0};
    int64_t done_t_ns = 0, last_t = 0;
    Eigen::Vector3d p, v, last_g, last_a, omega;
    Eigen::Quaterniond q;
    bool have = false;
  };
  mutable std::mutex propagation_mu_;
  mutable Propagation propagation_;
  int head_keyframes_ = 0;                                // Keyframes in the window.
  int64_t head_window_start_ns_ = 0;                      // The oldest keyframe's time.
  std::map<uint64_t, Eigen::Vector3d> last_kf_bearings_;  // Feature id -> bearing at the newest keyframe (camera frame).
};

}  // namespace omni::vio
