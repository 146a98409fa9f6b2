#pragma once
// One description of an Options struct serves both directions: reading it from YAML (unknown keys
// are errors, through YamlReader) and dumping every field with its default and its documentation
// (`--dump-config`). An Options struct provides
//
//   template <typename V> void VisitFields(V& v) {
//     v.Field("max_features", &max_features, "features per camera");
//     v.Section("tracker", "Lucas-Kanade tracking", [&](auto& s) { tracker.VisitFields(s); });
//   }
//
// and LoadOptionsYaml / DumpOptionsYaml do the rest. Field types are those YamlReader reads; an
// enum is a field with its names,
//
//   static constexpr EnumName<Source> kSourceNames[] = {{Source::kV4l2, "v4l2"}, {Source::kReplay, "replay"}};
//   v.Enum("source", &source, kSourceNames, "v4l2 or replay");
//
// read from its name (any other is an error listing the names) and dumped as it.
#include <cmath>
#include <sstream>
#include <string>
#include <string_view>
#include <vector>

#include <fmt/format.h>

#include "omni/core/enum_names.h"
#include "omni/core/options.h"

namespace omni {

class OptionsYamlReadVisitor {
 public:
  explicit OptionsYamlReadVisitor(YamlReader* reader) : reader_(reader) {}
  template <typename T>
  void Field(const std::string& key, T* value, const char* /*doc*/) {
    reader_->Read(key, value);
  }
  template <typename E, size_t N>
  void Enum(const std::string& key, E* value, const EnumName<E> (&names)[N], const char* /*doc*/) {
    reader_->ReadEnum<E>(key, value, [&names](std::string_view n) { return EnumFromString(n, names); });
  }
  template <typename Fn>
  void Section(const std::string& key, const char* /*doc*/, Fn fn) {
    YamlReader child = reader_->Child(key);
    OptionsYamlReadVisitor v(&child);
    fn(v);
    Status s = v.status();
    if (s.ok()) s = child.Finish();
    if (!s.ok() && status_.ok()) status_ = s;
  }
  Status status() const { return status_; }

 private:
  YamlReader* reader_;
  Status status_;
};

class OptionsYamlDumpVisitor {
 public:
  explicit OptionsYamlDumpVisitor(int indent = 0) : indent_(indent) {}
  template <typename T>
  void Field(const std::string& key, T* value, const char* doc) {
    Line("# " + std::string(doc));
    Line(key + ": " + Format(*value));
  }
  template <typename E, size_t N>
  void Enum(const std::string& key, E* value, const EnumName<E> (&names)[N], const char* doc) {
    std::string name = EnumToString(*value, names);
    Field(key, &name, doc);
  }
  template <typename Fn>
  void Section(const std::string& key, const char* doc, Fn fn) {
    Line("# " + std::string(doc));
    Line(key + ":");
    OptionsYamlDumpVisitor v(indent_ + 2);
    fn(v);
    out_ << v.str();
  }
  std::string str() const { return out_.str(); }

 private:
  void Line(const std::string& s) { out_ << std::string(indent_, ' ') << s << "\n"; }
  static std::string Format(bool v) { return v ? "true" : "false"; }
  static std::string Format(int v) { return std::to_string(v); }
  static std::string Format(int64_t v) { return std::to_string(v); }
  static std::string Format(double v) {  // Shortest text that reads back exactly; YAML's spelling of inf/nan.
    if (std::isnan(v)) return ".nan";
    if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
    return fmt::format("{}", v);
  }
  // A double-quoted YAML scalar: quotes, backslashes and control characters escaped, so any
  // string the reader took (a path with a quote in it) dumps to YAML that reads back the same.
  static std::string Format(const std::string& v) {
    std::string q = "\"";
    for (unsigned char c : v) {
      if (c == '"' || c == '\\') {
        q += '\\';
        q += static_cast<char>(c);
      } else if (c < 0x20 || c == 0x7f) {
        q += fmt::format("\\x{:02x}", c);
      } else {
        q += static_cast<char>(c);
      }
    }
    return q + "\"";
  }
  template <typename T>
  static std::string Format(const std::vector<T>& v) {
    std::string s = "[";
    for (size_t i = 0; i < v.size(); ++i) s += (i ? ", " : "") + Format(v[i]);
    return s + "]";
  }
  int indent_;
  std::ostringstream out_;
};

// Collects the dotted path of every field ("frontend.max_features"), in declaration order.
class OptionsKeysVisitor {
 public:
  explicit OptionsKeysVisitor(std::string prefix = "") : prefix_(std::move(prefix)) {}
  template <typename T>
  void Field(const std::string& key, T* /*value*/, const char* /*doc*/) {
    keys_.push_back(prefix_ + key);
  }
  template <typename E, size_t N>
  void Enum(const std::string& key, E* /*value*/, const EnumName<E> (&/*names*/)[N], const char* /*doc*/) {
    keys_.push_back(prefix_ + key);
  }
  template <typename Fn>
  void Section(const std::string& key, const char* /*doc*/, Fn fn) {
    OptionsKeysVisitor v(prefix_ + key + ".");
    fn(v);
    keys_.insert(keys_.end(), v.keys_.begin(), v.keys_.end());
  }
  const std::vector<std::string>& keys() const { return keys_; }

 private:
  std::string prefix_;
  std::vector<std::string> keys_;
};

template <typename Options>
std::vector<std::string> OptionKeys(const Options& options) {
  Options copy = options;
  OptionsKeysVisitor v;
  copy.VisitFields(v);
  return v.keys();
}

// Reads `path` onto *options (fields absent from the file keep their values), then Validate().
template <typename Options>
Status LoadOptionsYaml(const std::string& path, Options* options) {
  OMNI_ASSIGN_OR_RETURN(YAML::Node node, LoadYamlFile(path));
  YamlReader reader(node, path);
  OptionsYamlReadVisitor v(&reader);
  options->VisitFields(v);
  OMNI_RETURN_IF_ERROR(v.status());
  OMNI_RETURN_IF_ERROR(reader.Finish());
  return options->Validate().WithContext(path);
}

// Every field of `options` as YAML that LoadOptionsYaml reads back, each with its doc line.
template <typename Options>
std::string DumpOptionsYaml(const Options& options) {
  Options copy = options;
  OptionsYamlDumpVisitor v;
  copy.VisitFields(v);
  return v.str();
}

}  // namespace omni
