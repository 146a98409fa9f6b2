#pragma once
// Small file helpers shared by every module.

#include <functional>
#include <initializer_list>
#include <memory>
#include <string>
#include <string_view>

#include "omni/core/status.h"

namespace omni {

// Reads a whole file. Errors name the path.
Result<std::string> ReadFileToString(const std::string& path);

// A whole file's bytes, read-only: mapped where the file is a regular one (no copy, no zero-fill:
// a 10 MB trajectory costs its page-cache faults only), read into memory otherwise (a pipe).
class FileBytes {
 public:
  FileBytes() = default;
  FileBytes(const FileBytes&) = delete;
  FileBytes& operator=(const FileBytes&) = delete;
  ~FileBytes();
  std::string_view view() const { return {data_, size_}; }

 private:
  friend Result<std::shared_ptr<const FileBytes>> MapFile(const std::string& path);
  const char* data_ = nullptr;
  size_t size_ = 0;
  bool mapped_ = false;
  std::string copy_;
};
Result<std::shared_ptr<const FileBytes>> MapFile(const std::string& path);

// Whether `path` can be created: its folder exists and is a folder. The error names the path as
// given (never a temporary name) and what to do ("the folder 'out' does not exist: create it
// first (mkdir -p out)"). Every writer checks it before it makes its temporary file.
Status CheckOutputPath(const std::string& path);
// CheckOutputPath of each path that is not empty (a command's optional outputs, before its work).
Status CheckOutputPaths(std::initializer_list<std::string> paths);

// Writes `content` to `path` through a temporary file in the same folder and a rename, so that a
// reader never sees a half-written file and a failure leaves any previous file intact.
Status WriteFileAtomically(const std::string& path, const std::string& content);

// The same for a file another writer makes: `write(tmp)` fills a temporary file beside `path`
// (".NAME.partial.EXT": the same folder and extension, for writers that go by the extension), which
// then replaces `path` by a rename. On failure the temporary file is removed and a previous file at
// `path` is left as it was.
Status ReplaceFileAtomically(const std::string& path, const std::function<Status(const std::string& tmp)>& write);

// `p` as seen from the folder `dir` (paths in a config file are relative to the file's folder):
// unchanged when empty or absolute, or when `dir` is empty.
std::string ResolveRelativeTo(const std::string& dir, const std::string& p);

}  // namespace omni
