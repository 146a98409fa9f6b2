// libFuzzer target: arbitrary bytes through the cloud readers the commands use (ParsePcd,
// ParsePly, ParseLas; the first byte picks which, the rest is the file), with properties beyond
// "no crash": a cloud a reader accepts is written back (PCD binary_compressed, PLY binary) and reads
// again to the same points, and no allocation exceeds what the input can hold (-malloc_limit_mb).
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "omni/formats/pointcloud_io.h"

using namespace omni::formats;

namespace {

void Same(const PointCloud& a, const PointCloud& b) {
  if (a.size() != b.size() || a.colors.size() != b.colors.size()) std::abort();
  for (size_t i = 0; i < a.size(); ++i) {
    // Bit-exact floats (NaN cannot be in an accepted cloud: those points are dropped).
    if (!(a.points[i] == b.points[i])) std::abort();
    if (!a.colors.empty() && a.colors[i] != b.colors[i]) std::abort();
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size < 1) return 0;
  const std::string bytes(reinterpret_cast<const char*>(data) + 1, size - 1);
  omni::Result<PointCloud> c = data[0] % 3 == 0 ? ParsePcd("fuzz.pcd", bytes) : data[0] % 3 == 1 ? ParsePly("fuzz.ply", bytes) : ParseLas("fuzz.las", bytes);
  if (!c.ok() || c->size() > 100000) return 0;
  static const std::string dir = [] {
    char t[] = "/tmp/omni_fuzz_cloud.XXXXXX";
    return std::string(mkdtemp(t));
  }();
  PointCloud plain = *c;  // Normals and scalars may be non-finite; the round trip checks points and colours.
  if (WritePcd(dir + "/a.pcd", plain, PcdData::kBinaryCompressed).ok()) {
    auto back = ReadPcd(dir + "/a.pcd");
    if (!back.ok()) std::abort();
    Same(plain, *back);
  }
  if (WritePly(dir + "/a.ply", plain, true).ok()) {
    auto back = ReadPly(dir + "/a.ply");
    if (!back.ok()) std::abort();
    Same(plain, *back);
  }
  return 0;
}
