// The GLIBC_TUNABLES the front gives each tool: glibc's malloc asked for transparent huge pages
// (glibc.malloc.hugetlb=1: its heap and its large mmap'd blocks madvise'd MADV_HUGEPAGE, on a
// kernel whose THP mode is "madvise", Debian's default). The tools stream large buffers (images,
// decompressed chunks, trajectories of 100k poses) that glibc maps and unmaps block after block,
// each 4 KiB page faulted in again: on this project's 2-core VM one-core `omni info --check` of a
// 506 MB log took 348k page faults and 7.7 s, 4.9k and 1.9 s with huge pages (/usr/bin/time, one
// run each). scripts/bench_commands, then the same with glibc.malloc.hugetlb=0 right after: `omni
// info --check` 4.85 -> 1.19 s, `omni eval ate` (2 x 100k poses) 0.260 -> 0.144 s, one-core `omni
// vio` 3.9x -> 6.0x real time, `omni depth` 19.5 -> 24.6 frame sets/s.
// A user's own setting of glibc.malloc.hugetlb (0 switches it off) is kept; other tunables too.
#pragma once

#include <algorithm>
#include <string>
#include <string_view>

namespace omni::apps {

inline constexpr std::string_view kHugePageTunable = "glibc.malloc.hugetlb";

// `current`: GLIBC_TUNABLES as the front found it (nullptr: unset).
inline std::string ToolMallocTunables(const char* current) {
  const std::string setting = std::string(kHugePageTunable) + "=1";
  if (current == nullptr || *current == '\0') return setting;
  const std::string_view all = current;
  for (size_t b = 0; b <= all.size();) {  // Colon-separated name=value pairs.
    const size_t e = std::min(all.find(':', b), all.size());
    const std::string_view item = all.substr(b, e - b);
    if (item.substr(0, item.find('=')) == kHugePageTunable) return std::string(all);
    b = e + 1;
  }
  return std::string(all) + ":" + setting;
}

}  // namespace omni::apps
