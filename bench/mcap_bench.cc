// MCAP write and read throughput at the real recording load: 4 x 1280x800 mono8 images at 20 Hz
// plus a 500 Hz IMU, as OmniKit writes them (CDR-encoded ROS 2 messages in 1 s chunks), with
// none / lz4 / zstd, in memory and to a file; against a plain memcpy and a plain file write of
// the same bytes measured in the same run. Reports MB/s, the real-time factor, and ratios.
#include <benchmark/benchmark.h>

#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>

#include <zlib.h>

#include "bench_table.h"
#include "omni/formats/io.h"
#include "omni/formats/mcap_reader.h"
#include "omni/formats/mcap_writer.h"
#include "omni/formats/ros2_messages.h"

namespace {

using namespace omni::formats;

constexpr int kWidth = 1280, kHeight = 800, kCameras = 4;
constexpr double kSeconds = 2.0;  // Of recorded data per iteration.
constexpr int kFrameSets = static_cast<int>(kSeconds * 20);
constexpr int kImu = static_cast<int>(kSeconds * 500);

std::vector<uint8_t> MakeImage(int cam, int frame) { return omni::bench::CameraLikeImage(kWidth, kHeight, cam, frame); }

struct Load {
  std::vector<std::string> image_msgs;  // CDR, per frame set and camera.
  std::vector<std::string> imu_msgs;
  uint64_t bytes = 0;  // Message payload bytes per iteration.
};

const Load& TheLoad() {
  static const Load load = [] {
    Load l;
    // 8 distinct frames per camera, reused: the payload stays realistic without 600 MB of setup.
    for (int f = 0; f < 8; ++f) {
      for (int c = 0; c < kCameras; ++c) {
        ros2::Image img;
        img.header.frame_id = "cam" + std::to_string(c);
        img.width = kWidth;
        img.height = kHeight;
        img.encoding = "mono8";
        img.step = kWidth;
        img.data = MakeImage(c, f);
        l.image_msgs.push_back(ros2::Encode(img));
      }
    }
    ros2::Imu imu;
    imu.header.frame_id = "imu";
    imu.linear_acceleration.z = 9.81;
    l.imu_msgs.push_back(ros2::Encode(imu));
    for (int f = 0; f < kFrameSets; ++f) {
      for (int c = 0; c < kCameras; ++c) l.bytes += l.image_msgs[(f % 8) * kCameras + c].size();
    }
    l.bytes += static_cast<uint64_t>(kImu) * l.imu_msgs[0].size();
    return l;
  }();
  return load;
}

omni::Status WriteRecording(ByteSink* sink, Compression compression) {
  const Load& load = TheLoad();
  McapWriterOptions o;
  o.compression = compression;
  o.flush_chunks = false;
  McapWriter w(sink, o);
  OMNI_RETURN_IF_ERROR(w.Open());
  OMNI_ASSIGN_OR_RETURN(const uint16_t image_schema, w.AddSchema("sensor_msgs/msg/Image", "ros2msg", ros2::TypeOf<ros2::Image>().schema));
  OMNI_ASSIGN_OR_RETURN(const uint16_t imu_schema, w.AddSchema("sensor_msgs/msg/Imu", "ros2msg", ros2::TypeOf<ros2::Imu>().schema));
  uint16_t cams[kCameras];
  for (int c = 0; c < kCameras; ++c) {
    OMNI_ASSIGN_OR_RETURN(cams[c], w.AddChannel("/cam" + std::to_string(c) + "/image_raw", "cdr", image_schema));
  }
  OMNI_ASSIGN_OR_RETURN(const uint16_t imu, w.AddChannel("/imu0", "cdr", imu_schema));
  uint32_t seq = 0;
  for (int i = 0; i < kImu; ++i) {
    const uint64_t t = 1'000'000'000ull + 2'000'000ull * i;
    OMNI_RETURN_IF_ERROR(w.WriteMessage(imu, seq++, t, t, load.imu_msgs[0]));
    if (i % 25 == 0) {
      const int f = i / 25;
      for (int c = 0; c < kCameras; ++c) {
        OMNI_RETURN_IF_ERROR(w.WriteMessage(cams[c], seq++, t, t, load.image_msgs[(f % 8) * kCameras + c]));
      }
    }
  }
  return w.Close();
}

void SetCounters(benchmark::State& state) {
  const double bytes = static_cast<double>(TheLoad().bytes) * state.iterations();
  state.SetBytesProcessed(static_cast<int64_t>(bytes));
  state.counters["x_realtime"] = benchmark::Counter(kSeconds * state.iterations(), benchmark::Counter::kIsRate);
}

void BM_MemcpyBaseline(benchmark::State& state) {
  const Load& load = TheLoad();
  std::string dst(load.bytes, '\0');
  for (auto _ : state) {
    size_t pos = 0;
    for (int f = 0; f < kFrameSets; ++f) {
      for (int c = 0; c < kCameras; ++c) {
        const std::string& m = load.image_msgs[(f % 8) * kCameras + c];
        std::memcpy(dst.data() + pos, m.data(), m.size());
        pos += m.size();
      }
    }
    for (int i = 0; i < kImu; ++i) {
      std::memcpy(dst.data() + pos, load.imu_msgs[0].data(), load.imu_msgs[0].size());
      pos += load.imu_msgs[0].size();
    }
    benchmark::DoNotOptimize(dst.data());
  }
  SetCounters(state);
  state.SetLabel("memory");
}

// The CRC every chunk carries, over the same bytes: OmniKit's (carry-less multiplication on
// x86-64) and zlib's crc32, which it used before.
template <bool kZlib>
void BM_Crc32(benchmark::State& state) {
  const Load& load = TheLoad();
  uint32_t crc = 0;
  for (auto _ : state) {
    for (int f = 0; f < kFrameSets; ++f) {
      for (int c = 0; c < kCameras; ++c) {
        const std::string& m = load.image_msgs[(f % 8) * kCameras + c];
        crc = kZlib ? static_cast<uint32_t>(::crc32(crc, reinterpret_cast<const Bytef*>(m.data()), static_cast<uInt>(m.size())))
                    : Crc32Update(crc, m.data(), m.size());
      }
    }
    for (int i = 0; i < kImu; ++i) {
      const std::string& m = load.imu_msgs[0];
      crc = kZlib ? static_cast<uint32_t>(::crc32(crc, reinterpret_cast<const Bytef*>(m.data()), static_cast<uInt>(m.size())))
                  : Crc32Update(crc, m.data(), m.size());
    }
    benchmark::DoNotOptimize(crc);
  }
  SetCounters(state);
  state.SetLabel(kZlib ? "zlib crc32" : "omni Crc32");
}

std::string TempPath() { return "/tmp/omni_mcap_bench_" + std::to_string(::getpid()) + ".bin"; }

void BM_FileWriteBaseline(benchmark::State& state) {
  const Load& load = TheLoad();
  const std::string path = TempPath();
  for (auto _ : state) {
    std::FILE* f = std::fopen(path.c_str(), "wb");
    std::setvbuf(f, nullptr, _IOFBF, 1 << 20);
    for (int k = 0; k < kFrameSets; ++k) {
      for (int c = 0; c < kCameras; ++c) {
        const std::string& m = load.image_msgs[(k % 8) * kCameras + c];
        std::fwrite(m.data(), 1, m.size(), f);
      }
    }
    for (int i = 0; i < kImu; ++i) std::fwrite(load.imu_msgs[0].data(), 1, load.imu_msgs[0].size(), f);
    std::fclose(f);
  }
  std::remove(path.c_str());
  SetCounters(state);
  state.SetLabel("file");
}

void BM_WriteMemory(benchmark::State& state) {
  const auto c = static_cast<Compression>(state.range(0));
  uint64_t out = 0;
  BufferSink sink;  // Reused, like the memcpy baseline's buffer: page faults are not the writer's cost.
  sink.buffer().reserve(TheLoad().bytes + (1 << 20));
  for (auto _ : state) {
    sink.buffer().clear();
    if (!WriteRecording(&sink, c).ok()) state.SkipWithError("write failed");
    out = sink.buffer().size();
  }
  SetCounters(state);
  state.counters["ratio"] = static_cast<double>(TheLoad().bytes) / out;
  state.SetLabel(std::string(ToString(c)) + " memory");
}

void BM_WriteFile(benchmark::State& state) {
  const auto c = static_cast<Compression>(state.range(0));
  const std::string path = TempPath();
  for (auto _ : state) {
    auto sink = FileSink::Open(path);
    if (!sink.ok() || !WriteRecording(sink->get(), c).ok()) state.SkipWithError("write failed");
  }
  std::remove(path.c_str());
  SetCounters(state);
  state.SetLabel(std::string(ToString(c)) + " file");
}

// Reads every message of a log through the indexed reader; false on failure.
bool ReadAll(const ByteSource& src) {
  auto reader = McapIndexedReader::Open(&src);
  uint64_t n = 0;
  const bool ok = reader.ok() && (*reader)
                                     ->ReadMessages({},
                                                    [&](const mcap::Channel&, const mcap::Message& m) {
                                                      n += m.data.size();
                                                      return omni::Status::Ok();
                                                    })
                                     .ok();
  benchmark::DoNotOptimize(n);
  return ok;
}

void BM_ReadMemory(benchmark::State& state) {
  const auto c = static_cast<Compression>(state.range(0));
  BufferSink sink;
  if (!WriteRecording(&sink, c).ok()) state.SkipWithError("write failed");
  BufferSource src(sink.buffer());
  for (auto _ : state) {
    if (!ReadAll(src)) state.SkipWithError("read failed");
  }
  SetCounters(state);
  state.SetLabel(std::string(ToString(c)) + " memory");
}

void BM_ReadFile(benchmark::State& state) {
  const auto c = static_cast<Compression>(state.range(0));
  const std::string path = TempPath();
  {
    auto sink = FileSink::Open(path);
    if (!sink.ok() || !WriteRecording(sink->get(), c).ok()) state.SkipWithError("write failed");
  }
  for (auto _ : state) {
    auto src = FileSource::Open(path);
    if (!src.ok() || !ReadAll(**src)) state.SkipWithError("read failed");
  }
  std::remove(path.c_str());
  SetCounters(state);
  state.SetLabel(std::string(ToString(c)) + " file");
}

constexpr int kNone = static_cast<int>(Compression::kNone), kLz4 = static_cast<int>(Compression::kLz4), kZstd = static_cast<int>(Compression::kZstd);
BENCHMARK(BM_MemcpyBaseline)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_FileWriteBaseline)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Crc32<false>)->Name("BM_Crc32")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_Crc32<true>)->Name("BM_Crc32Zlib")->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_WriteMemory)->Arg(kNone)->Arg(kLz4)->Arg(kZstd)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_WriteFile)->Arg(kNone)->Arg(kLz4)->Arg(kZstd)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ReadMemory)->Arg(kNone)->Arg(kLz4)->Arg(kZstd)->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_ReadFile)->Arg(kNone)->Arg(kLz4)->Arg(kZstd)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

int main(int argc, char** argv) {
  const auto runs = omni::bench::RunAndCollect(&argc, argv);
  double memcpy_s = 0, file_s = 0;
  for (const auto& r : runs) {
    if (r.run_name.function_name == "BM_MemcpyBaseline") memcpy_s = r.GetAdjustedRealTime();
    if (r.run_name.function_name == "BM_FileWriteBaseline") file_s = r.GetAdjustedRealTime();
  }
  const double mb = TheLoad().bytes / 1e6;
  std::printf("\nLoad: %d s of 4 x %dx%d mono8 at 20 Hz + 500 Hz IMU = %.1f MB of messages per iteration\n\n", static_cast<int>(kSeconds), kWidth, kHeight, mb);
  std::printf("| operation | target | MB/s | x real time | time vs memcpy | time vs plain file write | compression ratio |\n");
  std::printf("|---|---|---:|---:|---:|---:|---:|\n");
  for (const auto& r : runs) {
    const double ms = r.GetAdjustedRealTime();
    const auto ratio = r.counters.find("ratio");
    std::printf("| %s | %s | %.0f | %.1f | %.2fx | %.2fx | %s |\n", r.run_name.function_name.substr(3).c_str(), r.report_label.c_str(), mb / (ms * 1e-3),
                kSeconds / (ms * 1e-3), memcpy_s > 0 ? ms / memcpy_s : 0.0, file_s > 0 ? ms / file_s : 0.0,
                ratio != r.counters.end() ? std::to_string(ratio->second.value).substr(0, 4).c_str() : "-");
  }
  return 0;
}
