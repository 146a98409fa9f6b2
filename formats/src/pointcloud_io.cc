// The one cloud I/O interface: PLY, PCD or LAS chosen by the file name (each in its own file).
#include "omni/formats/pointcloud_io.h"

#include "pointcloud_common.h"

namespace omni::formats {

using namespace cloud_internal;  // NOLINT: EndsWith.

Status PointCloud::Validate() const {
  if (!colors.empty() && colors.size() != points.size()) return InvalidArgumentError("cloud: colors and points differ in count");
  if (!normals.empty() && normals.size() != points.size()) return InvalidArgumentError("cloud: normals and points differ in count");
  if (!scalars.empty() && scalars.size() != points.size()) return InvalidArgumentError("cloud: scalars and points differ in count");
  return Status::Ok();
}

// ---------------------------------------------------------------------------------------------- any

Result<PointCloud> ReadPointCloud(const std::string& path, PointCloudFileInfo* info) {
  if (EndsWith(path, ".ply")) return ReadPly(path, info);
  if (EndsWith(path, ".pcd")) return ReadPcd(path, info);
  if (EndsWith(path, ".las") || EndsWith(path, ".laz")) return ReadLas(path, info);
  return InvalidArgumentError("'" + path + "': point clouds must end in .ply, .pcd or .las");
}

Status WritePointCloud(const std::string& path, const PointCloud& cloud, const PointCloudWriteOptions& o) {
  if (EndsWith(path, ".ply")) return WritePly(path, cloud, o.binary);
  if (EndsWith(path, ".pcd")) {
    return WritePcd(path, cloud, !o.binary ? PcdData::kAscii : o.pcd_compressed ? PcdData::kBinaryCompressed : PcdData::kBinary);
  }
  if (EndsWith(path, ".las")) return WriteLas(path, cloud);
  if (EndsWith(path, ".laz")) return UnimplementedError(path + ": writing LAZ needs LASzip, which is not packaged here; write .las");
  return InvalidArgumentError("'" + path + "': point clouds must end in .ply, .pcd or .las");
}

}  // namespace omni::formats
