// Trajectory files: exact stamps, full-precision round trips, Motive CSV with rigid bodies and
// units, and clear errors for malformed files.
#include "omni/formats/trajectory_io.h"

#include <gtest/gtest.h>

#include "omni/core/file_util.h"
#include "omni/core/time.h"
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
  auto quat = ReadTumTrajectory(Write("c.tum", "1.0 0 0 0 0 0 0 0\n"));
  ASSERT_FALSE(quat.ok());
  EXPECT_NE(quat.status().message().find("c.tum:1: quaternion norm 0 is not a rotation"), std::string::npos) << quat.status().message();
  auto num = ReadTumTrajectory(Write("d.tum", "1.0 0 x 0 0 0 0 1\n"));
  ASSERT_FALSE(num.ok());
  EXPECT_NE(num.status().message().find("'x'"), std::string::npos);
  EXPECT_FALSE(ReadTumTrajectory(Write("e.tum", "# only a comment\n")).ok());
}

TEST(Tum, ReadsWhatOtherToolsWrite) {
  // numpy.savetxt's default %.18e (evo's own writer, rpg_trajectory_evaluation's results), Java's
  // E notation, a leading '+', tabs; a quaternion a little off unit norm (normalized, counted).
  TrajectoryFileInfo info;
  auto poses = ReadTrajectory(Write("np.txt",
                                    "# timestamp tx ty tz qx qy qz qw\n"
                                    "1.403715529112143517e+09 1.000000000000000000e+00 -2.5e-01 +3 0 0 0 1\n"
                                    "1.4037155291621435E9\t1 -0.25 3 0 0 0.01 1.01\n"),
                              &info);
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  EXPECT_EQ(info.format, "tum");
  ASSERT_EQ(poses->size(), 2u);
  EXPECT_EQ((*poses)[0].t_ns, 1403715529112143517LL);
  EXPECT_EQ((*poses)[1].t_ns, 1403715529162143500LL);
  EXPECT_EQ((*poses)[0].pose.translation(), Eigen::Vector3d(1, -0.25, 3));
  EXPECT_EQ(info.stamp_decimals, 7);  // The second line's 17 digits: 100 ns.
  EXPECT_EQ(info.unnormalized_quaternions, 1u);
  EXPECT_NEAR((*poses)[1].pose.so3().norm(), 1.0, 1e-15);
  const auto w = info.Warnings("np.txt");
  ASSERT_EQ(w.size(), 2u);
  EXPECT_NE(w[1].find("7 decimals"), std::string::npos) << w[1];
  // Repeated and out-of-order stamps are kept in file order and counted.
  auto dup = ReadTrajectory(Write("dup.txt", "1.0 0 0 0 0 0 0 1\n1.0 1 0 0 0 0 0 1\n0.5 2 0 0 0 0 0 1\n2.0 3 0 0 0 0 0 1\n"), &info);
  ASSERT_TRUE(dup.ok()) << dup.status().ToString();
  ASSERT_EQ(dup->size(), 4u);
  EXPECT_EQ((*dup)[2].t_ns, 500'000'000);
  EXPECT_EQ(info.repeated_stamps, 1u);
  EXPECT_EQ(info.out_of_order_stamps, 1u);
  std::vector<StampedPose> sorted = *dup;
  EXPECT_EQ(SortByStamp(&sorted), 1u);
  ASSERT_EQ(sorted.size(), 3u);
  EXPECT_EQ(sorted[1].pose.translation().x(), 0.0);  // The first of the repeated stamp is kept.
}

TEST(Kitti, ReadsPosesWithAndWithoutTimes) {
  std::vector<StampedPose> poses;
  for (int i = 0; i < 20; ++i) {
    const Eigen::Quaterniond q(Eigen::AngleAxisd(0.2 * i, Eigen::Vector3d(1, -2, 3).normalized()));
    poses.push_back({1'000'000'000LL + i * 103'651'234LL, SE3(q, Eigen::Vector3d(0.5 * i, -1.0 / 3.0, 2))});
  }
  const std::string path = Write("kitti.txt", ""), times = Write("times.txt", "");
  ASSERT_TRUE(WriteKittiPoses(path, poses, times).ok());
  TrajectoryFileInfo info;
  auto back = ReadTrajectory(path, &info, times);
  ASSERT_TRUE(back.ok()) << back.status().ToString();
  EXPECT_EQ(info.format, "kitti");
  EXPECT_TRUE(info.stamped);
  ASSERT_EQ(back->size(), poses.size());
  for (size_t i = 0; i < poses.size(); ++i) {
    EXPECT_EQ((*back)[i].t_ns, poses[i].t_ns);
    EXPECT_LT(((*back)[i].pose.translation() - poses[i].pose.translation()).norm(), 1e-14);
    EXPECT_LT((*back)[i].pose.so3().angularDistance(poses[i].pose.so3()), 1e-12);
  }
  // Without times: pose i at i seconds, flagged as unstamped.
  auto bare = ReadTrajectory(path, &info);
  ASSERT_TRUE(bare.ok());
  EXPECT_FALSE(info.stamped);
  EXPECT_EQ((*bare)[7].t_ns, 7 * omni::kNsPerSecond);
  // KITTI's own files print 6 digits (rotation orthonormal to ~1e-6): accepted, projected onto SO(3).
  auto printed = ReadKittiPoses(Write("k6.txt", "1.000000e+00 9.043680e-12 2.326809e-11 5.551115e-17 9.043683e-12 1.000000e+00 "
                                                "2.392370e-10 3.330669e-16 2.326810e-11 2.392370e-10 9.999999e-01 -4.440892e-16\n"));
  ASSERT_TRUE(printed.ok()) << printed.status().ToString();
  // Errors name the file and line.
  auto bad = ReadKittiPoses(Write("k_bad.txt", "1 0 0 0 0 1 0 0 0 0 1 0\n1 0 0 0 0 1 0 0 0 0 1\n"));
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("k_bad.txt:2: expected 12 numbers"), std::string::npos) << bad.status().message();
  auto notrot = ReadKittiPoses(Write("k_rot.txt", "2 0 0 0 0 1 0 0 0 0 1 0\n"));
  ASSERT_FALSE(notrot.ok());
  EXPECT_NE(notrot.status().message().find("not a rotation"), std::string::npos);
  auto count = ReadKittiPoses(path, Write("t_short.txt", "0.0\n0.1\n"));
  ASSERT_FALSE(count.ok());
  EXPECT_NE(count.status().message().find("has 2 stamps but"), std::string::npos) << count.status().message();
}

TEST(EurocGroundTruth, ReadsNumpyNanosecondsAndAHeaderWithoutHash) {
  TrajectoryFileInfo info;
  auto poses = ReadTrajectory(Write("np_gt.csv",
                                    "timestamp,px,py,pz,qw,qx,qy,qz\n"
                                    "1.403715273262142976e+18,1,2,3,1,0,0,0\n"
                                    "1403715273267142912,1,2,3,1,0,0,0\n"),
                              &info);
  ASSERT_TRUE(poses.ok()) << poses.status().ToString();
  EXPECT_EQ(info.format, "euroc");
  ASSERT_EQ(poses->size(), 2u);
  EXPECT_EQ((*poses)[0].t_ns, 1403715273262142976LL);
  EXPECT_EQ(info.stamp_decimals, 9);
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
