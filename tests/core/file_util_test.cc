// The shared file helpers: a replaced file is whole or untouched, paths resolve against a folder.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>

#include "omni/core/data_files.h"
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

// Shipped files (hw/...) come from the data folders, not the working folder: tests run from the
// repository root, so a working folder elsewhere is what tells them apart.
TEST(DataFiles, ResolvesShippedFilesFromAnyFolder) {
  const std::string here = std::filesystem::current_path().string();
  const std::string elsewhere = ::testing::TempDir() + "/data_files_cwd";
  std::filesystem::create_directories(elsewhere);
  std::filesystem::current_path(elsewhere);
  Result<std::string> rig = ResolveDataFile("hw/omninxt/fisheye_cams.yaml");
  Result<std::string> missing = ResolveDataFile("hw/omninxt/no_such_file.yaml");
  ASSERT_TRUE(WriteFileAtomically(elsewhere + "/mine.yaml", "x").ok());
  Result<std::string> mine = ResolveDataFile("mine.yaml");  // The user's own file, relative to the working folder.
  setenv("OMNIKIT_DATA_DIR", elsewhere.c_str(), 1);
  const std::vector<std::string> dirs = DataDirs();
  unsetenv("OMNIKIT_DATA_DIR");
  std::filesystem::current_path(here);
  ASSERT_TRUE(rig.ok()) << rig.status().ToString();
  EXPECT_TRUE(std::filesystem::path(*rig).is_absolute()) << *rig;
  EXPECT_TRUE(std::filesystem::exists(*rig)) << *rig;
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("no_such_file.yaml"), std::string::npos);
  EXPECT_NE(missing.status().message().find("OMNIKIT_DATA_DIR"), std::string::npos) << missing.status().message();
  ASSERT_TRUE(mine.ok());
  EXPECT_EQ(*mine, "mine.yaml");
  ASSERT_FALSE(dirs.empty());
  EXPECT_EQ(dirs.front(), std::filesystem::path(elsewhere).lexically_normal().string());  // The variable comes first.
  EXPECT_EQ(ResolveDataFile("/abs/any.yaml").value(), "/abs/any.yaml");
  EXPECT_FALSE(OmniKitVersion().empty());
}

// The front finds a command's tool beside itself (a build folder) or in <prefix>/libexec/omnikit;
// installed tools find the prefix (and so the shipped files) three levels up, the front two.
TEST(DataFiles, ToolsAndPrefixesOfTheFrontAndTheTools) {
  EXPECT_EQ(InstallPrefixOf("/usr/bin/omni"), "/usr");
  EXPECT_EQ(InstallPrefixOf("/opt/ok/libexec/omnikit/omni-vio"), "/opt/ok");
  EXPECT_EQ(InstallPrefixOf("/work/build/apps/omni-vio"), "/work/build");  // A build folder: as for bin/.
  const std::string root = ::testing::TempDir() + "/front_tools";
  std::filesystem::remove_all(root);
  std::filesystem::create_directories(root + "/bin");
  std::filesystem::create_directories(root + "/libexec/omnikit");
  std::filesystem::create_directories(root + "/build");
  auto make_tool = [](const std::string& path) {
    ASSERT_TRUE(WriteFileAtomically(path, "#!/bin/sh\n").ok());
    std::filesystem::permissions(path, std::filesystem::perms::owner_all);
  };
  make_tool(root + "/libexec/omnikit/omni-vio");
  make_tool(root + "/build/omni-vio");
  Result<std::string> installed = FindTool(root + "/bin/omni", "vio");
  ASSERT_TRUE(installed.ok()) << installed.status().ToString();
  EXPECT_EQ(std::filesystem::path(*installed).lexically_normal(), std::filesystem::path(root + "/libexec/omnikit/omni-vio"));
  EXPECT_EQ(FindTool(root + "/build/omni", "vio").value(), root + "/build/omni-vio");  // Beside it first.
  Result<std::string> missing = FindTool(root + "/bin/omni", "depth");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.status().message().find("omni-depth"), std::string::npos);
  EXPECT_NE(missing.status().message().find("libexec/omnikit"), std::string::npos) << missing.status().message();
  // A file that is not executable is not a tool.
  ASSERT_TRUE(WriteFileAtomically(root + "/build/omni-sim", "x").ok());
  std::filesystem::permissions(root + "/build/omni-sim", std::filesystem::perms::owner_read);
  EXPECT_FALSE(FindTool(root + "/build/omni", "sim").ok());
  setenv("OMNIKIT_OMNI", "/somewhere/bin/omni", 1);
  EXPECT_EQ(OmniCommandPath(), "/somewhere/bin/omni");
  unsetenv("OMNIKIT_OMNI");
  EXPECT_EQ(OmniCommandPath(), ExecutablePath());
}

}  // namespace
}  // namespace omni
