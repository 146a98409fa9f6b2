// Loads the installed reference rig, projects a point through every camera and back, and
// preintegrates one second of a constant rotation: the kernels as a user links them.
#include <cmath>
#include <cstdio>

#include "omni/core/rig.h"
#include "omni/vio/imu_preintegration.h"

int main() {
  omni::Result<omni::Rig> rig = omni::LoadRig(OMNIKIT_RIG "/fisheye_cams.yaml", OMNIKIT_RIG "/imu.yaml");
  if (!rig.ok()) {
    std::fprintf(stderr, "%s\n", rig.status().ToString().c_str());
    return 1;
  }
  double worst_px = 0;
  for (const auto& c : rig->cameras) {
    const Eigen::Vector3d p(0.3, -0.2, 2.0);
    Eigen::Vector2d uv, back;
    Eigen::Vector3d ray;
    if (!c.model->Project(p, &uv) || !c.model->Unproject(uv, &ray) || !c.model->Project(ray, &back)) return 2;
    worst_px = std::max(worst_px, (back - uv).norm());
  }
  omni::vio::Preintegration pre(*rig->imu, Eigen::Vector3d(0, 0, 0.5), Eigen::Vector3d(0, 0, 9.81), Eigen::Vector3d::Zero(),
                                Eigen::Vector3d::Zero());
  for (int i = 0; i < 500; ++i) pre.Integrate(0.002, Eigen::Vector3d(0, 0, 0.5), Eigen::Vector3d(0, 0, 9.81));
  const double yaw = 2 * std::atan2(pre.gamma().z(), pre.gamma().w());
  std::printf("cameras %zu, round trip %.2e px, yaw after 1 s %.6f rad\n", rig->cameras.size(), worst_px, yaw);
  return rig->cameras.size() == 4 && worst_px < 1e-6 && std::abs(yaw - 0.5) < 1e-9 ? 0 : 3;
}
