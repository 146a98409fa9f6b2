#pragma once
// ATE RMSE after SE3 alignment (evo's definition) of two trajectory files, for tests that link
// omni::evaluation. Failures are test failures (and a huge error).
#include <gtest/gtest.h>

#include <string>

#include "omni/evaluation/trajectory_eval.h"
#include "omni/formats/trajectory_io.h"

namespace omni::testing {

inline double AteSe3(const std::string& ref, const std::string& est) {
  auto r = evaluation::LoadTrajectory(ref, "");
  auto e = evaluation::LoadTrajectory(est, "");
  EXPECT_TRUE(r.ok() && e.ok()) << ref << ", " << est;
  if (!r.ok() || !e.ok()) return 1e9;
  evaluation::TrajectoryEvalOptions o;
  o.alignment = evaluation::Alignment::kSE3;
  auto res = evaluation::EvaluateTrajectory(*r, *e, o);
  EXPECT_TRUE(res.ok()) << res.status().ToString();
  return res.ok() ? res->translation.rmse : 1e9;
}

}  // namespace omni::testing
