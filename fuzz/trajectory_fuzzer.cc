// libFuzzer target: arbitrary bytes as a trajectory file through ReadTrajectory (content
// detection: TUM, EuRoC CSV, KITTI, Motive and plain mocap CSV) and as a KITTI times file, plus the
// exact stamp parser. Property: a TUM trajectory the reader accepts, written back with ToTumText,
// reads again to the same stamps and positions.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "omni/core/file_util.h"
#include "omni/core/time.h"
#include "omni/formats/trajectory_io.h"

using namespace omni;
using namespace omni::formats;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  (void)ParseSecondsToNs(text.substr(0, 64));
  (void)ParseDecimalScaled(text.substr(0, 64), 0);
  // The readers take paths: the bytes go to a file in a private temporary folder.
  static const std::string dir = [] {
    char t[] = "/tmp/omni_fuzz_traj.XXXXXX";
    return std::string(mkdtemp(t));
  }();
  const std::string path = dir + "/t.txt";
  if (!WriteFileAtomically(path, text).ok()) return 0;
  TrajectoryFileInfo info;
  Result<std::vector<StampedPose>> poses = ReadTrajectory(path, &info);
  (void)ReadKittiPoses(path, path);
  if (!poses.ok() || info.format == "kitti") return 0;
  const std::string back_path = dir + "/back.tum";
  if (!WriteFileAtomically(back_path, ToTumText(*poses)).ok()) return 0;
  Result<std::vector<StampedPose>> back = ReadTumTrajectory(back_path);
  if (!back.ok() || back->size() != poses->size()) std::abort();
  for (size_t i = 0; i < poses->size(); ++i) {
    if ((*back)[i].t_ns != (*poses)[i].t_ns) std::abort();
    if (!((*back)[i].pose.translation() == (*poses)[i].pose.translation())) std::abort();
  }
  return 0;
}
