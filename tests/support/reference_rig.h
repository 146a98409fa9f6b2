#pragma once
// The reference platform's rig (hw/omninxt, always in the repository), for tests that need a real
// four-fisheye calibration. Header-only: only tests that link omni::core include it.

#include <gtest/gtest.h>

#include "omni/core/rig.h"

namespace omni::testing {

inline Rig ReferenceRig() {
  Result<Rig> rig = LoadRig("hw/omninxt/fisheye_cams.yaml", "hw/omninxt/imu.yaml");
  EXPECT_TRUE(rig.ok()) << rig.status().ToString();
  return rig.ok() ? *rig : Rig{};
}

}  // namespace omni::testing
