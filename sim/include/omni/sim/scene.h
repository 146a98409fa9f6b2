#pragma once
// The synthetic indoor arena: walls, floor, ceiling, boxes and pillars, with a procedural,
// non-periodic texture (value noise over several octaves, hashed from the seed) that offers corner
// features at several scales; an option makes one wall dark and nearly textureless. Rays are cast
// analytically against the primitives; texture lookups drop octaves finer than the pixel's
// footprint (anti-aliasing).

#include <Eigen/Core>

#include <cstdint>
#include <memory>
#include <vector>

#include "omni/core/se3.h"
#include "omni/core/status.h"
#include "omni/formats/pointcloud_io.h"

namespace omni::sim {

// A flat picture standing in the arena (a calibration target): one-sided (its back is plain
// white), shaded from a mip-mapped copy of the picture so that it is band-limited like the rest.
struct Board {
  SE3 T_world_board;                 // Board frame: x right, y up as seen from the front, z out of the face.
  int width = 0, height = 0;         // Picture size, pixels; row 0 at the top (board +y).
  std::vector<uint8_t> pixels;       // Row-major grey, 0 black .. 255 white.
  double metres_per_pixel = 0;
  Eigen::Vector2d origin_px = Eigen::Vector2d::Zero();  // Picture position of the board origin (pixel centres at integers).
  double black = 0.06, white = 0.9;  // Intensities of ink and paper.
  Status Validate() const;
};

struct SceneOptions {
  Eigen::Vector3d arena_min = Eigen::Vector3d(-5, -4, 0);  // Metres.
  Eigen::Vector3d arena_max = Eigen::Vector3d(5, 4, 3);
  int boxes = 4;
  int pillars = 3;
  bool dark_wall = false;  // The +x wall dark and nearly textureless.
  uint64_t seed = 1;
  std::shared_ptr<const Board> board;  // Optional picture in the arena (not part of the surface cloud).
  Status Validate() const;
};

struct Hit {
  double distance = 0;     // Along the (unit) ray.
  Eigen::Vector3d point;   // World.
  Eigen::Vector3d normal;  // Unit, facing the ray.
  int surface = -1;        // Which primitive.
  Eigen::Vector2d board_px = Eigen::Vector2d::Zero();  // Picture position, where the board was hit.
};

class Scene {
 public:
  static Result<Scene> Create(const SceneOptions& options);
  // Nearest intersection of origin + t * dir (dir unit), t > 1e-6; false if none.
  bool Intersect(const Eigen::Vector3d& origin, const Eigen::Vector3d& dir, Hit* hit) const;
  // Intensity in [0, 1] at a surface point, band-limited to features larger than footprint_m.
  double Shade(const Hit& hit, double footprint_m) const;
  // Points on every visible surface every `spacing_m` metres (the ground-truth cloud).
  formats::PointCloud SurfaceCloud(double spacing_m) const;
  const SceneOptions& options() const { return options_; }
  // Whether a position is free space (inside the arena, outside obstacles, with a margin).
  bool IsFree(const Eigen::Vector3d& p, double margin) const;

 private:
  struct Box {
    Eigen::Vector3d min, max;
  };
  struct Pillar {
    Eigen::Vector2d center;
    double radius, height;
  };
  explicit Scene(const SceneOptions& o) : options_(o) {}
  double Texture(const Eigen::Vector2d& uv, double footprint, uint64_t salt, double contrast) const;

  SceneOptions options_;
  std::vector<Box> boxes_;
  std::vector<Pillar> pillars_;
  std::vector<uint64_t> octave_salt_;  // [surface * 6 + octave].
  // The board's picture at halving resolutions (level 0 is the picture, intensities in [0, 1]).
  struct MipLevel {
    int width, height;
    std::vector<float> values;
  };
  std::vector<MipLevel> board_mips_;
  double BoardShade(const Eigen::Vector2d& px, double footprint_m) const;
};

}  // namespace omni::sim
