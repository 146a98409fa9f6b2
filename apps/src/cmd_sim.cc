// omni sim --scenario ... --out LOG.mcap
#include <iostream>

#include "args.h"
#include "command_table.h"
#include "commands.h"
#include "omni/calibration/target.h"
#include "omni/core/logging.h"
#include "omni/sim/simulator.h"

namespace omni::apps {

namespace {

struct Args {
  std::string scenario = "infinity", yaw = "fixed", rig = "hw/omninxt/fisheye_cams.yaml", imu = "hw/omninxt/imu.yaml";
  std::string resolution, compression = "lz4", out, gt_cloud, gt_tum, target;
  double target_distance = 0;
  double duration = 0;
  uint64_t seed = 1;
  bool dark_wall = false, no_imu_noise = false;
  double accel_bias = 0, gyro_bias = 0;
  double time_offset = 0;
  double max_speed = 1.0, max_accel = 0.6, mocap_noise = 0.0, exposure = 0.0;
  double image_noise = sim::SimOptions().image_noise_sigma, exposure_variation = sim::SimOptions().exposure_variation;
  bool no_vignetting = false;
  int supersampling = 1, oracle_tracks = 0;
  bool lidar = false, strict = false;
};

// The flags as the simulator's options (the target, when given, rendered onto its board).
Result<sim::SimOptions> ToSimOptions(const Args& a) {
  sim::SimOptions o;
  o.seed = a.seed;
  o.trajectory.duration_s = a.duration;
  o.scene.dark_wall = a.dark_wall;
  o.imu_noise = !a.no_imu_noise;
  o.accel_turn_on_bias = a.accel_bias;
  o.gyro_turn_on_bias = a.gyro_bias;
  o.cam_imu_time_offset_s = a.time_offset;
  o.trajectory.max_speed_mps = a.max_speed;
  o.trajectory.max_accel_mps2 = a.max_accel;
  o.mocap_noise_m = a.mocap_noise;
  o.exposure_s = a.exposure;
  o.image_noise_sigma = a.image_noise;
  o.exposure_variation = a.exposure_variation;
  o.vignetting = !a.no_vignetting;
  o.supersampling = a.supersampling;
  o.oracle_tracks = a.oracle_tracks;
  o.lidar.enabled = a.lidar;
  auto sc = sim::ScenarioFromString(a.scenario);
  if (!sc.ok()) return sc.status().WithContext("--scenario");
  o.trajectory.scenario = *sc;
  auto yaw = sim::YawModeFromString(a.yaw);
  if (!yaw.ok()) return yaw.status().WithContext("--yaw");
  o.trajectory.yaw = *yaw;
  auto comp = formats::CompressionFromString(a.compression);
  if (!comp.ok()) return comp.status().WithContext("--compression");
  o.compression = *comp;
  if (!a.resolution.empty()) {
    if (std::sscanf(a.resolution.c_str(), "%dx%d", &o.width, &o.height) != 2 || o.width <= 0 || o.height <= 0) {
      return InvalidArgumentError("--resolution: expected WxH, got '" + a.resolution + "'");
    }
  }
  if (o.trajectory.scenario == sim::Scenario::kCalibration && a.target.empty()) {
    return InvalidArgumentError("--scenario calibration needs --target (a Kalibr target YAML or Basalt aprilgrid JSON)");
  }
  if (!a.target.empty()) {
    Result<calibration::CalibrationTarget> target = calibration::CalibrationTarget::Load(a.target);
    if (!target.ok()) return target.status();
    Result<calibration::TargetImage> picture = calibration::RenderTargetImage(*target, 16);
    if (!picture.ok()) return picture.status().WithContext(a.target);
    const double distance = a.target_distance > 0 ? a.target_distance : 0.87 * target->Extent().maxCoeff();
    auto board = std::make_shared<sim::Board>();
    // The target's centre on the board pose's origin.
    board->T_world_board =
        sim::CalibrationBoardPose(sim::Trajectory::WithDefaults(o.trajectory), distance) * SE3(Eigen::Quaterniond::Identity(), -target->Center());
    board->width = picture->width;
    board->height = picture->height;
    board->pixels = std::move(picture->pixels);
    board->metres_per_pixel = picture->metres_per_pixel;
    board->origin_px = picture->origin_px;
    o.scene.board = board;
    o.board_description = target->Summary();
  }
  return o;
}

}  // namespace

void RegisterSimCommands(CLI::App& app, int* exit_code) {
  auto a = std::make_shared<Args>();
  CLI::App* sim = app.add_subcommand("sim", std::string(CommandSummary("sim")));
  sim->add_option("--scenario", a->scenario, "infinity, circle, random or calibration (hand-held motion in front of --target)")->capture_default_str();
  sim->add_option("--target", a->target, "calibration target (Kalibr target YAML or Basalt aprilgrid JSON) standing in front of the start, at +x");
  sim->add_option("--target-distance", a->target_distance, "metres from the rig's centre to the target (0: 0.87 x its larger side)")->capture_default_str();
  sim->add_option("--yaw", a->yaw, "fixed or follow")->capture_default_str();
  sim->add_option("--duration", a->duration, "seconds, including a 2 s still start (0: the scenario's default, ~70 / 55 / 60 m)")->capture_default_str();
  sim->add_option("--seed", a->seed, "scene, random trajectory and noise")->capture_default_str();
  sim->add_option("--camchain", a->rig, "Kalibr camchain(-imucam) of the rig to fly")->capture_default_str();
  AddRenamedOption(sim, "--rig", "--camchain", &a->rig);
  sim->add_option("--imu", a->imu, "Kalibr IMU noise file")->capture_default_str();
  sim->add_option("--resolution", a->resolution, "WxH to render (default: the rig's); intrinsics are scaled");
  sim->add_flag("--dark-wall", a->dark_wall, "make one wall dark and nearly textureless");
  sim->add_flag("--no-imu-noise", a->no_imu_noise, "perfect IMU (no white noise, no bias walk)");
  sim->add_option("--accel-bias", a->accel_bias, "turn-on accelerometer bias: each axis drawn from N(0, this^2), m/s^2 (0: starts at zero)")
      ->capture_default_str();
  sim->add_option("--gyro-bias", a->gyro_bias, "turn-on gyro bias: each axis drawn from N(0, this^2), rad/s (0: starts at zero)")->capture_default_str();
  sim->add_option("--time-offset", a->time_offset, "camera-IMU time offset, s (Kalibr timeshift_cam_imu)")->capture_default_str();
  sim->add_option("--max-speed", a->max_speed, "speed limit, m/s (faster presets: e.g. 2.5)")->capture_default_str();
  sim->add_option("--max-accel", a->max_accel, "acceleration limit, m/s^2")->capture_default_str();
  sim->add_option("--mocap-noise", a->mocap_noise, "motion-capture position noise (std, m)")->capture_default_str();
  sim->add_option("--exposure", a->exposure, "motion blur: exposure time, s (0: off)")->capture_default_str();
  sim->add_option("--image-noise", a->image_noise, "image noise, grey levels (std; 0: off)")->capture_default_str();
  sim->add_option("--exposure-variation", a->exposure_variation, "slow gain change of every camera, +- this fraction (0: off)")->capture_default_str();
  sim->add_flag("--no-vignetting", a->no_vignetting, "flat lenses (no fall-off towards the image border)");
  sim->add_option("--supersampling", a->supersampling, "rays per pixel side, 1..4 (1: one ray through a band-limited texture)")->capture_default_str();
  sim->add_option("--oracle-tracks", a->oracle_tracks, "also write the exact observations of N scene points per camera (/sim/tracks; omni vio --oracle-tracks)")
      ->capture_default_str();
  sim->add_flag("--lidar", a->lidar, "simulate a Mid-360-like LiDAR (10 Hz, /lidar/points)");
  sim->add_flag("--strict", a->strict, "refuse a rig whose T_cn_cnm1 chain contradicts its T_cam_imu (default: warn)");
  sim->add_option("--compression", a->compression, "chunk compression: lz4 (as the recorder writes a flight), zstd or none")->capture_default_str();
  sim->add_option("--out", a->out, "output log (.mcap)")->required();
  sim->add_option("--gt-cloud", a->gt_cloud, "write the scene's surface cloud (.ply or .pcd)");
  sim->add_option("--gt-tum", a->gt_tum, "write the IMU's ground-truth trajectory (TUM)");
  sim->callback([=] {
    auto fail = [&](const Status& s) {
      LogError("{}", s.message());
      *exit_code = 1;
    };
    Result<sim::SimOptions> opts = ToSimOptions(*a);
    if (!opts.ok()) return fail(opts.status());
    const sim::SimOptions& o = *opts;
    Result<Rig> rig = LoadRig(a->rig, a->imu);  // The default names the shipped rig (any working folder).
    if (!rig.ok()) return fail(rig.status());
    if (Status s = CheckRigExtrinsics(*rig, a->rig, a->strict); !s.ok()) return fail(s);
    Result<sim::SimSummary> r = sim::Simulate(*rig, o, a->out, a->gt_tum, a->gt_cloud);
    if (!r.ok()) return fail(r.status());
    std::cout << a->out << ": " << r->ToText();
  });
}

}  // namespace omni::apps
