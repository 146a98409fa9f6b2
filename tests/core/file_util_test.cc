// The shared file helpers: a replaced file is whole or untouched, paths resolve against a folder.
#include <gtest/gtest.h>

#include <filesystem>

#include "omni/core/file_util.h"
#include "test_data.h"

namespace omni {
namespace {

TEST(FileUtil, ReplaceFileAtomicallyKeepsTheOldFileOnFailure) {
  const std::string dir = testing::MakeTempDir();
  const std::string path = dir + "/map.ply";
  ASSERT_TRUE(WriteFileAtomically(path, "old").ok());
  // The writer sees a temporary name beside the file, with the same extension.
  std::string seen;
  Status s = ReplaceFileAtomically(path, [&](const std::string& tmp) -> Status {
    seen = tmp;
    EXPECT_TRUE(WriteFileAtomically(tmp, "half").ok());
    return IoError("disk full");
  });
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.message(), "disk full");
  EXPECT_EQ(std::filesystem::path(seen).parent_path(), std::filesystem::path(dir));
  EXPECT_EQ(std::filesystem::path(seen).extension(), ".ply");
  EXPECT_FALSE(testing::PathExists(seen));  // Removed.
  EXPECT_EQ(ReadFileToString(path).value(), "old");
  ASSERT_TRUE(ReplaceFileAtomically(path, [](const std::string& tmp) { return WriteFileAtomically(tmp, "new"); }).ok());
  EXPECT_EQ(ReadFileToString(path).value(), "new");
  EXPECT_FALSE(testing::PathExists(seen));
  // A folder that does not exist: an error naming the file, nothing created.
  s = WriteFileAtomically(dir + "/missing/x.txt", "x");
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("missing"), std::string::npos);
}

TEST(FileUtil, ResolveRelativeTo) {
  EXPECT_EQ(ResolveRelativeTo("/cfg", "cams.yaml"), "/cfg/cams.yaml");
  EXPECT_EQ(ResolveRelativeTo("/cfg/sub", "../cams.yaml"), "/cfg/cams.yaml");
  EXPECT_EQ(ResolveRelativeTo("/cfg", "/abs/cams.yaml"), "/abs/cams.yaml");
  EXPECT_EQ(ResolveRelativeTo("/cfg", ""), "");
  EXPECT_EQ(ResolveRelativeTo("", "cams.yaml"), "cams.yaml");
}

}  // namespace
}  // namespace omni
