#include "omni/core/file_util.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

namespace omni {

Result<std::string> ReadFileToString(const std::string& path) {
  // One read into a string of the file's size (a stream into an ostringstream copied the bytes
  // three times; 0.3 s of `omni eval ate` on two 7 MB files); pipes and /proc files, whose size
  // says nothing, are read on until their end.
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) return NotFoundError("cannot open '" + path + "': " + std::strerror(errno));
  std::string out;
  struct stat st {};
  if (::fstat(::fileno(f), &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0) out.resize(static_cast<size_t>(st.st_size));
  size_t have = 0;
  for (;;) {
    if (have < out.size()) {
      const size_t n = std::fread(out.data() + have, 1, out.size() - have, f);
      if (n == 0) break;
      have += n;
      continue;
    }
    char more[64 * 1024];  // Past the size fstat gave (a file still growing, a pipe).
    const size_t n = std::fread(more, 1, sizeof more, f);
    if (n == 0) break;
    out.append(more, n);
    have += n;
  }
  const bool failed = std::ferror(f) != 0;
  std::fclose(f);
  if (failed) return IoError("error reading '" + path + "'");
  out.resize(have);
  return out;
}

FileBytes::~FileBytes() {
  if (mapped_) ::munmap(const_cast<char*>(data_), size_);
}

Result<std::shared_ptr<const FileBytes>> MapFile(const std::string& path) {
  auto bytes = std::make_shared<FileBytes>();
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return NotFoundError("cannot open '" + path + "': " + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) == 0 && S_ISREG(st.st_mode) && st.st_size > 0) {
    void* p = ::mmap(nullptr, static_cast<size_t>(st.st_size), PROT_READ, MAP_PRIVATE | MAP_POPULATE, fd, 0);
    if (p != MAP_FAILED) {
      ::close(fd);
      bytes->data_ = static_cast<const char*>(p);
      bytes->size_ = static_cast<size_t>(st.st_size);
      bytes->mapped_ = true;
      return std::shared_ptr<const FileBytes>(std::move(bytes));
    }
  }
  ::close(fd);
  OMNI_ASSIGN_OR_RETURN(bytes->copy_, ReadFileToString(path));
  bytes->data_ = bytes->copy_.data();
  bytes->size_ = bytes->copy_.size();
  return std::shared_ptr<const FileBytes>(std::move(bytes));
}

Status CheckOutputPath(const std::string& path) {
  if (path.empty()) return InvalidArgumentError("an output path is empty");
  const std::filesystem::path p(path);
  if (p.filename().empty() || p.filename() == "." || p.filename() == "..") {
    return InvalidArgumentError("cannot write '" + path + "': it names a folder, not a file");
  }
  const std::filesystem::path dir = p.parent_path();
  if (dir.empty()) return Status::Ok();
  std::error_code ec;
  const auto st = std::filesystem::status(dir, ec);
  if (!std::filesystem::exists(st)) {
    return NotFoundError("cannot write '" + path + "': the folder '" + dir.string() + "' does not exist (create it first: mkdir -p " + dir.string() + ")");
  }
  if (!std::filesystem::is_directory(st)) return InvalidArgumentError("cannot write '" + path + "': '" + dir.string() + "' is not a folder");
  return Status::Ok();
}

Status CheckOutputPaths(std::initializer_list<std::string> paths) {
  for (const std::string& p : paths) {
    if (!p.empty()) OMNI_RETURN_IF_ERROR(CheckOutputPath(p));
  }
  return Status::Ok();
}

Status ReplaceFileAtomically(const std::string& path, const std::function<Status(const std::string& tmp)>& write) {
  OMNI_RETURN_IF_ERROR(CheckOutputPath(path));
  const std::filesystem::path p(path);
  const std::string tmp = (p.parent_path() / ("." + p.stem().string() + ".partial" + p.extension().string())).string();
  if (Status s = write(tmp); !s.ok()) {
    std::remove(tmp.c_str());
    return s;
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string err = std::strerror(errno);
    std::remove(tmp.c_str());
    return IoError("cannot rename '" + tmp + "' to '" + path + "': " + err);
  }
  return Status::Ok();
}

Status WriteFileAtomically(const std::string& path, const std::string& content) {
  return ReplaceFileAtomically(path, [&](const std::string& tmp) -> Status {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (f == nullptr) return IoError("cannot create '" + tmp + "': " + std::strerror(errno));
    const size_t written = std::fwrite(content.data(), 1, content.size(), f);
    const bool flushed = std::fflush(f) == 0 && ::fsync(fileno(f)) == 0;
    const bool closed = std::fclose(f) == 0;
    if (written != content.size() || !flushed || !closed) return IoError("cannot write '" + path + "': " + std::strerror(errno));
    return Status::Ok();
  });
}

std::string ResolveRelativeTo(const std::string& dir, const std::string& p) {
  if (p.empty() || dir.empty() || std::filesystem::path(p).is_absolute()) return p;
  return (std::filesystem::path(dir) / p).lexically_normal().string();
}

}  // namespace omni
