// omni import euroc DIR --out LOG [--gt FILE]; omni export tum|euroc LOG ...
#include <iostream>

#include "args.h"
#include "command_table.h"
#include "commands.h"
#include "omni/core/logging.h"
#include "omni/formats/euroc.h"
#include "omni/formats/log.h"
#include "omni/formats/rosbag_import.h"
#include "omni/formats/trajectory_io.h"

namespace omni::apps {

namespace {

struct ImportArgs {
  std::string dir, out, gt, compression = "lz4";
};
struct ExportArgs {
  std::string log, topic = formats::kMocapTopic, out;
};

// omni import euroc DIR --out LOG [--gt FILE] [--compression C]
void AddImportEuroc(CLI::App* import, int* exit_code) {
  auto ia = std::make_shared<ImportArgs>();
  CLI::App* euroc = import->add_subcommand("euroc", "Import a EuRoC / ASL (or TUM-VI) folder: cameras, IMU, ground truth, calibration");
  euroc->add_option("DIR", ia->dir, "dataset folder (holding mav0/)")->required();
  euroc->add_option("--out", ia->out, "output log (.mcap)")->required();
  euroc->add_option("--gt", ia->gt, "ground truth (TUM or EuRoC CSV); default: mav0/state_groundtruth_estimate0/data.csv");
  euroc->add_option("--compression", ia->compression, "chunk compression: lz4 (as the recorder and omni sim write), zstd (smaller, slower to write) or none")
      ->capture_default_str();
  euroc->callback([=] {
    formats::EurocImportOptions o;
    o.gt_path = ia->gt;
    Result<formats::Compression> c = formats::CompressionFromString(ia->compression);
    if (!c.ok()) {
      LogError("--compression: {}", c.status().message());
      *exit_code = 1;
      return;
    }
    o.log.mcap.compression = *c;
    Result<formats::EurocImportSummary> r = formats::ImportEuroc(ia->dir, ia->out, o);
    if (!r.ok()) {
      LogError("{}", r.status().message());
      *exit_code = 1;
      return;
    }
    std::cout << ia->out << ": " << r->ToText();
  });
}

// omni import rosbag BAG... --camchain CAMCHAIN [--imu IMU] [--topics ...] --out LOG
void AddImportRosbag(CLI::App* import, int* exit_code) {
  struct RosbagArgs {
    formats::RosbagImportOptions o;
    std::string out, compression = "lz4";
  };
  auto ra = std::make_shared<RosbagArgs>();
  CLI::App* rosbag =
      import->add_subcommand("rosbag", "Import ROS 1 or ROS 2 bags (raw or compressed images per camera, IMU, poses) into a log, frame sets by stamp");
  rosbag->add_option("BAG", ra->o.bags, "ROS 1 bag files (format 2.0; split pieces in order) or ROS 2 bags (folder with metadata.yaml, .db3, .mcap)")
      ->required();
  rosbag->add_option("--camchain", ra->o.calib_path, "Kalibr camchain(-imucam): camera models, extrinsics and rostopic fields (required)");
  AddRenamedOption(rosbag, "--calib", "--camchain", &ra->o.calib_path);
  rosbag->add_option("--imu", ra->o.imu_path, "Kalibr IMU noise file");
  rosbag->add_option("--topics", ra->o.camera_topics, "camera topics, one per camera (default: the camchain's rostopic)")->delimiter(',');
  rosbag->add_option("--imu-topic", ra->o.imu_topic, "IMU topic (default: the bag's only sensor_msgs/Imu)");
  rosbag->add_option("--pose-topics", ra->o.pose_topics, "pose topics to copy (default: every PoseStamped, Odometry, ... topic)")->delimiter(',');
  rosbag->add_option("--tolerance", ra->o.set_tolerance_s, "images closer than this (s) form one frame set")->capture_default_str();
  rosbag->add_option("--out", ra->out, "output log (.mcap)")->required();
  rosbag->add_option("--compression", ra->compression, "chunk compression: lz4 (as the recorder and omni sim write), zstd (smaller, slower to write) or none")
      ->capture_default_str();
  rosbag->callback([=] {
    if (Status s = RequireFlag(ra->o.calib_path, "--camchain"); !s.ok()) {
      LogError("{}", s.message());
      *exit_code = 1;
      return;
    }
    Result<formats::Compression> c = formats::CompressionFromString(ra->compression);
    if (!c.ok()) {
      LogError("--compression: {}", c.status().message());
      *exit_code = 1;
      return;
    }
    ra->o.log.mcap.compression = *c;
    Result<formats::RosbagImportSummary> r = formats::ImportRosbag(ra->o, ra->out);
    if (!r.ok()) {
      LogError("{}", r.status().message());
      *exit_code = 1;
      return;
    }
    std::cout << ra->out << ": " << r->ToText();
  });
}

// omni export tum LOG [--topic T] --out FILE
void AddExportTum(CLI::App* exp, int* exit_code) {
  auto ta = std::make_shared<ExportArgs>();
  CLI::App* tum = exp->add_subcommand("tum", "Write a pose topic (PoseStamped or Odometry) as a TUM trajectory");
  tum->add_option("LOG", ta->log, "log (.mcap)")->required();
  tum->add_option("--topic", ta->topic, "pose or odometry topic")->capture_default_str();
  tum->add_option("--out", ta->out, "TUM file (t x y z qx qy qz qw)")->required();
  tum->callback([=] {
    Result<std::unique_ptr<formats::LogReader>> reader = formats::LogReader::Open(ta->log);
    if (!reader.ok()) {
      LogError("{}", reader.status().message());
      *exit_code = 1;
      return;
    }
    std::vector<formats::StampedPose> poses;
    formats::LogReader::Callbacks cb;
    cb.on_pose = [&](const std::string& topic, const formats::StampedPose& p) {
      if (topic == ta->topic) poses.push_back(p);
      return Status::Ok();
    };
    Status s = (*reader)->Read(cb);
    if (s.ok() && poses.empty()) s = NotFoundError(ta->log + ": no poses on topic '" + ta->topic + "'");
    if (s.ok()) s = formats::WriteTumTrajectory(ta->out, poses);
    if (!s.ok()) {
      LogError("{}", s.message());
      *exit_code = 1;
      return;
    }
    LogInfo("{} poses written to {}", poses.size(), ta->out);
  });
}

// omni export euroc LOG --out DIR
void AddExportEuroc(CLI::App* exp, int* exit_code) {
  auto ea = std::make_shared<ExportArgs>();
  CLI::App* eu = exp->add_subcommand("euroc", "Write a log as a EuRoC / ASL folder (PNG images, CSV, sensor.yaml)");
  eu->add_option("LOG", ea->log, "log (.mcap)")->required();
  eu->add_option("--out", ea->out, "output folder")->required();
  eu->callback([=] {
    Result<formats::EurocExportSummary> r = formats::ExportEuroc(ea->log, ea->out);
    if (!r.ok()) {
      LogError("{}", r.status().message());
      *exit_code = 1;
      return;
    }
    std::cout << ea->out << ": " << r->images << " images, " << r->imu_samples << " IMU samples, " << r->gt_poses << " ground-truth poses\n";
  });
}

}  // namespace

void RegisterConvertCommands(CLI::App& app, int* exit_code) {
  CLI::App* import = app.add_subcommand("import", std::string(CommandSummary("import")));
  import->require_subcommand(1);
  AddImportEuroc(import, exit_code);
  AddImportRosbag(import, exit_code);
  CLI::App* exp = app.add_subcommand("export", std::string(CommandSummary("export")));
  exp->require_subcommand(1);
  AddExportTum(exp, exit_code);
  AddExportEuroc(exp, exit_code);
}

}  // namespace omni::apps
