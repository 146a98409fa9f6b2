#pragma once
// YAML-to-Options helpers. Every configurable class has a nested Options struct; a YAML file maps
// onto it one key per field. YamlReader reads the fields one by one and, at Finish(), reports the
// first problem: a mistyped value or a key that no field claimed (a typo must never be ignored).
// Messages name the file, the line and the full key path ("vio.yaml:12: key 'tracker.max_features'
// ...").
//
//   YamlReader r(node, "vio.yaml");
//   r.Read("max_features", &options.max_features);
//   YamlReader tracker = r.Child("tracker");
//   tracker.Read("window", &options.tracker.window);
//   OMNI_RETURN_IF_ERROR(tracker.Finish());
//   OMNI_RETURN_IF_ERROR(r.Finish());

#include <yaml-cpp/yaml.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <set>
#include <string>
#include <string_view>
#include <vector>

#include "omni/core/status.h"

namespace omni {

// Parses a YAML file. Accepts OpenCV's "%YAML:1.0" first line (Kalibr and VINS files carry it).
// Errors name the file and the line.
Result<YAML::Node> LoadYamlFile(const std::string& path);
// Same for text in memory; `name` is used in messages in place of a file name.
Result<YAML::Node> ParseYamlString(const std::string& text, const std::string& name);

class YamlReader {
 public:
  // `node` must be a map (or null/absent: every Read keeps its default). `file` is for messages;
  // `prefix` is the dotted path of `node` inside the file ("" at the top).
  YamlReader(YAML::Node node, std::string file, std::string prefix = "");

  // Reads an optional key into *out; absent keys keep *out unchanged. Supported T: bool, int,
  // int64_t, double, std::string, std::vector<double>, std::vector<int>, std::vector<std::string>.
  template <typename T>
  void Read(const std::string& key, T* out) {
    ReadImpl(key, out, /*required=*/false);
  }
  // Same, but an absent key is an error.
  template <typename T>
  void Require(const std::string& key, T* out) {
    ReadImpl(key, out, /*required=*/true);
  }
  // Reads a string key and maps it through `from_string` (an enum's FromString).
  template <typename E>
  void ReadEnum(const std::string& key, E* out, std::function<Result<E>(std::string_view)> from_string) {
    std::string name;
    if (!Has(key)) return;
    ReadImpl(key, &name, false);
    if (!status_.ok()) return;
    Result<E> value = from_string(name);
    if (!value.ok()) {
      Fail(key, value.status().message());
      return;
    }
    *out = *value;
  }

  bool Has(const std::string& key) const;
  // A reader for a nested map; the key counts as known. The child's own Finish() checks its keys.
  YamlReader Child(const std::string& key);
  // The raw node of a key (marks it as known), for shapes the typed readers do not cover.
  YAML::Node Raw(const std::string& key);

  // Records an error against `key` (for checks the caller makes, e.g. a matrix of the wrong size).
  void Fail(const std::string& key, const std::string& message);

  // The first error so far, else an error for the first key nobody read, else OK.
  Status Finish() const;
  // The first error so far (without the unknown-key check).
  const Status& status() const { return status_; }

  const std::string& file() const { return file_; }
  std::string KeyPath(const std::string& key) const;
  // "file:line" of a key (or of the map itself when the key is absent).
  std::string Where(const std::string& key) const;

 private:
  template <typename T>
  void ReadImpl(const std::string& key, T* out, bool required);

  YAML::Node node_;
  std::string file_;
  std::string prefix_;
  std::set<std::string> used_;
  Status status_;
};

extern template void YamlReader::ReadImpl<bool>(const std::string&, bool*, bool);
extern template void YamlReader::ReadImpl<int>(const std::string&, int*, bool);
extern template void YamlReader::ReadImpl<int64_t>(const std::string&, int64_t*, bool);
extern template void YamlReader::ReadImpl<double>(const std::string&, double*, bool);
extern template void YamlReader::ReadImpl<std::string>(const std::string&, std::string*, bool);
extern template void YamlReader::ReadImpl<std::vector<double>>(const std::string&, std::vector<double>*, bool);
extern template void YamlReader::ReadImpl<std::vector<int>>(const std::string&, std::vector<int>*, bool);
extern template void YamlReader::ReadImpl<std::vector<std::string>>(const std::string&, std::vector<std::string>*, bool);

}  // namespace omni
