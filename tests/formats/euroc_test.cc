// EuRoC import of the real snippet, export, and re-import: same images, IMU and ground truth.
#include "omni/formats/euroc.h"

#include <gtest/gtest.h>

#include "omni/formats/trajectory_io.h"
#include "test_data.h"

namespace omni::formats {
namespace {

const std::string kEuroc = testing::SharedData("euroc_v1_01_micro");
const std::string kGt = testing::SharedData("euroc_v1_01_micro/groundtruth_V1_01_easy_raw_tum_from_open_vins.txt");

struct Contents {
  std::vector<FrameSet> sets;
  std::vector<ImuSample> imu;
  std::vector<StampedPose> gt;
};

Contents ReadAll(const std::string& log) {
  Contents c;
  auto reader = LogReader::Open(log);
  EXPECT_TRUE(reader.ok()) << reader.status().ToString();
  LogReader::Callbacks cb;
  cb.on_frame_set = [&](const FrameSet& f) { c.sets.push_back(f); return Status::Ok(); };
  cb.on_imu = [&](const ImuSample& s) { c.imu.push_back(s); return Status::Ok(); };
  cb.on_pose = [&](const std::string&, const StampedPose& p) { c.gt.push_back(p); return Status::Ok(); };
  EXPECT_TRUE((*reader)->Read(cb).ok());
  return c;
}

TEST(Euroc, ImportExportReimportRoundTrip) {
  OMNI_REQUIRE_DATA(kEuroc);
  const std::string dir = testing::MakeTempDir();
  EurocImportOptions o;
  o.gt_path = kGt;
  auto imported = ImportEuroc(kEuroc, dir + "/a.mcap", o);
  ASSERT_TRUE(imported.ok()) << imported.status().ToString();
  EXPECT_EQ(imported->cameras, 2);
  EXPECT_EQ(imported->frame_sets, 95u);
  EXPECT_EQ(imported->imu_samples, 29120u);  // The README's row count.
  ASSERT_EQ(imported->warnings.size(), 1u);  // cam1 lists 4 images the snippet does not ship.
  EXPECT_NE(imported->warnings[0].find("4 images"), std::string::npos);

  const Contents a = ReadAll(dir + "/a.mcap");
  ASSERT_EQ(a.sets.size(), 95u);
  EXPECT_EQ(a.sets.front().t_ns, 1403715273262142976LL);  // Exact stamps.
  EXPECT_EQ(a.sets.back().t_ns, 1403715277962142976LL);
  EXPECT_EQ(a.sets[0].images[0]->width, 752);
  EXPECT_EQ(a.sets[0].images[0]->encoding, "mono8");
  EXPECT_EQ(a.imu.front().t_ns, 1403715273262142976LL);
  EXPECT_DOUBLE_EQ(a.imu.front().accel.x(), 9.0874956666666655);
  auto gt = ReadTumTrajectory(kGt);
  ASSERT_TRUE(gt.ok());
  ASSERT_EQ(a.gt.size(), gt->size());
  EXPECT_EQ(a.gt[10].t_ns, (*gt)[10].t_ns);

  auto exported = ExportEuroc(dir + "/a.mcap", dir + "/euroc");
  ASSERT_TRUE(exported.ok()) << exported.status().ToString();
  EXPECT_EQ(exported->images, 190u);
  auto again = ImportEuroc(dir + "/euroc", dir + "/b.mcap");
  ASSERT_TRUE(again.ok()) << again.status().ToString();
  EXPECT_TRUE(again->warnings.empty());
  const Contents b = ReadAll(dir + "/b.mcap");
  ASSERT_EQ(b.sets.size(), a.sets.size());
  for (size_t i = 0; i < a.sets.size(); ++i) {
    EXPECT_EQ(b.sets[i].t_ns, a.sets[i].t_ns);
    for (int c = 0; c < 2; ++c) EXPECT_EQ(b.sets[i].images[c]->data, a.sets[i].images[c]->data) << i;  // PNG is lossless.
  }
  ASSERT_EQ(b.imu.size(), a.imu.size());
  for (size_t i = 0; i < a.imu.size(); i += 97) {
    EXPECT_EQ(b.imu[i].t_ns, a.imu[i].t_ns);
    EXPECT_EQ(b.imu[i].gyro, a.imu[i].gyro);  // 17 significant digits: exact.
    EXPECT_EQ(b.imu[i].accel, a.imu[i].accel);
  }
  ASSERT_EQ(b.gt.size(), a.gt.size());
  EXPECT_LT((b.gt[5].pose.Matrix() - a.gt[5].pose.Matrix()).cwiseAbs().maxCoeff(), 1e-15);
  // The calibration survives both trips.
  auto ra = LogReader::Open(dir + "/a.mcap"), rb = LogReader::Open(dir + "/b.mcap");
  ASSERT_TRUE(ra.ok() && rb.ok());
  EXPECT_EQ((*ra)->rig()->cameras[1].model->params(), (*rb)->rig()->cameras[1].model->params());
  EXPECT_LT(((*ra)->rig()->cameras[1].T_cam_imu->Matrix() - (*rb)->rig()->cameras[1].T_cam_imu->Matrix()).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_EQ((*ra)->rig()->imu->gyroscope_noise_density, 1.6968e-04);
}

TEST(Euroc, NotAEurocFolder) {
  const std::string dir = testing::MakeTempDir();
  auto r = ImportEuroc(dir, dir + "/x.mcap");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.status().message().find("not a EuRoC/ASL folder"), std::string::npos);
}

}  // namespace
}  // namespace omni::formats
