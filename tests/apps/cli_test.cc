// The omni command end to end: camera project/unproject round trip through files, calib show, and
// bad input giving a non-zero exit code, a message naming the problem and no output file.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>

#include <nlohmann/json.hpp>

#include <fstream>
#include <sstream>

#include "omni/core/csv.h"
#include "omni/core/file_util.h"
#include "omni/core/rig.h"
#include "omni/core/se3.h"
#include "omni/formats/log.h"
#include "omni/formats/pointcloud_io.h"

#include <fmt/format.h>
#include "test_data.h"

namespace omni {
namespace {

using RunResult = testing::CommandRun;
RunResult RunOmni(const std::string& args) { return testing::RunBinary(OMNI_BINARY, args); }

// The front lists every command and hands each to its tool, which knows it (its --help works and
// names it), unknown commands are refused as CLI11 refuses them, --log-level before the command
// travels on.
TEST(Cli, HelpListsSubcommands) {
  const RunResult r = RunOmni("--help");
  EXPECT_EQ(r.exit_code, 0);
  for (const char* command : {"calib", "camera", "info", "recover", "import", "export", "eval", "sim", "depth", "vio", "batch", "record", "devices", "live"}) {
    EXPECT_NE(r.output.find(std::string("\n  ") + command + " "), std::string::npos) << command;
    const RunResult help = RunOmni(std::string(command) + " --help");
    EXPECT_EQ(help.exit_code, 0) << command << ": " << help.output;
    EXPECT_NE(help.output.find(std::string(" ") + command), std::string::npos) << help.output;
  }
  for (const char* sub :
       {"eval ate --help", "eval rpe --help", "eval table --help", "eval cloud --help", "calib run --help", "calib detect --help", "calib report --help",
        "calib compare --help", "calib show --help", "--log-level warning camera project --help", "--log-level=error info --help"}) {
    EXPECT_EQ(RunOmni(sub).exit_code, 0) << sub;
  }
  const RunResult unknown = RunOmni("bogus");
  EXPECT_EQ(unknown.exit_code, 64);
  EXPECT_NE(unknown.output.find("'bogus' is not a subcommand"), std::string::npos) << unknown.output;
  EXPECT_EQ(RunOmni("").exit_code, 64);
  // A tool's own usage errors (a missing required flag, an unknown one) are 64 too, and say which.
  const RunResult missing = RunOmni("eval ate --ref x.tum");
  EXPECT_EQ(missing.exit_code, 64) << missing.output;
  EXPECT_NE(missing.output.find("--est"), std::string::npos) << missing.output;
  EXPECT_EQ(RunOmni("info --no-such-flag x.mcap").exit_code, 64);
  // --help lists the exit codes.
  for (const char* code : {"\n  0 ", "\n  1 ", "\n  2 ", "\n  3 ", "\n  64 "}) EXPECT_NE(r.output.find(code), std::string::npos) << code;
  EXPECT_NE(RunOmni("--version").output.find("omni 0."), std::string::npos);
}

// Each tool loads only the libraries of its commands (startup is most of a short command's time):
// the front none of the heavy ones, `omni info` no OpenCV, `omni eval ate` no PCL (only `eval cloud`
// needs it), `omni sim` no Ceres or PCL. Read from the executables' ELF dynamic sections.
TEST(Cli, EachToolLoadsOnlyWhatItsCommandsNeed) {
  const std::string dir = std::filesystem::path(OMNI_BINARY).parent_path().string();
  auto needed = [&](const std::string& exe) {
    std::string out;
    EXPECT_EQ(testing::RunCommand("readelf -d " + dir + "/" + exe, &out), 0) << out;
    return out;
  };
  const std::string front = needed("omni");
  for (const char* heavy : {"opencv", "pcl", "ceres", "octomap", "sqlite", "yaml"}) {
    EXPECT_EQ(front.find(heavy), std::string::npos) << "omni needs " << heavy;
  }
  EXPECT_EQ(needed("omni-log").find("opencv"), std::string::npos);
  EXPECT_EQ(needed("omni-eval-trajectory").find("pcl"), std::string::npos);
  EXPECT_NE(needed("omni-eval").find("pcl"), std::string::npos);  // So the check above can fail.
  const std::string sim = needed("omni-sim");
  EXPECT_EQ(sim.find("ceres"), std::string::npos);
  EXPECT_EQ(sim.find("pcl"), std::string::npos);
  EXPECT_EQ(sim.find("imgcodecs"), std::string::npos);
  EXPECT_EQ(needed("omni-vio").find("octomap"), std::string::npos);
  EXPECT_EQ(needed("omni-calib-files").find("opencv"), std::string::npos);  // calib show / extract.
  EXPECT_NE(needed("omni-calib").find("opencv_aruco"), std::string::npos);
}

// The front hands each tool glibc's malloc on transparent huge pages (apps/src/malloc_tunables.h)
// and keeps what the user set: seen by a stand-in tool beside a copy of the front that prints its
// environment's GLIBC_TUNABLES.
TEST(Cli, TheFrontAsksForHugePagesUnlessTheUserSaidOtherwise) {
  const std::string dir = testing::MakeTempDir();
  std::filesystem::copy_file(OMNI_BINARY, dir + "/omni");
  { std::ofstream(dir + "/omni-log") << "#!/bin/sh\necho \"tunables=[$GLIBC_TUNABLES]\"\n"; }
  std::filesystem::permissions(dir + "/omni-log", std::filesystem::perms::owner_all);
  auto seen = [&](const std::string& env) {
    std::string out;
    EXPECT_EQ(testing::RunCommand(env + " " + dir + "/omni info x.mcap", &out), 0) << out;
    return out;
  };
  EXPECT_NE(seen("env -u GLIBC_TUNABLES").find("tunables=[glibc.malloc.hugetlb=1]"), std::string::npos);
  EXPECT_NE(seen("GLIBC_TUNABLES=").find("tunables=[glibc.malloc.hugetlb=1]"), std::string::npos);
  EXPECT_NE(seen("GLIBC_TUNABLES=glibc.malloc.hugetlb=0").find("tunables=[glibc.malloc.hugetlb=0]"), std::string::npos);
  EXPECT_NE(seen("GLIBC_TUNABLES=glibc.malloc.check=0").find("tunables=[glibc.malloc.check=0:glibc.malloc.hugetlb=1]"), std::string::npos);
  EXPECT_NE(seen("GLIBC_TUNABLES=glibc.malloc.check=0:glibc.malloc.hugetlb=0").find("tunables=[glibc.malloc.check=0:glibc.malloc.hugetlb=0]"),
            std::string::npos);
}

// omni calib's errors name the file or key: a target file with a typo, a log that is not there,
// a stage name that does not exist; compare of two real calibrations prints per camera.
TEST(Cli, CalibErrorsNameTheProblem) {
  const std::string dir = testing::MakeTempDir();
  { std::ofstream(dir + "/t.yaml") << "target_type: aprilgrid\ntagCols: 6\ntagRows: 6\ntagSize: 0.088\ntagSpaceing: 0.3\n"; }
  RunResult r = RunOmni("calib run " + dir + "/none.mcap --target " + dir + "/t.yaml --out " + dir + "/out");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("tagSpaceing"), std::string::npos) << r.output;
  { std::ofstream(dir + "/t.yaml") << "target_type: aprilgrid\ntagCols: 6\ntagRows: 6\ntagSize: 0.088\ntagSpacing: 0.3\n"; }
  r = RunOmni("calib run " + dir + "/none.mcap --target " + dir + "/t.yaml --out " + dir + "/out");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("none.mcap"), std::string::npos) << r.output;
  r = RunOmni("calib run " + dir + "/none.mcap --target " + dir + "/t.yaml --out " + dir + "/out --from everything");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("--from"), std::string::npos) << r.output;
  r = RunOmni("calib compare hw/omninxt/fisheye_cams.yaml hw/omninxt/fisheye_cams.yaml");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("cam3: projections differ by 0.000 px rms"), std::string::npos) << r.output;
}

// Files as other tools write them: numpy's %.18e stamps with a repeated stamp (as evo's V102.txt),
// a KITTI pair, a LAS reference against a binary_compressed PCD estimate.
TEST(Cli, EvalReadsOtherToolsFiles) {
  const std::string dir = testing::MakeTempDir();
  std::string ref, est, kitti;
  for (int i = 0; i < 200; ++i) {
    const double t = 1403715529.1 + 0.05 * i, x = 0.01 * i, y = std::sin(0.05 * i);
    ref += fmt::format("{:.18e} {:.18e} {:.18e} 1.0e+00 0 0 0 1\n", t, x, y);
    if (i == 50) ref += fmt::format("{:.18e} {:.18e} {:.18e} 1.0e+00 0 0 0 1\n", t, x, y);  // Repeated.
    est += fmt::format("{:.6f} {} {} 1.002 0 0 0 1\n", t + 0.001, x, y);
    kitti += fmt::format("1 0 0 {} 0 1 0 {} 0 0 1 1\n", x, y);
  }
  ASSERT_TRUE(WriteFileAtomically(dir + "/ref.txt", ref).ok());
  ASSERT_TRUE(WriteFileAtomically(dir + "/est.txt", est).ok());
  ASSERT_TRUE(WriteFileAtomically(dir + "/k.txt", kitti).ok());
  RunResult r = RunOmni("eval ate --ref " + dir + "/ref.txt --est " + dir + "/est.txt --align none --json " + dir + "/ate.json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("warning: " + dir + "/ref.txt: 1 repeated stamps"), std::string::npos) << r.output;
  auto j = nlohmann::json::parse(*ReadFileToString(dir + "/ate.json"));
  EXPECT_EQ(j["n"].get<int>(), 200);
  EXPECT_NEAR(j["translation"]["rmse"].get<double>(), 0.002, 1e-9);
  ASSERT_EQ(j["warnings"].size(), 2u);  // The repeat; the estimate's 6 decimals.
  r = RunOmni("eval ate --ref " + dir + "/k.txt --est " + dir + "/k.txt --align none");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("APE (200 pairs"), std::string::npos) << r.output;
  r = RunOmni("eval ate --ref " + dir + "/k.txt --est " + dir + "/est.txt");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("--ref-times"), std::string::npos) << r.output;
  formats::PointCloud c;
  for (int i = 0; i < 2000; ++i) c.points.emplace_back(0.01f * (i % 50), 0.01f * (i / 50), 1.0f);
  ASSERT_TRUE(formats::WriteLas(dir + "/ref.las", c).ok());
  ASSERT_TRUE(formats::WritePcd(dir + "/est.pcd", c, formats::PcdData::kBinaryCompressed).ok());
  r = RunOmni("eval cloud --ref " + dir + "/ref.las --est " + dir + "/est.pcd --json " + dir + "/cloud.json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunOmni("eval cloud --ref " + dir + "/scan.laz --est " + dir + "/est.pcd");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("las2las"), std::string::npos) << r.output;
}

TEST(Cli, ProjectThenUnprojectRoundTrips) {
  const std::string dir = testing::MakeTempDir();
  std::string points = "x,y,z\n";
  std::vector<Eigen::Vector3d> pts = {{0.1, -0.2, 1.0}, {1.0, 0.5, -0.2}, {0.0, 0.0, -1.0}, {-2.0, 0.3, 0.5}};
  for (const auto& p : pts) points += std::to_string(p.x()) + "," + std::to_string(p.y()) + "," + std::to_string(p.z()) + "\n";
  ASSERT_TRUE(WriteFileAtomically(dir + "/pts.csv", points).ok());
  RunResult r = RunOmni("camera project --camchain hw/omninxt/fisheye_cams.yaml --cam 1 --points " + dir + "/pts.csv --out " + dir + "/uv.csv");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  auto uv = ReadNumericTable(dir + "/uv.csv", {2, false});
  ASSERT_TRUE(uv.ok()) << uv.status().ToString();
  ASSERT_EQ(uv->rows.size(), pts.size());
  // Straight behind the camera is outside the MEI domain: nan,nan.
  EXPECT_TRUE(std::isnan(uv->rows[2][0]) && std::isnan(uv->rows[2][1]));
  // The same numbers as the library.
  auto rig = LoadCalibration("hw/omninxt/fisheye_cams.yaml");
  ASSERT_TRUE(rig.ok());
  Eigen::Vector2d expected;
  ASSERT_TRUE(rig->cameras[1].model->Project(pts[1], &expected));
  EXPECT_EQ(uv->rows[1][0], expected.x());
  EXPECT_EQ(uv->rows[1][1], expected.y());

  r = RunOmni("camera unproject --camchain hw/omninxt/fisheye_cams.yaml --cam 1 --points " + dir + "/uv.csv --out " + dir + "/rays.csv");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  auto rays = ReadNumericTable(dir + "/rays.csv", {3, false});
  ASSERT_TRUE(rays.ok());
  for (size_t i = 0; i < pts.size(); ++i) {
    if (i == 2) {
      EXPECT_TRUE(std::isnan(rays->rows[i][0]));
      continue;
    }
    const Eigen::Vector3d ray(rays->rows[i][0], rays->rows[i][1], rays->rows[i][2]);
    EXPECT_LT((ray - pts[i].normalized()).norm(), 1e-8) << i;
  }
}

TEST(Cli, BadInputFailsCleanly) {
  const std::string dir = testing::MakeTempDir();
  ASSERT_TRUE(WriteFileAtomically(dir + "/bad.csv", "1,2,3\n4,five,6\n").ok());
  RunResult r = RunOmni("camera project --camchain hw/omninxt/fisheye_cams.yaml --points " + dir + "/bad.csv --out " + dir + "/out.csv");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("bad.csv:2: column 2: 'five' is not a number"), std::string::npos) << r.output;
  EXPECT_FALSE(testing::PathExists(dir + "/out.csv")) << "no partial output";

  ASSERT_TRUE(WriteFileAtomically(dir + "/ok.csv", "1,2,3\n").ok());
  r = RunOmni("camera project --camchain hw/omninxt/fisheye_cams.yaml --cam 7 --points " + dir + "/ok.csv");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--cam 7"), std::string::npos) << r.output;

  r = RunOmni("camera project --camchain " + dir + "/missing.yaml --points " + dir + "/ok.csv");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("missing.yaml"), std::string::npos) << r.output;

  r = RunOmni("camera project --camchain hw/omninxt/fisheye_cams.yaml");  // --points missing.
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("--points"), std::string::npos) << r.output;
}

// A rig whose camera chain contradicts its IMU extrinsics: omni sim warns and goes on, --strict
// refuses it naming the file and the camera (the same check runs in vio, depth, live, record).
TEST(Cli, ContradictingRigIsWarnedOrRefused) {
  const std::string dir = testing::MakeTempDir();
  Result<Rig> rig = LoadKalibrCamchain("hw/omninxt/fisheye_cams.yaml");
  ASSERT_TRUE(rig.ok());
  rig->cameras[3].T_cn_cnm1 = SE3(ExpSO3(Eigen::Vector3d(0, 2.1, 0)), Eigen::Vector3d::Zero()) * *rig->cameras[3].T_cn_cnm1;
  ASSERT_TRUE(SaveKalibrCamchain(*rig, dir + "/bad.yaml").ok());
  RunResult r = RunOmni("sim --rig " + dir + "/bad.yaml --duration 5 --resolution 160x90 --out " + dir + "/f.mcap");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("cam3: T_cn_cnm1 differs from T_cam_imu"), std::string::npos) << r.output;
  // --rig is the old name of --camchain: still taken, with a warning naming the new one.
  EXPECT_NE(r.output.find("--rig is now --camchain"), std::string::npos) << r.output;
  r = RunOmni("sim --camchain " + dir + "/bad.yaml --duration 5 --resolution 160x90 --strict --out " + dir + "/g.mcap");
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find(dir + "/bad.yaml"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir + "/g.mcap"));
  // The log's own rig (rendered at 160x90) with the same contradiction, as --camchain of omni vio.
  auto log = formats::LogReader::Open(dir + "/f.mcap");
  ASSERT_TRUE(log.ok() && (*log)->rig().ok());
  Rig log_rig = *(*log)->rig();
  log_rig.cameras[3].T_cn_cnm1 = SE3(ExpSO3(Eigen::Vector3d(0, 2.1, 0)), Eigen::Vector3d::Zero()) * *log_rig.cameras[3].T_cn_cnm1;
  ASSERT_TRUE(SaveKalibrCamchain(log_rig, dir + "/bad_log_rig.yaml").ok());
  r = RunOmni("vio " + dir + "/f.mcap --camchain " + dir + "/bad_log_rig.yaml --out " + dir + "/t.tum --strict");
  EXPECT_NE(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("cam3: T_cn_cnm1"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir + "/t.tum"));
}

TEST(Cli, CalibShowSummarizesTheReferenceRig) {
  const RunResult r = RunOmni("calib show hw/omninxt/fisheye_cams.yaml --imu hw/omninxt/imu.yaml");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("4 camera(s) + IMU"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("omni-radtan 1280x720"), std::string::npos);
  EXPECT_NE(r.output.find("cam0-cam1: baseline 0.14"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("500.0 Hz"), std::string::npos);
  EXPECT_NE(RunOmni("calib show /nonexistent.yaml").exit_code, 0);
}

}  // namespace
}  // namespace omni

namespace omni {
namespace {

TEST(Cli, ImportInfoExportRecover) {
  const std::string euroc = testing::SharedData("euroc_v1_01_micro");
  OMNI_REQUIRE_DATA(euroc);
  const std::string dir = testing::MakeTempDir();
  RunResult r =
      RunOmni("import euroc " + euroc + " --out " + dir + "/v1.mcap --gt " + euroc + "/groundtruth_V1_01_easy_raw_tum_from_open_vins.txt --compression lz4");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("95 frame sets"), std::string::npos) << r.output;

  r = RunOmni("info " + dir + "/v1.mcap --json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("\"compression\": \"lz4\""), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("\"complete\": 95"), std::string::npos) << r.output;

  r = RunOmni("export tum " + dir + "/v1.mcap --out " + dir + "/gt.tum");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(testing::PathExists(dir + "/gt.tum"));
  r = RunOmni("export tum " + dir + "/v1.mcap --topic /nothing --out " + dir + "/none.tum");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("no poses on topic '/nothing'"), std::string::npos) << r.output;
  EXPECT_FALSE(testing::PathExists(dir + "/none.tum"));

  r = RunOmni("export euroc " + dir + "/v1.mcap --out " + dir + "/euroc");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("190 images"), std::string::npos) << r.output;

  // Cut the log: info reports problems (exit 2), recover saves what it can (exit 3).
  std::string bytes;
  {
    std::ifstream in(dir + "/v1.mcap", std::ios::binary);
    bytes.assign(std::istreambuf_iterator<char>(in), {});
  }
  {
    std::ofstream out(dir + "/cut.mcap", std::ios::binary);
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size() * 2 / 3));
  }
  r = RunOmni("info " + dir + "/cut.mcap");
  EXPECT_EQ(r.exit_code, 2) << r.output;
  EXPECT_NE(r.output.find("truncated"), std::string::npos) << r.output;
  r = RunOmni("recover " + dir + "/cut.mcap --out " + dir + "/fixed.mcap");
  EXPECT_EQ(r.exit_code, 3) << r.output;
  EXPECT_NE(r.output.find("lost:"), std::string::npos) << r.output;
  r = RunOmni("info " + dir + "/fixed.mcap");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  r = RunOmni("recover " + dir + "/v1.mcap --out " + dir + "/same.mcap");
  EXPECT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("nothing lost"), std::string::npos) << r.output;

  r = RunOmni("info " + dir + "/gt.tum");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.output.find("not an MCAP file"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace omni

namespace omni {
namespace {

TEST(Cli, EvalAteRpeTableAndCloud) {
  const std::string dir = testing::MakeTempDir();
  // A reference loop and a copy moved by a rigid transform plus a scale (sim3 undoes both).
  std::string ref, est;
  for (int i = 0; i < 400; ++i) {
    const double t = 0.05 * i, x = 3 * std::cos(0.2 * t), y = 2 * std::sin(0.4 * t), z = 1.0;
    ref += fmt::format("{:.3f} {:.9f} {:.9f} {:.9f} 0 0 0 1\n", 100 + t, x, y, z);
    est += fmt::format("{:.3f} {:.9f} {:.9f} {:.9f} 0 0 0.7071067811865476 0.7071067811865476\n", 100 + t, -2 * y + 1, 2 * x - 3, 2 * z);
  }
  ASSERT_TRUE(WriteFileAtomically(dir + "/ref.tum", ref).ok());
  ASSERT_TRUE(WriteFileAtomically(dir + "/est.tum", est).ok());
  RunResult r = RunOmni("eval ate --ref " + dir + "/ref.tum --est " + dir + "/est.tum --align sim3 --json " + dir + "/ate.json --report " + dir +
                        "/ate.html --sequence loop --method test");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  auto json = ReadFileToString(dir + "/ate.json");
  ASSERT_TRUE(json.ok());
  EXPECT_NE(json->find("\"scale\": 0.5"), std::string::npos) << *json;
  EXPECT_TRUE(testing::PathExists(dir + "/ate.html"));
  r = RunOmni("eval rpe --ref " + dir + "/ref.tum --est " + dir + "/est.tum --align sim3 --delta 10 --delta-unit frames --json " + dir + "/rpe.json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunOmni("eval table " + dir + "/ate.json " + dir + "/rpe.json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("| loop | test | ATE | sim3 | 0.0000 |"), std::string::npos) << r.output;
  r = RunOmni("eval ate --ref " + dir + "/ref.tum --est " + dir + "/est.tum --align sideways");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("unknown alignment 'sideways'"), std::string::npos) << r.output;
  r = RunOmni("eval ate --ref " + dir + "/ref.tum --est " + dir + "/est.tum --t-offset 1000");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("no time overlap"), std::string::npos) << r.output;

  // Clouds: a plane sampled every 2 cm, and the same 1 cm closer to the origin.
  formats::PointCloud a, b;
  for (int i = 0; i < 100; ++i) {
    for (int j = 0; j < 100; ++j) {
      a.points.emplace_back(-1.0f + 0.02f * i, -1.0f + 0.02f * j, -1.0f);
      b.points.emplace_back(-1.0f + 0.02f * i, -1.0f + 0.02f * j, -0.99f);
    }
  }
  ASSERT_TRUE(formats::WritePly(dir + "/ref.ply", a).ok());
  ASSERT_TRUE(formats::WritePcd(dir + "/est.pcd", b).ok());
  r = RunOmni("eval cloud --ref " + dir + "/ref.ply --est " + dir + "/est.pcd --json " + dir + "/cloud.json --colored " + dir + "/err.ply --report " + dir +
              "/cloud.html");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("bias (signed, along reference normals) mean +0.0100"), std::string::npos) << r.output;
  auto colored = formats::ReadPly(dir + "/err.ply");
  ASSERT_TRUE(colored.ok());
  EXPECT_EQ(colored->colors.size(), 10000u);
  EXPECT_EQ(colored->scalar_name, "error_m");
}

// The depth pipeline end to end: a short simulated flight, omni depth with the ground-truth poses,
// omni eval cloud against the simulator's surface cloud.
TEST(Cli, SimDepthEvalCloud) {
  const std::string dir = testing::MakeTempDir();
  RunResult r =
      RunOmni("sim --scenario circle --duration 4.5 --resolution 640x360 --out " + dir + "/f.mcap --gt-tum " + dir + "/gt.tum --gt-cloud " + dir + "/gt.ply");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunOmni("depth " + dir + "/f.mcap --out-cloud " + dir + "/cloud.ply");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("need poses"), std::string::npos) << r.output;
  EXPECT_FALSE(testing::PathExists(dir + "/cloud.ply"));
  r = RunOmni("depth --dump-config");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("num_disparities: 64"), std::string::npos) << r.output;
  ASSERT_TRUE(WriteFileAtomically(dir + "/bad.yaml", "mapping:\n  voxel_size: 0.1\n").ok());
  r = RunOmni("depth " + dir + "/f.mcap --poses " + dir + "/gt.tum --out-cloud " + dir + "/cloud.ply --config " + dir + "/bad.yaml");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("mapping.voxel_size"), std::string::npos) << r.output;
  r = RunOmni("depth " + dir + "/f.mcap --poses " + dir + "/gt.tum --out-cloud " + dir + "/cloud.ply --out-octomap " + dir + "/map.bt --depth-dir " + dir +
              "/depth --every 3");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("3-0"), std::string::npos) << r.output;
  EXPECT_TRUE(testing::PathExists(dir + "/map.bt"));
  int exr = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/depth/pair_3-0")) {
    auto d = formats::ReadDepthExr(e.path().string());
    ASSERT_TRUE(d.ok()) << d.status().ToString();
    EXPECT_EQ(d->width, 320);
    EXPECT_EQ(d->height, 240);
    EXPECT_GT(std::count_if(d->depth.begin(), d->depth.end(), [](float z) { return std::isfinite(z) && z > 0.2f; }), 20000);
    ++exr;
  }
  EXPECT_EQ(exr, 31);  // 91 frame sets (0 to 4.5 s at 20 Hz), every 3rd.
  r = RunOmni("eval cloud --ref " + dir + "/gt.ply --est " + dir + "/cloud.ply --json " + dir + "/cloud.json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  Result<std::string> json = ReadFileToString(dir + "/cloud.json");
  ASSERT_TRUE(json.ok());
  const auto j = nlohmann::json::parse(*json);
  const double median = j["accuracy"]["median"].get<double>();
  std::printf("depth e2e: median accuracy %.4f m\n", median);
  EXPECT_LT(median, 0.05);
}

// Omni-VINS end to end: a short simulated flight, omni vio, omni eval ate against ground truth.
TEST(Cli, SimVioEvalAte) {
  const std::string dir = testing::MakeTempDir();
  RunResult r = RunOmni("sim --scenario infinity --yaw follow --duration 8 --resolution 640x360 --out " + dir + "/f.mcap --gt-tum " + dir + "/gt.tum");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  r = RunOmni("vio --dump-config");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("window: 10"), std::string::npos) << r.output;
  r = RunOmni("vio " + dir + "/f.mcap --cameras 0,x --out " + dir + "/v.tum");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("'x' is not a camera index"), std::string::npos) << r.output;
  r = RunOmni("vio " + dir + "/f.mcap --cameras 0,9 --out " + dir + "/v.tum");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("camera 9"), std::string::npos) << r.output;
  EXPECT_FALSE(testing::PathExists(dir + "/v.tum"));
  r = RunOmni("vio " + dir + "/f.mcap --out " + dir + "/v.tum --out-log " + dir + "/v.mcap");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("keyframes"), std::string::npos) << r.output;
  r = RunOmni("eval ate --ref " + dir + "/gt.tum --est " + dir + "/v.mcap --est-topic /vio/odometry --align se3 --json " + dir + "/ate.json");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  Result<std::string> json = ReadFileToString(dir + "/ate.json");
  ASSERT_TRUE(json.ok());
  const double rmse = nlohmann::json::parse(*json)["translation"]["rmse"].get<double>();
  std::printf("vio e2e: ATE %.4f m\n", rmse);
  EXPECT_LT(rmse, 0.05);  // Measured 0.008 m.
  // The log's calibration out as Kalibr files, back in through --camchain with the online
  // calibration on, and the refined calibration out.
  r = RunOmni("calib extract " + dir + "/f.mcap --out " + dir + "/cam.yaml --imu " + dir + "/imu.yaml");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_TRUE(LoadKalibrCamchain(dir + "/cam.yaml").ok());
  EXPECT_TRUE(LoadKalibrImu(dir + "/imu.yaml").ok());
  r = RunOmni("vio " + dir + "/f.mcap --camchain " + dir + "/cam.yaml --estimate-extrinsics --estimate-time-offset --out " + dir + "/v2.tum --out-camchain " +
              dir + "/refined.yaml");
  ASSERT_EQ(r.exit_code, 0) << r.output;
  EXPECT_NE(r.output.find("time offset (estimated)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("extrinsics (estimated)"), std::string::npos) << r.output;
  EXPECT_TRUE(LoadKalibrCamchain(dir + "/refined.yaml").ok());
  r = RunOmni("calib extract " + dir + "/missing.mcap --out " + dir + "/x.yaml");
  EXPECT_NE(r.exit_code, 0);
  EXPECT_NE(r.output.find("missing.mcap"), std::string::npos) << r.output;
  EXPECT_FALSE(testing::PathExists(dir + "/x.yaml"));
}

}  // namespace
}  // namespace omni
