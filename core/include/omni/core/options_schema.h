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

#include "omni/core/data_files.h"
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

  // A value as YAML writes it (also the configuration reference's "default" column).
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

 private:
  void Line(const std::string& s) { out_ << std::string(indent_, ' ') << s << "\n"; }
  int indent_;
  std::ostringstream out_;
};

// Every field's valid values as the Options' Validate() decides them (ProbeRanges, below): the
// reference says what a key accepts without a second description of it that could drift.
// Fields are numbered in declaration order (Enum fields too; sections are not fields).
class NumericFieldVisitor {
 public:
  // kind: 0 not numeric, 1 int, 2 int64, 3 double. With set: the target field is given `value`.
  NumericFieldVisitor(int target, bool set, double value) : target_(target), set_(set), value_(value) {}
  template <typename T>
  void Field(const std::string& /*key*/, T* v, const char* /*doc*/) {
    if (n_++ == target_) Visit(v);
  }
  template <typename E, size_t N>
  void Enum(const std::string& /*key*/, E* /*value*/, const EnumName<E> (&/*names*/)[N], const char* /*doc*/) {
    ++n_;
  }
  template <typename Fn>
  void Section(const std::string& /*key*/, const char* /*doc*/, Fn fn) {
    fn(*this);
  }
  int count() const { return n_; }
  int kind() const { return kind_; }
  double value() const { return found_; }

 private:
  void Visit(int* v) { Take(v, 1); }
  void Visit(int64_t* v) { Take(v, 2); }
  void Visit(double* v) { Take(v, 3); }
  template <typename T>
  void Visit(T* /*v*/) {}
  template <typename T>
  void Take(T* v, int kind) {
    kind_ = kind;
    found_ = static_cast<double>(*v);
    if (set_) *v = static_cast<T>(value_);
  }
  int target_, n_ = 0, kind_ = 0;
  bool set_;
  double value_, found_ = 0;
};

// Per field (declaration order), what Validate() accepts for it with every other key at its value
// in `options`: "> 0", ">= 1, <= 64", "any", or "" where it is not a number. Found by bisection
// between the value and +-1e12 (int: +-2e9), the boundary written as the round number it is
// (">=" where the round number passes, ">" where only beyond it does); where a value inside the
// bounds found is refused too (odd values only, say), "not an interval: see the error".
template <typename Options>
std::vector<std::string> ProbeRanges(const Options& options) {
  Options copy = options;
  NumericFieldVisitor counter(-1, false, 0);
  copy.VisitFields(counter);
  std::vector<std::string> out(counter.count());
  for (int k = 0; k < counter.count(); ++k) {
    Options probe_kind = options;
    NumericFieldVisitor kind(k, false, 0);
    probe_kind.VisitFields(kind);
    if (kind.kind() == 0) continue;
    const bool integral = kind.kind() != 3;
    const double d = kind.value(), far = kind.kind() == 1 ? 2e9 : 1e12;
    auto ok = [&](double v) {
      if (integral) v = std::round(v);
      Options p = options;
      NumericFieldVisitor set(k, true, v);
      p.VisitFields(set);
      return p.Validate().ok();
    };
    if (!std::isfinite(d) || !ok(d)) {
      out[k] = "?";
      continue;
    }
    // The boundary between a refused `bad` and an accepted `good`, as "op number".
    auto bound = [&](double bad, double good, bool lower) -> std::string {
      for (int i = 0; i < 200 && std::abs(good - bad) > (integral ? 1.0 : 1e-12 * std::max(1.0, std::abs(good))); ++i) {
        const double mid = integral ? std::floor((bad + good) / 2) + (lower ? 1 : 0) : (bad + good) / 2;
        if (mid == bad || mid == good) break;
        (ok(mid) ? good : bad) = mid;
      }
      if (integral) return fmt::format("{} {}", lower ? ">=" : "<=", static_cast<int64_t>(std::round(good)));
      // The round number the boundary is (0, then 1 to 12 significant digits), closed or open.
      const double step = 1e-9 * std::max(1.0, std::abs(good));
      auto try_at = [&](double c) -> std::string {
        const bool in = ok(c), just_out = !ok(lower ? c - step : c + step), just_in = ok(lower ? c + step : c - step);
        if (in && just_out) return fmt::format("{} {}", lower ? ">=" : "<=", c);
        if (!in && just_in) return fmt::format("{} {}", lower ? ">" : "<", c);
        return "";
      };
      if (std::abs(good) < 1e-6 * std::max(1.0, std::abs(d))) {
        if (std::string r = try_at(0.0); !r.empty()) return r;
      }
      for (int digits = 1; digits <= 12; ++digits) {
        const double c = std::stod(fmt::format("{:.{}g}", good, digits));
        if (std::abs(c - good) > 1e-6 * std::max(1.0, std::abs(good))) continue;
        if (std::string r = try_at(c); !r.empty()) return r;
      }
      return fmt::format("{} {:.6g}", lower ? ">" : "<", good);
    };
    std::string lo, hi;
    double lo_v = -far, hi_v = far;
    if (!ok(-far)) {
      lo = bound(-far, d, true);
      lo_v = std::stod(lo.substr(lo.find(' ') + 1));
    }
    if (!ok(far)) {
      hi = bound(far, d, false);
      hi_v = std::stod(hi.substr(hi.find(' ') + 1));
    }
    out[k] = lo.empty() && hi.empty() ? "any" : lo + (lo.empty() || hi.empty() ? "" : ", ") + hi;
    // Inside the bounds: a few values spread over them (and around the default) must pass.
    bool gaps = false;
    const double a = std::max(lo_v, -1e6), b = std::min(hi_v, 1e6);
    for (int i = 1; i < 16 && !gaps; ++i) {
      const double v = a + (b - a) * i / 16;
      if (v > lo_v && v < hi_v && !ok(v)) gaps = true;
    }
    if (gaps) out[k] = "not an interval: see the error";
  }
  return out;
}

// Every field as a row of a Markdown table, `| key | type | default | valid | description |`,
// with the dotted key ("frontend.max_features"): the configuration reference
// (docs/reference/config.md), generated by `--dump-config-markdown` from the same VisitFields that
// reads and dumps the YAML, and the ranges that Validate() enforces (ProbeRanges).
class OptionsMarkdownVisitor {
 public:
  OptionsMarkdownVisitor(const std::vector<std::string>* ranges, int* index, std::string prefix = "")
      : ranges_(ranges), index_(index), prefix_(std::move(prefix)) {}
  template <typename T>
  void Field(const std::string& key, T* value, const char* doc) {
    Row("`" + prefix_ + key + "`", TypeName(*value), "`" + OptionsYamlDumpVisitor::Format(*value) + "`", NextRange(), doc);
  }
  template <typename E, size_t N>
  void Enum(const std::string& key, E* value, const EnumName<E> (&names)[N], const char* doc) {
    std::string type = "one of";
    for (size_t i = 0; i < N; ++i) type += std::string(i == 0 ? " `" : ", `") + names[i].name + "`";
    NextRange();
    Row("`" + prefix_ + key + "`", type, "`" + std::string(EnumToString(*value, names)) + "`", "", doc);
  }
  template <typename Fn>
  void Section(const std::string& key, const char* doc, Fn fn) {
    Row("**`" + prefix_ + key + "`**", "section", "", "", doc);
    OptionsMarkdownVisitor v(ranges_, index_, prefix_ + key + ".");
    fn(v);
    rows_ += v.rows_;
  }
  std::string str() const { return "| key | type | default | valid | description |\n|---|---|---|---|---|\n" + rows_; }

 private:
  std::string NextRange() {
    const int i = (*index_)++;
    return ranges_ && i < static_cast<int>(ranges_->size()) ? (*ranges_)[i] : "";
  }
  static std::string Cell(const std::string& s) {
    std::string out;
    for (char c : s) {
      if (c == '|')
        out += "\\|";
      else if (c == '\n')
        out += ' ';
      else
        out += c;
    }
    return out;
  }
  void Row(const std::string& key, const std::string& type, const std::string& def, const std::string& valid, const std::string& doc) {
    rows_ += "| " + Cell(key) + " | " + Cell(type) + " | " + Cell(def) + " | " + Cell(valid) + " | " + Cell(doc) + " |\n";
  }
  static std::string TypeName(bool) { return "bool"; }
  static std::string TypeName(int) { return "int"; }
  static std::string TypeName(int64_t) { return "int64"; }
  static std::string TypeName(double) { return "number"; }
  static std::string TypeName(const std::string&) { return "string"; }
  template <typename T>
  static std::string TypeName(const std::vector<T>&) {
    return "list of " + TypeName(T{});
  }
  const std::vector<std::string>* ranges_;
  int* index_;
  std::string prefix_;
  std::string rows_;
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

// Reads `given` onto *options (fields absent from the file keep their values), then Validate().
// A relative path that is no file here names a shipped one (ResolveDataFile:
// "batch_vio/presets/fine.yaml", "hw/omninxt/live.yaml" from any folder).
template <typename Options>
Status LoadOptionsYaml(const std::string& given, Options* options) {
  OMNI_ASSIGN_OR_RETURN(const std::string path, ResolveDataFile(given));
  OMNI_ASSIGN_OR_RETURN(YAML::Node node, LoadYamlFile(path));
  YamlReader reader(node, path);
  OptionsYamlReadVisitor v(&reader);
  options->VisitFields(v);
  OMNI_RETURN_IF_ERROR(v.status());
  OMNI_RETURN_IF_ERROR(reader.Finish());
  return options->Validate().WithContext(path);
}

// Every field of `options` as a Markdown table (OptionsMarkdownVisitor).
template <typename Options>
std::string DumpOptionsMarkdown(const Options& options) {
  const std::vector<std::string> ranges = ProbeRanges(options);
  Options copy = options;
  int index = 0;
  OptionsMarkdownVisitor v(&ranges, &index);
  copy.VisitFields(v);
  return v.str();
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
