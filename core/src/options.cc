#include "omni/core/options.h"

#include <fstream>
#include <sstream>

namespace omni {
namespace {

// OpenCV's FileStorage writes "%YAML:1.0", which is not a valid YAML directive; drop that line
// (keeping the line count so that error lines stay right).
std::string StripOpenCvHeader(std::string text) {
  if (text.rfind("%YAML:", 0) == 0) {
    const size_t eol = text.find('\n');
    text = eol == std::string::npos ? std::string() : text.substr(eol);
  }
  return text;
}

template <typename T>
const char* TypeName();
template <> const char* TypeName<bool>() { return "a boolean (true/false)"; }
template <> const char* TypeName<int>() { return "an integer"; }
template <> const char* TypeName<int64_t>() { return "an integer"; }
template <> const char* TypeName<double>() { return "a number"; }
template <> const char* TypeName<std::string>() { return "a string"; }

template <typename T>
bool ConvertScalar(const YAML::Node& n, T* out) {
  if (!n.IsScalar()) return false;
  try {
    *out = n.as<T>();
    return true;
  } catch (const YAML::Exception&) {
    return false;
  }
}

std::string Describe(const YAML::Node& n) {
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a list";
  if (n.IsMap()) return "a map";
  return "nothing";
}

}  // namespace

Result<YAML::Node> ParseYamlString(const std::string& text, const std::string& name) {
  try {
    return YAML::Load(StripOpenCvHeader(text));
  } catch (const YAML::Exception& e) {
    return ParseError(name + ":" + std::to_string(e.mark.line + 1) + ": invalid YAML: " + e.msg);
  }
}

Result<YAML::Node> LoadYamlFile(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return NotFoundError("cannot open '" + path + "'");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return IoError("error reading '" + path + "'");
  return ParseYamlString(ss.str(), path);
}

YamlReader::YamlReader(YAML::Node node, std::string file, std::string prefix)
    : node_(std::move(node)), file_(std::move(file)), prefix_(std::move(prefix)) {
  if (node_ && !node_.IsNull() && !node_.IsMap()) {
    status_ = InvalidArgumentError(Where("") + ": " +
                                   (prefix_.empty() ? std::string("the file") : "key '" + prefix_ + "'") +
                                   " must be a map of keys, got " + Describe(node_));
  }
}

std::string YamlReader::KeyPath(const std::string& key) const {
  if (key.empty()) return prefix_;
  return prefix_.empty() ? key : prefix_ + "." + key;
}

std::string YamlReader::Where(const std::string& key) const {
  YAML::Mark mark = node_ ? node_.Mark() : YAML::Mark::null_mark();
  if (!key.empty() && node_ && node_.IsMap() && node_[key]) mark = node_[key].Mark();
  if (mark.is_null()) return file_;
  return file_ + ":" + std::to_string(mark.line + 1);
}

bool YamlReader::Has(const std::string& key) const {
  return node_ && node_.IsMap() && static_cast<bool>(node_[key]);
}

void YamlReader::Fail(const std::string& key, const std::string& message) {
  if (!status_.ok()) return;  // Keep the first error: later ones are often consequences.
  status_ = InvalidArgumentError(Where(key) + ": key '" + KeyPath(key) + "': " + message);
}

YamlReader YamlReader::Child(const std::string& key) {
  used_.insert(key);
  YamlReader child(Has(key) ? node_[key] : YAML::Node(), file_, KeyPath(key));
  if (!child.status_.ok() && status_.ok()) status_ = child.status_;
  return child;
}

YAML::Node YamlReader::Raw(const std::string& key) {
  used_.insert(key);
  return Has(key) ? node_[key] : YAML::Node();
}

template <typename T>
void YamlReader::ReadImpl(const std::string& key, T* out, bool required) {
  used_.insert(key);
  if (!Has(key)) {
    if (required) Fail(key, "is required but missing");
    return;
  }
  const YAML::Node n = node_[key];
  if constexpr (std::is_same_v<T, std::vector<double>> || std::is_same_v<T, std::vector<int>> ||
                std::is_same_v<T, std::vector<std::string>>) {
    using E = typename T::value_type;
    if (!n.IsSequence()) {
      Fail(key, std::string("expected a list of ") + TypeName<E>() + "s, got " + Describe(n));
      return;
    }
    T values;
    for (size_t i = 0; i < n.size(); ++i) {
      E v{};
      if (!ConvertScalar(n[i], &v)) {
        Fail(key, "element " + std::to_string(i) + ": expected " + TypeName<E>() + ", got " + Describe(n[i]));
        return;
      }
      values.push_back(v);
    }
    *out = std::move(values);
  } else {
    T v{};
    if (!ConvertScalar(n, &v)) {
      Fail(key, std::string("expected ") + TypeName<T>() + ", got " + Describe(n));
      return;
    }
    *out = v;
  }
}

Status YamlReader::Finish() const {
  if (!status_.ok()) return status_;
  if (!node_ || !node_.IsMap()) return Status::Ok();
  for (const auto& kv : node_) {
    if (!kv.first.IsScalar()) {
      return InvalidArgumentError(file_ + ":" + std::to_string(kv.first.Mark().line + 1) + ": a key" +
                                  (prefix_.empty() ? std::string() : " in '" + prefix_ + "'") + " is " + Describe(kv.first) + ", not a name");
    }
    const std::string key = kv.first.as<std::string>();
    if (used_.count(key) == 0) {
      std::string known;
      for (const auto& k : used_) known += (known.empty() ? "" : ", ") + k;
      return InvalidArgumentError(file_ + ":" + std::to_string(kv.first.Mark().line + 1) + ": unknown key '" +
                                  KeyPath(key) + "'" + (known.empty() ? "" : " (known keys: " + known + ")"));
    }
  }
  return Status::Ok();
}

template void YamlReader::ReadImpl<bool>(const std::string&, bool*, bool);
template void YamlReader::ReadImpl<int>(const std::string&, int*, bool);
template void YamlReader::ReadImpl<int64_t>(const std::string&, int64_t*, bool);
template void YamlReader::ReadImpl<double>(const std::string&, double*, bool);
template void YamlReader::ReadImpl<std::string>(const std::string&, std::string*, bool);
template void YamlReader::ReadImpl<std::vector<double>>(const std::string&, std::vector<double>*, bool);
template void YamlReader::ReadImpl<std::vector<int>>(const std::string&, std::vector<int>*, bool);
template void YamlReader::ReadImpl<std::vector<std::string>>(const std::string&, std::vector<std::string>*, bool);

}  // namespace omni
