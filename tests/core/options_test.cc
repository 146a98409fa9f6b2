// YAML-to-Options helpers: unknown and mistyped keys are reported with file, line and key path.
#include "omni/core/options.h"

#include <filesystem>
#include <limits>

#include "omni/core/file_util.h"
#include "omni/core/options_schema.h"

#include <gtest/gtest.h>

namespace omni {
namespace {

struct TrackerOptions {
  int max_features = 100;
  double min_distance_px = 20.0;
};

struct VioOptions {
  bool estimate_extrinsics = false;
  std::string solver = "dense_schur";
  std::vector<int> cameras = {0, 1, 2, 3};
  TrackerOptions tracker;
};

Status ParseVio(const std::string& yaml, VioOptions* o) {
  OMNI_ASSIGN_OR_RETURN(const YAML::Node node, ParseYamlString(yaml, "vio.yaml"));
  YamlReader r(node, "vio.yaml");
  r.Read("estimate_extrinsics", &o->estimate_extrinsics);
  r.Read("solver", &o->solver);
  r.Read("cameras", &o->cameras);
  YamlReader t = r.Child("tracker");
  t.Read("max_features", &o->tracker.max_features);
  t.Read("min_distance_px", &o->tracker.min_distance_px);
  OMNI_RETURN_IF_ERROR(t.Finish());
  return r.Finish();
}

TEST(YamlReader, ReadsValuesAndKeepsDefaults) {
  VioOptions o;
  ASSERT_TRUE(ParseVio("solver: sparse\ntracker:\n  max_features: 50\n", &o).ok());
  EXPECT_EQ(o.solver, "sparse");
  EXPECT_EQ(o.tracker.max_features, 50);
  EXPECT_EQ(o.tracker.min_distance_px, 20.0);  // Default kept.
  EXPECT_EQ(o.cameras.size(), 4u);
  VioOptions empty;
  EXPECT_TRUE(ParseVio("", &empty).ok());
}

TEST(YamlReader, UnknownKeyNamesFileLineAndPath) {
  VioOptions o;
  const Status s = ParseVio("solver: sparse\ntracker:\n  max_featurs: 50\n", &o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("vio.yaml:3"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("'tracker.max_featurs'"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("max_features"), std::string::npos) << "should list the known keys: " << s.message();
  const Status top = ParseVio("solvr: x\n", &o);
  ASSERT_FALSE(top.ok());
  EXPECT_NE(top.message().find("unknown key 'solvr'"), std::string::npos) << top.message();
}

// A key that is a list or a map names no option: an error with the line, not a YAML exception.
TEST(YamlReader, KeyThatIsNotAScalar) {
  VioOptions o;
  const Status s = ParseVio("solver: x\n? [a, b]\n: 1\n", &o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("vio.yaml:2"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("not a name"), std::string::npos) << s.message();
  const Status nested = ParseVio("tracker:\n  ? {k: 1}\n  : 2\n", &o);
  ASSERT_FALSE(nested.ok());
  EXPECT_NE(nested.message().find("'tracker'"), std::string::npos) << nested.message();
}

struct Paths {
  std::string file = "a.yaml";
  double limit = 1.0;
  std::vector<std::string> names = {"x"};
  template <typename V>
  void VisitFields(V& v) {
    v.Field("file", &file, "a path");
    v.Field("names", &names, "some names");
    v.Field("limit", &limit, "a number");
  }
  Status Validate() const { return Status::Ok(); }
};

// --dump-config of strings with quotes, backslashes and control characters reads back the same
// strings (the dump wrote them inside double quotes unescaped; found by the options fuzzer).
TEST(OptionsSchema, DumpOfAnyStringReadsBack) {
  Paths p;
  p.file = std::string("we\"ird\\path\x01\ttab\n.yaml ") + "\xc3\xa9";
  p.names = {"a\"", "\\", "", "#not a comment", "x: y"};
  p.limit = -std::numeric_limits<double>::infinity();  // Dumped as YAML's -.inf, not fmt's -inf.
  const std::string dir = ::testing::TempDir() + "/options_dump";
  std::filesystem::create_directories(dir);
  ASSERT_TRUE(WriteFileAtomically(dir + "/p.yaml", DumpOptionsYaml(p)).ok());
  Paths back;
  back.names.clear();
  const Status s = LoadOptionsYaml(dir + "/p.yaml", &back);
  ASSERT_TRUE(s.ok()) << s.ToString() << "\n" << DumpOptionsYaml(p);
  EXPECT_EQ(back.file, p.file);
  EXPECT_EQ(back.names, p.names);
  EXPECT_EQ(back.limit, p.limit);
  p.limit = 0.1 + 0.2;  // Shortest text that reads back to the same double.
  ASSERT_TRUE(WriteFileAtomically(dir + "/p.yaml", DumpOptionsYaml(p)).ok());
  ASSERT_TRUE(LoadOptionsYaml(dir + "/p.yaml", &back).ok());
  EXPECT_EQ(back.limit, p.limit);
}

enum class Fusion { kTsdf, kVoxel, kNone };
constexpr EnumName<Fusion> kFusionNames[] = {{Fusion::kTsdf, "tsdf"}, {Fusion::kVoxel, "voxel"}, {Fusion::kNone, "none"}};
struct Mapping {
  Fusion fusion = Fusion::kTsdf;
  template <typename V>
  void VisitFields(V& v) {
    v.Enum("fusion", &fusion, kFusionNames, "world cloud fusion");
  }
  Status Validate() const { return Status::Ok(); }
};

// An enum field reads its names, dumps its name, and refuses anything else listing the names.
TEST(OptionsSchema, EnumFieldsByName) {
  const std::string dir = ::testing::TempDir() + "/options_enum";
  std::filesystem::create_directories(dir);
  Mapping m;
  m.fusion = Fusion::kNone;
  const std::string dump = DumpOptionsYaml(m);
  EXPECT_NE(dump.find("fusion: \"none\""), std::string::npos) << dump;
  ASSERT_TRUE(WriteFileAtomically(dir + "/m.yaml", dump).ok());
  Mapping back;
  ASSERT_TRUE(LoadOptionsYaml(dir + "/m.yaml", &back).ok());
  EXPECT_EQ(back.fusion, Fusion::kNone);
  ASSERT_TRUE(WriteFileAtomically(dir + "/m.yaml", "fusion: voxel\n").ok());
  ASSERT_TRUE(LoadOptionsYaml(dir + "/m.yaml", &back).ok());
  EXPECT_EQ(back.fusion, Fusion::kVoxel);
  ASSERT_TRUE(WriteFileAtomically(dir + "/m.yaml", "\nfusion: octree\n").ok());
  const Status bad = LoadOptionsYaml(dir + "/m.yaml", &back);
  EXPECT_NE(bad.message().find("m.yaml:2: key 'fusion': 'octree' is not tsdf, voxel or none"), std::string::npos) << bad.ToString();
  EXPECT_EQ(back.fusion, Fusion::kVoxel);  // Unchanged by the bad file.
  EXPECT_EQ(OptionKeys(m), std::vector<std::string>{"fusion"});
  EXPECT_STREQ(EnumToString(Fusion::kVoxel, kFusionNames), "voxel");
  EXPECT_FALSE(EnumFromString("", kFusionNames).ok());
}

TEST(YamlReader, MistypedValues) {
  VioOptions o;
  Status s = ParseVio("tracker:\n  max_features: lots\n", &o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("vio.yaml:2: key 'tracker.max_features': expected an integer, got 'lots'"), std::string::npos) << s.message();
  s = ParseVio("tracker:\n  max_features: 1.5\n", &o);
  EXPECT_FALSE(s.ok());
  s = ParseVio("estimate_extrinsics: maybe\n", &o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("boolean"), std::string::npos);
  s = ParseVio("cameras: [0, one]\n", &o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("element 1"), std::string::npos) << s.message();
  s = ParseVio("cameras: 3\n", &o);
  EXPECT_FALSE(s.ok());
  s = ParseVio("tracker: 5\n", &o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("must be a map"), std::string::npos) << s.message();
}

TEST(YamlReader, RequiredAndEnum) {
  auto node = ParseYamlString("mode: fast\n", "x.yaml");
  ASSERT_TRUE(node.ok());
  YamlReader r(*node, "x.yaml");
  enum class Mode { kFast, kSlow };
  Mode mode = Mode::kSlow;
  r.ReadEnum<Mode>("mode", &mode, [](std::string_view s) -> Result<Mode> {
    if (s == "fast") return Mode::kFast;
    if (s == "slow") return Mode::kSlow;
    return InvalidArgumentError("expected fast or slow, got '" + std::string(s) + "'");
  });
  EXPECT_EQ(mode, Mode::kFast);
  double rate = 0;
  r.Require("rate", &rate);
  const Status s = r.Finish();
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("'rate': is required"), std::string::npos) << s.message();
}

TEST(Yaml, OpenCvHeaderAndSyntaxErrors) {
  auto ok = ParseYamlString("%YAML:1.0\n---\na: 1\n", "cv.yaml");
  ASSERT_TRUE(ok.ok()) << ok.status().ToString();
  EXPECT_EQ((*ok)["a"].as<int>(), 1);
  auto bad = ParseYamlString("a: [1, 2\nb: 3\n", "broken.yaml");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("broken.yaml:"), std::string::npos) << bad.status().message();
  auto missing = LoadYamlFile("/nonexistent/file.yaml");
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), StatusCode::kNotFound);
}

// The configuration reference's "valid" column comes from Validate() itself: a closed integer
// range, an open and a closed lower bound on numbers, an unbounded number, a constraint that is not
// an interval (odd values only, flagged), a field in a section, and non-numeric fields left empty.
struct ProbedOptions {
  int levels = 3;       // 1..8
  double sigma = 0.5;   // > 0
  double margin = 0.0;  // >= 0
  double gain = 1.0;    // anything
  int window = 11;      // odd, >= 3
  std::string name = "x";
  struct Inner {
    int64_t budget = 100;  // <= 5000
    template <typename V>
    void VisitFields(V& v) {
      v.Field("budget", &budget, "budget");
    }
  } inner;
  template <typename V>
  void VisitFields(V& v) {
    v.Field("levels", &levels, "pyramid levels");
    v.Field("sigma", &sigma, "noise");
    v.Field("margin", &margin, "margin, m");
    v.Field("gain", &gain, "gain");
    v.Field("window", &window, "window, px");
    v.Field("name", &name, "a name");
    v.Section("inner", "inner things", [&](auto& s) { inner.VisitFields(s); });
  }
  Status Validate() const {
    if (levels < 1 || levels > 8) return InvalidArgumentError("levels: 1..8");
    if (!(sigma > 0)) return InvalidArgumentError("sigma > 0");
    if (!(margin >= 0)) return InvalidArgumentError("margin >= 0");
    if (window < 3 || window % 2 == 0) return InvalidArgumentError("window: odd, >= 3");
    if (inner.budget > 5000) return InvalidArgumentError("budget <= 5000");
    return Status::Ok();
  }
};

TEST(OptionsSchema, RangesAreProbedFromValidate) {
  const std::vector<std::string> r = ProbeRanges(ProbedOptions{});
  ASSERT_EQ(r.size(), 7u);
  EXPECT_EQ(r[0], ">= 1, <= 8");
  EXPECT_EQ(r[1], "> 0");
  EXPECT_EQ(r[2], ">= 0");
  EXPECT_EQ(r[3], "any");
  EXPECT_EQ(r[4], "not an interval: see the error");
  EXPECT_EQ(r[5], "");
  EXPECT_EQ(r[6], "<= 5000");
  const std::string md = DumpOptionsMarkdown(ProbedOptions{});
  EXPECT_NE(md.find("| `levels` | int | `3` | >= 1, <= 8 | pyramid levels |"), std::string::npos) << md;
  EXPECT_NE(md.find("| `inner.budget` | int64 | `100` | <= 5000 | budget |"), std::string::npos) << md;
  EXPECT_NE(md.find("| **`inner`** | section |  |  | inner things |"), std::string::npos) << md;
}

}  // namespace
}  // namespace omni
