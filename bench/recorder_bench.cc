// The recorder's writer (RecordWriter: queue, writer thread, LogWriter, MCAP chunks, file) at the
// real load: 4 x 1280x800 mono8 frame sets at 20 Hz plus a 500 Hz IMU, pushed in real time for
// a few seconds, per compression (none, lz4, zstd level 1) and chunk size. Reported: the writer's CPU time as a
// share of one core (process CPU time minus the pushing thread's), file size against the raw
// bytes, and the writer's throughput flat out (pushes as fast as its queue drains). The baseline
// in the same run is a plain buffered fwrite of the same bytes (its CPU share at the same pace).
//   bench/recorder_bench [seconds per case, default 5] [folder, default /tmp]
#include <time.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <fmt/format.h>

#include "bench_table.h"
#include "omni/core/rig.h"
#include "omni/recorder/record_writer.h"
#include "omni/recorder/sources.h"

namespace {

using namespace omni;
constexpr int kWidth = 1280, kHeight = 800, kCameras = 4;

// Precise CPU clocks (getrusage is sampled per tick, too coarse for a 2 ms fwrite).
double CpuSeconds(clockid_t which) {
  timespec t{};
  clock_gettime(which, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}
constexpr clockid_t kProcess = CLOCK_PROCESS_CPUTIME_ID, kThisThread = CLOCK_THREAD_CPUTIME_ID;

// User and system CPU seconds of every thread but this one (/proc/self/task/*/stat, in ticks).
std::pair<double, double> OtherThreadsUserSys() {
  double user = 0, sys = 0;
  const long tick = sysconf(_SC_CLK_TCK);
  const std::string me = std::to_string(gettid());
  for (const auto& e : std::filesystem::directory_iterator("/proc/self/task")) {
    if (e.path().filename() == me) continue;
    std::FILE* f = std::fopen((e.path() / "stat").c_str(), "r");
    if (!f) continue;
    char buf[1024] = {0};
    const size_t n = std::fread(buf, 1, sizeof(buf) - 1, f);
    std::fclose(f);
    std::string line(buf, n);
    std::istringstream rest(line.substr(line.rfind(')') + 2));
    std::string field;
    for (int i = 3; i <= 13; ++i) rest >> field;  // Fields 3..13; utime and stime are 14 and 15.
    double ut = 0, st = 0;
    rest >> ut >> st;
    user += ut / tick, sys += st / tick;
  }
  return {user, sys};
}

struct Frames {
  std::vector<formats::FrameSet> sets;  // 8 distinct sets, reused.
  uint64_t set_bytes = 0;
};

const Frames& TheFrames() {
  static const Frames f = [] {
    Frames fr;
    for (int k = 0; k < 8; ++k) {
      formats::FrameSet s;
      for (int c = 0; c < kCameras; ++c) {
        formats::CameraImage im;
        im.width = kWidth, im.height = kHeight, im.step = kWidth;
        im.data = bench::CameraLikeImage(kWidth, kHeight, c, k);
        s.images.push_back(std::move(im));
      }
      fr.sets.push_back(std::move(s));
    }
    fr.set_bytes = static_cast<uint64_t>(kWidth) * kHeight * kCameras;
    return fr;
  }();
  return f;
}

Rig BenchRig() {
  Result<Rig> rig = LoadRig("hw/omninxt/fisheye_cams.yaml", "hw/omninxt/imu.yaml");  // Run from the repository root.
  if (!rig.ok()) {
    std::fprintf(stderr, "%s\n", rig.status().ToString().c_str());
    std::exit(1);
  }
  return *rig;
}

struct Case {
  std::string name;
  double cpu_share = 0;    // Writer CPU / wall time at the real pace.
  double file_ratio = 0;   // File bytes / raw bytes.
  double flat_mb_s = 0;    // Raw MB/s flat out.
  uint64_t dropped = 0;
  double close_cpu_s = 0;  // CPU seconds of Stop (drain, summary, fsync).
  double sys_share = 0;    // Of cpu_share, in the kernel (page cache writes, page faults).
};

// Pushes `seconds` of data paced in real time (flat out when pace is false); returns the wall time.
double Push(recorder::RecordWriter* w, double seconds, bool pace) {
  const Frames& fr = TheFrames();
  const auto t0 = std::chrono::steady_clock::now();
  const int imu_per_set = 25;
  const int sets = static_cast<int>(seconds * 20);
  for (int k = 0; k < sets; ++k) {
    const int64_t t_ns = 1'000'000'000 + k * 50'000'000LL;
    if (pace) std::this_thread::sleep_until(t0 + std::chrono::nanoseconds(k * 50'000'000LL));
    for (int i = 0; i < imu_per_set; ++i) {
      formats::ImuSample s;
      s.t_ns = t_ns + i * 2'000'000LL;
      s.accel.z() = 9.81;
      w->Push(s, s.t_ns + 5'000'000'000LL);
    }
    formats::FrameSet set = fr.sets[k % fr.sets.size()];
    set.t_ns = t_ns;
    if (!pace) {
      while (w->stats().queue_bytes > 64u << 20) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    w->Push(std::move(set));  // Drops are the writer's to count (sets_dropped).
  }
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

Case RunWriter(const std::string& dir, formats::Compression c, int chunk_mb, double seconds) {
  Case r;
  r.name = fmt::format("RecordWriter {}, {} MB chunks", formats::ToString(c), chunk_mb);
  for (bool pace : {true, false}) {
    recorder::RecordWriterOptions o;
    o.path = dir + fmt::format("/omni_recorder_bench_{}_{}.mcap", getpid(), pace);
    o.min_free_bytes = 0;
    o.log.mcap.compression = c;
    o.log.mcap.compression_level = c == formats::Compression::kZstd ? 1 : 0;
    o.log.mcap.chunk_size_bytes = static_cast<uint64_t>(chunk_mb) << 20;
    o.log.mcap.data_crc = false;  // As omni record writes.
    auto w = recorder::RecordWriter::Start(BenchRig(), o);
    if (!w.ok()) {
      std::fprintf(stderr, "%s\n", w.status().ToString().c_str());
      std::exit(1);
    }
    const double cpu_before = CpuSeconds(kProcess);
    const double mine_before = CpuSeconds(kThisThread);
    const auto t0 = std::chrono::steady_clock::now();
    const auto us0 = OtherThreadsUserSys();
    const double wall = Push(w->get(), seconds, pace);
    const auto us1 = OtherThreadsUserSys();
    if (pace) r.sys_share = (us1.second - us0.second) / wall;
    // The writer's CPU while recording: the process's minus the pushing thread's (copies of the
    // sets, pacing). Closing (summary, fsync of the whole file) is reported apart.
    const double cpu = (CpuSeconds(kProcess) - cpu_before) - (CpuSeconds(kThisThread) - mine_before);
    const double cpu_at_stop = CpuSeconds(kProcess);
    auto st = (*w)->Stop();  // Drains the queue and closes the file.
    const double close_cpu = CpuSeconds(kProcess) - cpu_at_stop;
    const double total_wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!st.ok()) {
      std::fprintf(stderr, "%s\n", st.status().ToString().c_str());
      std::exit(1);
    }
    const double raw = static_cast<double>(st->sets_written * TheFrames().set_bytes);
    if (pace) {
      r.cpu_share = cpu / wall;
      r.close_cpu_s = close_cpu;
      r.file_ratio = std::filesystem::file_size(o.path) / raw;
      r.dropped = st->sets_dropped;
    } else {
      r.flat_mb_s = raw / 1e6 / total_wall;
    }
    std::filesystem::remove(o.path);
  }
  return r;
}

// The same bytes through a buffered fwrite at the same pace: the cost of just storing them.
Case RunFwrite(const std::string& dir, double seconds) {
  Case r;
  r.name = "fwrite baseline";
  const std::string path = dir + fmt::format("/omni_recorder_bench_{}_raw.bin", getpid());
  const Frames& fr = TheFrames();
  for (bool pace : {true, false}) {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    std::setvbuf(f, nullptr, _IOFBF, 1 << 20);
    const auto t0 = std::chrono::steady_clock::now();
    double busy = 0;
    const int sets = static_cast<int>(seconds * 20);
    for (int k = 0; k < sets; ++k) {
      if (pace) std::this_thread::sleep_until(t0 + std::chrono::nanoseconds(k * 50'000'000LL));
      const double b0 = CpuSeconds(kThisThread);
      for (const auto& im : fr.sets[k % fr.sets.size()].images) std::fwrite(im->data.data(), 1, im->data.size(), f);
      busy += CpuSeconds(kThisThread) - b0;
    }
    std::fclose(f);
    const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (pace) {
      r.cpu_share = busy / wall;
      r.file_ratio = 1.0;
    } else {
      r.flat_mb_s = sets * static_cast<double>(fr.set_bytes) / 1e6 / wall;
    }
  }
  std::filesystem::remove(path);
  return r;
}

}  // namespace

int main(int argc, char** argv) {
  recorder::KeepFreedMemory();  // As omni record does.
  const double seconds = argc > 1 ? std::atof(argv[1]) : 5.0;
  const std::string dir = argc > 2 ? argv[2] : "/tmp";
  std::printf("recorder writer at 4 x %dx%d mono8 @ 20 Hz + 500 Hz IMU (%.1f MB/s raw), %.0f s per case, files in %s\n", kWidth, kHeight,
              TheFrames().set_bytes * 20 / 1e6, seconds, dir.c_str());
  std::vector<Case> results;
  results.push_back(RunFwrite(dir, seconds));
  // omni record's default (1 MB chunks: an image a chunk) per compression, then lz4 with 8 MB
  // chunks: buffers past the cache make the kernel's copy into the page cache several times dearer.
  for (formats::Compression c : {formats::Compression::kNone, formats::Compression::kLz4, formats::Compression::kZstd}) {
    results.push_back(RunWriter(dir, c, 1, seconds));
  }
  results.push_back(RunWriter(dir, formats::Compression::kLz4, 8, seconds));
  const Case& base = results.front();
  std::printf("\n| writer | CPU, %% of one core at 20 Hz | of which kernel | vs fwrite | close, CPU s | file / raw | flat out, MB/s | x real time | sets dropped |\n");
  std::printf("|---|---:|---:|---:|---:|---:|---:|---:|---:|\n");
  for (const Case& r : results) {
    const std::string kernel = &r == &base ? std::string("(in the total)") : fmt::format("{:.1f}", 100 * r.sys_share);
    std::printf("| %s | %.1f | %s | %.2fx | %.2f | %.3f | %.0f | %.1f | %llu |\n", r.name.c_str(), 100 * r.cpu_share, kernel.c_str(), base.cpu_share > 0 ? r.cpu_share / base.cpu_share : 0,
                r.close_cpu_s, r.file_ratio, r.flat_mb_s, r.flat_mb_s / (TheFrames().set_bytes * 20 / 1e6), static_cast<unsigned long long>(r.dropped));
  }
  return 0;
}
