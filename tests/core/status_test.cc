#include "omni/core/status.h"

#include <gtest/gtest.h>

namespace omni {
namespace {

Result<int> Half(int x) {
  if (x % 2 != 0) return InvalidArgumentError("odd value " + std::to_string(x));
  return x / 2;
}

Result<int> Quarter(int x) {
  OMNI_ASSIGN_OR_RETURN(const int h, Half(x));
  return Half(h);
}

Status CheckEven(int x) {
  OMNI_RETURN_IF_ERROR(Half(x).status());
  return Status::Ok();
}

TEST(Status, OkAndErrors) {
  EXPECT_TRUE(Status::Ok().ok());
  EXPECT_EQ(Status::Ok().ToString(), "OK");
  const Status s = NotFoundError("no file");
  EXPECT_FALSE(s.ok());
  EXPECT_EQ(s.code(), StatusCode::kNotFound);
  EXPECT_EQ(s.ToString(), "NotFound: no file");
  EXPECT_EQ(s.WithContext("rig.yaml").message(), "rig.yaml: no file");
  EXPECT_TRUE(Status::Ok().WithContext("x").ok());
  EXPECT_EQ(s.WithContext("rig.yaml").WithContext("rig.yaml").message(), "rig.yaml: no file");  // Not said twice.
}

TEST(Result, ValueAndPropagation) {
  ASSERT_TRUE(Quarter(8).ok());
  EXPECT_EQ(*Quarter(8), 2);
  const Result<int> r = Quarter(6);  // 6 / 2 = 3 is odd.
  ASSERT_FALSE(r.ok());
  EXPECT_EQ(r.status().message(), "odd value 3");
  EXPECT_TRUE(CheckEven(4).ok());
  EXPECT_EQ(CheckEven(5).code(), StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace omni
