#include "omni/sim/scene.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace omni::sim {
namespace {

constexpr int kArenaSurfaces = 6;
constexpr int kBoardFront = 1 << 20, kBoardBack = kBoardFront + 1;  // Surface ids of the board.

uint64_t Mix(uint64_t x) {  // splitmix64 finalizer.
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

double Hash01(int64_t i, int64_t j, uint64_t salt) {
  const uint64_t h = Mix(static_cast<uint64_t>(i) * 0x9E3779B97F4A7C15ull ^ static_cast<uint64_t>(j) * 0xC2B2AE3D27D4EB4Full ^ salt);
  return (h >> 11) * (1.0 / 9007199254740992.0);
}

}  // namespace

Status Board::Validate() const {
  if (width < 1 || height < 1 || pixels.size() != static_cast<size_t>(width) * height) {
    return InvalidArgumentError("board picture: size and pixel count disagree");
  }
  if (!(metres_per_pixel > 0)) return InvalidArgumentError("board picture: metres_per_pixel must be positive");
  if (!(black >= 0 && white <= 1 && black < white)) return InvalidArgumentError("board picture: need 0 <= black < white <= 1");
  return Status::Ok();
}

Status SceneOptions::Validate() const {
  if (((arena_max - arena_min).array() < 2.0).any()) return InvalidArgumentError("arena must be at least 2 m in every direction");
  if (boxes < 0 || pillars < 0) return InvalidArgumentError("obstacle counts must be >= 0");
  if (board) OMNI_RETURN_IF_ERROR(board->Validate());
  return Status::Ok();
}

Result<Scene> Scene::Create(const SceneOptions& o) {
  OMNI_RETURN_IF_ERROR(o.Validate());
  Scene s(o);
  // One hash salt per surface and octave, computed once (texture lookups are the hot path).
  const int surfaces = kArenaSurfaces + o.boxes + o.pillars;
  for (int surface = 0; surface < surfaces; ++surface) {
    for (int k = 0; k < 6; ++k) s.octave_salt_.push_back(Mix(static_cast<uint64_t>(surface) * 31 + k + o.seed * 1000003));
  }
  std::mt19937_64 rng(o.seed * 7919 + 17);
  std::uniform_real_distribution<double> u(0, 1);
  // Obstacles stand in the band along the walls (the flight region stays clear).
  auto wall_spot = [&](double margin) {
    const int side = static_cast<int>(u(rng) * 4);
    const Eigen::Vector3d lo = o.arena_min, hi = o.arena_max;
    Eigen::Vector2d c;
    if (side < 2) {
      c.x() = side == 0 ? lo.x() + margin : hi.x() - margin;
      c.y() = lo.y() + 1.0 + u(rng) * (hi.y() - lo.y() - 2.0);
    } else {
      c.y() = side == 2 ? lo.y() + margin : hi.y() - margin;
      c.x() = lo.x() + 1.0 + u(rng) * (hi.x() - lo.x() - 2.0);
    }
    return c;
  };
  for (int i = 0; i < o.boxes; ++i) {
    const Eigen::Vector2d c = wall_spot(0.55);
    const double hx = 0.2 + 0.25 * u(rng), hy = 0.2 + 0.25 * u(rng), h = 0.4 + 1.2 * u(rng);
    s.boxes_.push_back({Eigen::Vector3d(c.x() - hx, c.y() - hy, o.arena_min.z()), Eigen::Vector3d(c.x() + hx, c.y() + hy, o.arena_min.z() + h)});
  }
  for (int i = 0; i < o.pillars; ++i) {
    const Eigen::Vector2d c = wall_spot(0.7);
    s.pillars_.push_back({c, 0.12 + 0.1 * u(rng), o.arena_max.z() - o.arena_min.z()});
  }
  if (o.board) {
    const Board& b = *o.board;
    MipLevel level{b.width, b.height, std::vector<float>(b.pixels.size())};
    for (size_t i = 0; i < b.pixels.size(); ++i) level.values[i] = static_cast<float>(b.black + (b.white - b.black) * b.pixels[i] / 255.0);
    s.board_mips_.push_back(std::move(level));
    while (s.board_mips_.back().width > 1 || s.board_mips_.back().height > 1) {
      const MipLevel& f = s.board_mips_.back();
      MipLevel c{std::max(1, f.width / 2), std::max(1, f.height / 2), {}};
      c.values.resize(static_cast<size_t>(c.width) * c.height);
      for (int y = 0; y < c.height; ++y) {
        for (int x = 0; x < c.width; ++x) {
          float sum = 0;
          for (int dy = 0; dy < 2; ++dy) {
            for (int dx = 0; dx < 2; ++dx) sum += f.values[static_cast<size_t>(std::min(2 * y + dy, f.height - 1)) * f.width + std::min(2 * x + dx, f.width - 1)];
          }
          c.values[static_cast<size_t>(y) * c.width + x] = 0.25f * sum;
        }
      }
      s.board_mips_.push_back(std::move(c));
    }
  }
  return s;
}

double Scene::BoardShade(const Eigen::Vector2d& px, double footprint_m) const {
  const Board& b = *options_.board;
  // Trilinear: the two levels whose texel brackets the footprint, bilinear within each.
  const double level = std::clamp(std::log2(std::max(footprint_m / b.metres_per_pixel, 1.0)), 0.0, board_mips_.size() - 1.0);
  auto sample = [&](int l) {
    const MipLevel& m = board_mips_[l];
    const double s = std::ldexp(1.0, -l);
    const double x = (px.x() + 0.5) * s - 0.5, y = (px.y() + 0.5) * s - 0.5;
    const int x0 = static_cast<int>(std::floor(x)), y0 = static_cast<int>(std::floor(y));
    const double fx = x - x0, fy = y - y0;
    auto at = [&](int xx, int yy) {
      if (xx < 0 || yy < 0 || xx >= m.width || yy >= m.height) return b.white;  // Paper beyond the picture.
      return static_cast<double>(m.values[static_cast<size_t>(yy) * m.width + xx]);
    };
    return (1 - fy) * ((1 - fx) * at(x0, y0) + fx * at(x0 + 1, y0)) + fy * ((1 - fx) * at(x0, y0 + 1) + fx * at(x0 + 1, y0 + 1));
  };
  const int l0 = static_cast<int>(std::floor(level));
  const double f = level - l0;
  return f > 0 && l0 + 1 < static_cast<int>(board_mips_.size()) ? (1 - f) * sample(l0) + f * sample(l0 + 1) : sample(l0);
}

bool Scene::Intersect(const Eigen::Vector3d& o, const Eigen::Vector3d& d, Hit* hit) const {
  double best = std::numeric_limits<double>::infinity();
  int surface = -1;
  Eigen::Vector3d normal;
  // Arena: the ray leaves the box through the nearest face in its direction.
  for (int a = 0; a < 3; ++a) {
    if (d[a] > 1e-12) {
      const double t = (options_.arena_max[a] - o[a]) / d[a];
      if (t > 1e-6 && t < best) best = t, surface = 2 * a + 1, normal = -Eigen::Vector3d::Unit(a);
    } else if (d[a] < -1e-12) {
      const double t = (options_.arena_min[a] - o[a]) / d[a];
      if (t > 1e-6 && t < best) best = t, surface = 2 * a, normal = Eigen::Vector3d::Unit(a);
    }
  }
  // Boxes: slab test.
  for (size_t b = 0; b < boxes_.size(); ++b) {
    double t0 = 1e-6, t1 = best;
    int axis = -1;
    bool miss = false;
    for (int a = 0; a < 3 && !miss; ++a) {
      if (std::abs(d[a]) < 1e-12) {
        if (o[a] < boxes_[b].min[a] || o[a] > boxes_[b].max[a]) miss = true;
        continue;
      }
      double ta = (boxes_[b].min[a] - o[a]) / d[a], tb = (boxes_[b].max[a] - o[a]) / d[a];
      if (ta > tb) std::swap(ta, tb);
      if (ta > t0) t0 = ta, axis = a;
      t1 = std::min(t1, tb);
      if (t0 > t1) miss = true;
    }
    if (!miss && axis >= 0 && t0 < best) {
      best = t0;
      surface = kArenaSurfaces + static_cast<int>(b);
      normal = Eigen::Vector3d::Zero();
      normal[axis] = d[axis] > 0 ? -1 : 1;
    }
  }
  // Pillars: vertical cylinders from the floor.
  for (size_t p = 0; p < pillars_.size(); ++p) {
    const Pillar& pl = pillars_[p];
    const double ox = o.x() - pl.center.x(), oy = o.y() - pl.center.y();
    const double A = d.x() * d.x() + d.y() * d.y();
    if (A < 1e-18) continue;
    const double B = 2 * (ox * d.x() + oy * d.y()), C = ox * ox + oy * oy - pl.radius * pl.radius;
    const double disc = B * B - 4 * A * C;
    if (disc < 0) continue;
    const double t = (-B - std::sqrt(disc)) / (2 * A);
    if (t <= 1e-6 || t >= best) continue;
    const double z = o.z() + t * d.z();
    if (z < options_.arena_min.z() || z > options_.arena_min.z() + pl.height) continue;
    best = t;
    surface = kArenaSurfaces + static_cast<int>(boxes_.size() + p);
    normal = Eigen::Vector3d(ox + t * d.x(), oy + t * d.y(), 0).normalized();
  }
  // The board: the plane z = 0 of its frame, within the picture.
  if (options_.board) {
    const Board& b = *options_.board;
    const Eigen::Matrix3d Rt = b.T_world_board.rotation().transpose();
    const Eigen::Vector3d ob = Rt * (o - b.T_world_board.translation()), db = Rt * d;
    if (std::abs(db.z()) > 1e-12) {
      const double t = -ob.z() / db.z();
      if (t > 1e-6 && t < best) {
        const Eigen::Vector3d p = ob + t * db;
        const Eigen::Vector2d px(b.origin_px.x() + p.x() / b.metres_per_pixel, b.origin_px.y() - p.y() / b.metres_per_pixel);
        if (px.x() >= -0.5 && px.y() >= -0.5 && px.x() <= b.width - 0.5 && px.y() <= b.height - 0.5) {
          best = t;
          surface = db.z() < 0 ? kBoardFront : kBoardBack;
          normal = b.T_world_board.rotation().col(2) * (db.z() < 0 ? 1.0 : -1.0);
          hit->board_px = px;
        }
      }
    }
  }
  if (surface < 0) return false;
  hit->distance = best;
  hit->point = o + best * d;
  hit->normal = normal;
  hit->surface = surface;
  return true;
}

double Scene::Texture(const Eigen::Vector2d& uv, double footprint, uint64_t salt, double contrast) const {
  // Random blocks at scales 0.8 m .. 2.5 cm, each octave offset and hashed on its own: sharp edges
  // and corners at every scale, no period. Octaves finer than the pixel footprint fade to their
  // mean (band limiting), which is the anti-aliasing.
  double v = 0.5;
  double amp = 0.32;
  double lambda = 0.8;
  const double inv_footprint = 1.0 / std::max(footprint, 1e-9);
  const uint64_t* salts = &octave_salt_[std::min<uint64_t>(salt, octave_salt_.size() / 6 - 1) * 6];
  for (int k = 0; k < 6; ++k) {
    const double w = std::min((lambda * inv_footprint - 2.0) * 0.5, 1.0);
    if (w <= 0) break;  // Octaves get finer: every later one has faded out too.
    const uint64_t s = salts[k];
    const double off = (s & 0xFFFF) / 65536.0;
    const double inv_lambda = 1.0 / lambda;
    const int64_t i = static_cast<int64_t>(std::floor(uv.x() * inv_lambda + off));
    const int64_t j = static_cast<int64_t>(std::floor(uv.y() * inv_lambda + 0.37 * off));
    v += w * amp * (Hash01(i, j, s) - 0.5) * 2.0;
    amp *= 0.62;
    lambda *= 0.5;
  }
  return std::clamp(0.5 + contrast * (v - 0.5), 0.0, 1.0);
}

double Scene::Shade(const Hit& hit, double footprint_m) const {
  Eigen::Vector2d uv;
  const int s = hit.surface;
  if (s == kBoardFront) return BoardShade(hit.board_px, footprint_m);
  if (s == kBoardBack) return options_.board->white;
  if (s < kArenaSurfaces) {
    const int axis = s / 2;
    uv = Eigen::Vector2d(hit.point[(axis + 1) % 3], hit.point[(axis + 2) % 3]);
  } else if (s < kArenaSurfaces + static_cast<int>(boxes_.size())) {
    const int axis = std::abs(hit.normal.x()) > 0.5 ? 0 : std::abs(hit.normal.y()) > 0.5 ? 1 : 2;
    uv = Eigen::Vector2d(hit.point[(axis + 1) % 3], hit.point[(axis + 2) % 3]);
  } else {
    const Pillar& p = pillars_[s - kArenaSurfaces - boxes_.size()];
    uv = Eigen::Vector2d(std::atan2(hit.point.y() - p.center.y(), hit.point.x() - p.center.x()) * p.radius, hit.point.z());
  }
  if (options_.dark_wall && s == 1) return 0.06 + 0.03 * Texture(uv, footprint_m, s, 0.3);
  const double base = 0.85 + 0.15 * Hash01(s, 0, options_.seed);  // Per-surface brightness.
  return base * Texture(uv, footprint_m, s, 1.0);
}

bool Scene::IsFree(const Eigen::Vector3d& p, double margin) const {
  if (((p - options_.arena_min).array() < margin).any() || ((options_.arena_max - p).array() < margin).any()) return false;
  for (const Box& b : boxes_) {
    if (((p - b.min).array() > -margin).all() && ((b.max - p).array() > -margin).all()) return false;
  }
  for (const Pillar& pl : pillars_) {
    if ((p.head<2>() - pl.center).norm() < pl.radius + margin) return false;
  }
  return true;
}

formats::PointCloud Scene::SurfaceCloud(double spacing) const {
  formats::PointCloud c;
  auto inside_obstacle = [&](const Eigen::Vector3d& p) {
    for (const Box& b : boxes_) {
      if (((p - b.min).array() > 1e-6).all() && ((b.max - p).array() > 1e-6).all()) return true;
    }
    for (const Pillar& pl : pillars_) {
      if ((p.head<2>() - pl.center).norm() < pl.radius - 1e-6 && p.z() < options_.arena_min.z() + pl.height) return true;
    }
    return false;
  };
  auto add = [&](const Eigen::Vector3d& p, const Eigen::Vector3d& n) {
    // Points just off the surface into free space decide visibility (floor under a box is hidden).
    if (inside_obstacle(p + 1e-3 * n)) return;
    c.points.push_back(p.cast<float>());
    c.normals.push_back(n.cast<float>());
  };
  auto plane = [&](const Eigen::Vector3d& lo, const Eigen::Vector3d& hi, int axis, double value, const Eigen::Vector3d& n) {
    const int a = (axis + 1) % 3, b = (axis + 2) % 3;
    for (double x = lo[a] + spacing / 2; x < hi[a]; x += spacing) {
      for (double y = lo[b] + spacing / 2; y < hi[b]; y += spacing) {
        Eigen::Vector3d p;
        p[axis] = value;
        p[a] = x;
        p[b] = y;
        add(p, n);
      }
    }
  };
  const Eigen::Vector3d& lo = options_.arena_min;
  const Eigen::Vector3d& hi = options_.arena_max;
  for (int axis = 0; axis < 3; ++axis) {
    plane(lo, hi, axis, lo[axis], Eigen::Vector3d::Unit(axis));
    plane(lo, hi, axis, hi[axis], -Eigen::Vector3d::Unit(axis));
  }
  for (const Box& bx : boxes_) {
    for (int axis = 0; axis < 3; ++axis) {
      plane(bx.min, bx.max, axis, bx.max[axis], Eigen::Vector3d::Unit(axis));
      if (axis != 2) plane(bx.min, bx.max, axis, bx.min[axis], -Eigen::Vector3d::Unit(axis));
    }
  }
  for (const Pillar& pl : pillars_) {
    const int n = std::max(8, static_cast<int>(2 * M_PI * pl.radius / spacing));
    for (int k = 0; k < n; ++k) {
      const double a = 2 * M_PI * (k + 0.5) / n;
      const Eigen::Vector3d dir(std::cos(a), std::sin(a), 0);
      for (double z = lo.z() + spacing / 2; z < lo.z() + pl.height; z += spacing) {
        add(Eigen::Vector3d(pl.center.x(), pl.center.y(), z) + pl.radius * dir, dir);
      }
    }
  }
  return c;
}

}  // namespace omni::sim
