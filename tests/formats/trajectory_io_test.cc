// Trajectory files: exact stamps, full-precision round trips, Motive CSV with rigid bodies and
// units, and clear errors for malformed files.
#include "omni/formats/trajectory_io.h"

#include <gtest/gtest.h>

#include "omni/core/file_util.h"
#include "test_data.h"

namespace omni::formats {
namespace {

std::string Write(const std::string& name, const std::string& text) {
  static const std::string dir = testing::MakeTempDir();
  const std::string path = dir + "/" + name;
  EXPECT_TRUE(WriteFileAtomically(path, text).ok());
  return path;
}

TEST(Tum, RoundTripIsExact) {
  std::vector<StampedPose> poses;
  for (int i = 0; i < 50; ++i) {
    const Eigen::Quaterniond q = Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * i, Eigen::Vector3d(1, 2, 3).normalized()));
    poses.push_back({1403715273262142976LL + i * 5000001LL, SE3(q, Eigen::Vector3d(0.1 * i, -1.0 / 3.0, M_PI))});
  }
  const std::string path = Write("t.tum", ToTumText(poses));
  auto back = ReadTumTrajectory(path);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  ASSERT_EQ(back->size(), poses.size());
  for (size_t i = 0; i < poses.size(); ++i) {
    EXPECT_EQ((*back)[i].t_ns, poses[i].t_ns);
    EXPECT_EQ((*back)[i].pose.translation(), poses[i].pose.translation());
    EXPECT_LT(((*back)[i].pose.so3().coeffs() - poses[i].pose.so3().coeffs()).norm(), 1e-15);
  }
}

TEST(Tum, BadFilesNameTheLine) {
  auto cols = ReadTumTrajectory(Write("a.tum", "# header\n1.0 0 0 0 0 0 0 1\n2.0 0 0 0 0 0 1\n"));
  ASSERT_FALSE(cols.ok());
  EXPECT_NE(cols.status().message().find("a.tum:3: expected 8 columns"), std::string::npos) << cols.status().message();
  auto mono = ReadTumTrajectory(Write("b.tum", "1.0 0 0 0 0 0 0 1\n0.5 0 0 0 0 0 0 1\n"));
  ASSERT_FALSE(mono.ok());
  EXPECT_NE(mono.status().message().find("b.tum:2"), std::string::npos);
  EXPECT_NE(mono.status().message().find("not monotonic"), std::string::npos);
  auto quat = ReadTumTrajectory(Write("c.tum", "1.0 0 0 0 0 0 0 2\n"));
  ASSERT_FALSE(quat.ok());
  EXPECT_NE(quat.status().message().find("quaternion norm"), std::string::npos);
  auto num = ReadTumTrajectory(Write("d.tum", "1.0 0 x 0 0 0 0 1\n"));
  ASSERT_FALSE(num.ok());
  EXPECT_NE(num.status().message().find("'x'"), std::string::npos);
  EXPECT_FALSE(ReadTumTrajectory(Write("e.tum", "# only a comment\n")).ok());
}

TEST(EurocGroundTruth, ReadsWFirstQuaternionsAndIgnoresExtraColumns) {
  const std::string path = testing::SharedData("euroc_v1_01_micro/groundtruth_V1_01_easy_camrate_open_vins.csv");
  OMNI_REQUIRE_DATA(path);
  auto poses = ReadTrajectory(path);  // Detected as EuRoC CSV (17 columns).
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  EXPECT_EQ(poses->front().t_ns, 1403715273262142976LL);
  EXPECT_NEAR(poses->front().pose.so3().w(), 0.069433, 1e-5);
  EXPECT_NEAR(poses->front().pose.so3().x(), -0.824237, 1e-5);
  const std::string out = Write("gt.csv", "");
  ASSERT_TRUE(WriteEurocGroundTruth(out, *poses).ok());
  auto back = ReadEurocGroundTruth(out);
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->size(), poses->size());
  EXPECT_EQ((*back)[3].pose.translation(), (*poses)[3].pose.translation());
}

TEST(MocapCsv, MotiveExportWithTwoBodiesAndMillimetres) {
  const std::string motive =
      "Format Version,1.23,Take Name,flight,Capture Frame Rate,100.000000,Rotation Type,Quaternion,Length Units,Millimeters\n"
      "\n"
      ",,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body\n"
      ",Type,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body\n"
      ",Name,wand,wand,wand,wand,wand,wand,wand,drone,drone,drone,drone,drone,drone,drone\n"
      ",ID,1,1,1,1,1,1,1,2,2,2,2,2,2,2\n"
      ",,Rotation,Rotation,Rotation,Rotation,Position,Position,Position,Rotation,Rotation,Rotation,Rotation,Position,Position,Position\n"
      "Frame,Time (Seconds),X,Y,Z,W,X,Y,Z,X,Y,Z,W,X,Y,Z\n"
      "0,0.000000,0,0,0,1,0,0,0,0,0,0,1,1000.0,2000.0,500.0\n"
      "1,0.010000,0,0,0,1,0,0,0,,,,,,,\n"
      "2,0.020000,0,0,0,1,0,0,0,0,0,0.7071068,0.7071068,1010.0,2000.0,500.0\n";
  auto poses = ReadMocapCsv(Write("motive.csv", motive), MocapCsvOptions{"drone"});
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  ASSERT_EQ(poses->size(), 2u);  // Frame 1: drone not tracked, skipped (and logged).
  EXPECT_EQ((*poses)[1].t_ns, 20'000'000);
  EXPECT_NEAR((*poses)[1].pose.translation().x(), 1.010, 1e-12);
  EXPECT_NEAR((*poses)[1].pose.so3().z(), 0.7071068, 1e-6);
  auto first = ReadMocapCsv(Write("motive2.csv", motive));  // Default: the first body.
  ASSERT_TRUE(first.ok());
  EXPECT_EQ(first->size(), 3u);
  auto missing = ReadMocapCsv(Write("motive3.csv", motive), MocapCsvOptions{"cat"});
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("'cat'"), std::string::npos);
}

TEST(MocapCsv, PlainColumns) {
  auto poses = ReadTrajectory(Write("plain.csv", "t,x,y,z,qx,qy,qz,qw\n0.5,1,2,3,0,0,0,1\n0.6,1,2,3,0,0,0,1\n"));
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  EXPECT_EQ(poses->size(), 2u);
  EXPECT_EQ((*poses)[0].t_ns, 500'000'000);
}

}  // namespace
}  // namespace omni::formats
