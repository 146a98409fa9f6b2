#pragma once
// The recorder's writer: capture threads push frame sets and IMU samples into bounded queues and
// never wait for the disk; one writer thread drains them into the log (chunks close after at most
// flush_interval_s of wall time, and the log's chunk duration: the most a crash can lose). Drop policy: when the frame-set queue holds
// max_queued_bytes, the incoming frame set is dropped and counted (the IMU queue is separate and
// small samples are never dropped before the frame sets are). Files split by size or duration
// (NAME_001.mcap, ...); a disk-space watchdog stops writing cleanly (file closed, valid) before
// the disk is full.
#include <algorithm>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>

#include "omni/core/rig.h"
#include "omni/core/status.h"
#include "omni/formats/compression.h"
#include "omni/formats/log.h"

namespace omni::recorder {

inline constexpr const char* kImuTimeReferenceTopic = "/imu0/time_reference";

// The recording's log: lz4 chunks of about an image (1 MB) closed at least every second, no
// data-section CRC (each chunk has its own; a second pass over the compressed bytes costs ~5% of
// a core).
formats::LogWriterOptions RecordingLogOptions();

// record.yaml's `writer` (in its units: MB, s, and the chunk time for both the chunk duration
// and the wall-time flush).
struct RecordWriterOptions {
  std::string path;                                       // FLIGHT.mcap; splits are FLIGHT_001.mcap, FLIGHT_002.mcap, ...
  uint64_t max_queued_bytes = 512ull << 20;               // Frame-set queue budget (4 x 1280x800 x 20 Hz = 82 MB/s).
  uint64_t split_bytes = 0;                               // Start a new file past this size (0: never).
  double split_s = 0;                                     // or this much log time (0: never).
  uint64_t min_free_bytes = 1ull << 30;                   // Stop before the disk has less free.
  double flush_interval_s = 1.0;                          // The open chunk is written at least this often (wall time).
  double throttle_mb_s = 0;                               // Write at most this many MB (1e6 bytes) a second (0: no limit; tests of a slow disk).
  formats::LogWriterOptions log = RecordingLogOptions();  // Compression, chunking.
  template <typename V>
  void VisitFields(V& v) {
    v.Enum("compression", &log.mcap.compression, formats::kCompressionNames, "chunk compression: lz4, zstd or none");
    double chunk_s = flush_interval_s;
    v.Field("chunk_s", &chunk_s, "a chunk closes after this much log or wall time, s (what a crash can lose)");
    flush_interval_s = chunk_s;
    log.mcap.chunk_duration_ns = static_cast<int64_t>(chunk_s * 1e9);
    MbField(v, "chunk_mb", &log.mcap.chunk_size_bytes,
            "or at this size, MB (1: about an image a chunk; larger chunks cost the kernel more, see scripts/bench_recorder)");
    MbField(v, "max_queue_mb", &max_queued_bytes, "frame-set queue budget, MB; beyond it new sets are dropped and counted");
    MbField(v, "split_mb", &split_bytes, "start a new file past this size, MB (0: never)");
    v.Field("split_s", &split_s, "or this much log time, s (0: never)");
    MbField(v, "min_free_mb", &min_free_bytes, "stop cleanly before the disk has less free, MB");
    v.Field("throttle_mb_s", &throttle_mb_s, "write at most this fast, MB/s (0: no limit; for testing a slow disk)");
  }
  // The file's limits (record.yaml's: a queue of at least 16 MB, chunks of 0-10 s).
  Status Validate() const;

 private:
  template <typename V>
  static void MbField(V& v, const char* key, uint64_t* bytes, const char* doc) {  // MiB in the file, exact both ways.
    int mb = static_cast<int>(*bytes >> 20);
    v.Field(key, &mb, doc);
    *bytes = static_cast<uint64_t>(std::max(mb, 0)) << 20;
    if (mb < 0) *bytes = ~uint64_t{0};  // Refused by Validate.
  }
};

struct RecordWriterStats {
  uint64_t sets_written = 0, sets_dropped = 0, imu_written = 0, imu_dropped = 0;
  uint64_t results_written = 0, results_dropped = 0;  // PushResult's messages.
  uint64_t bytes_written = 0;                         // Image and IMU payload bytes.
  size_t queue_bytes = 0, queue_peak_bytes = 0;
  int files = 0;
  std::vector<std::string> paths;
  std::string stopped;  // Why writing stopped early ("" while it runs or after a clean stop).
};

// Frame buffers are allocated by the capture threads and freed by the writer thread. With glibc's
// defaults each free of a 1-4 MB image can give pages back to the kernel (heap trim, munmap) and
// each new frame fault them in again: ~2/3 of the writer's CPU at the real load. A recording
// process calls this once at start (mallopt: no trimming, no mmap for image-sized blocks) so
// that freed images are reused from the heap. Process-wide: mains call it, libraries do not.
void KeepFreedMemory();

// Bytes free to an unprivileged writer on the file system holding `path` (a file to be written
// there); nothing when it cannot be asked.
std::optional<uint64_t> FreeBytesFor(const std::string& path);

class RecordWriter {
 public:
  static Result<std::unique_ptr<RecordWriter>> Start(const Rig& rig, const RecordWriterOptions& options);
  ~RecordWriter();
  // Never block on the disk; false: dropped (queue full, or the writer stopped).
  bool Push(formats::FrameSet set);
  // device_ns >= 0: the sample's stamp on the flight controller's clock, kept beside it on
  // /imu0/time_reference (sensor_msgs/TimeReference).
  bool Push(const formats::ImuSample& sample, int64_t device_ns = -1);
  // A live pipeline's result (odometry, a point cloud: `write` puts it into the log), queued
  // against the frame sets' budget (`bytes`) and written as it comes; false: dropped (counted).
  using ResultFn = std::function<Status(formats::LogWriter*)>;
  bool PushResult(size_t bytes, ResultFn write);
  // Drains the queues, writes `metadata` into the last file, closes it; returns the final stats
  // (an error when writing failed; what was written before is closed and valid).
  Result<RecordWriterStats> Stop(const std::map<std::string, std::string>& metadata = {});
  // Same, with the metadata made from the final stats (after the queues are drained).
  using MetadataFn = std::function<std::map<std::string, std::string>(const RecordWriterStats&)>;
  Result<RecordWriterStats> Stop(MetadataFn metadata);
  RecordWriterStats stats() const;

 private:
  RecordWriter(const Rig& rig, const RecordWriterOptions& o) : rig_(rig), o_(o) {}
  void Run();  // The writer thread: drains the queues into the file until Stop.
  struct Imu;
  struct PendingResult;
  // IMU and frame sets in time order (so that the log's chunks stay time-ordered), splitting the
  // file where asked, the free-space watchdog every 64 MB.
  Status WriteSensorData(std::deque<formats::FrameSet>* sets, std::deque<Imu>* imu);
  Status WriteImu(const Imu& m);
  Status WriteSet(const formats::FrameSet& set);
  Status WriteResults(std::deque<PendingResult>* results);  // As they came.
  // After a failure: what is queued is counted as dropped, pushes are refused from now on.
  void Fail(const Status& s, size_t sets, size_t imu, size_t results);
  void Throttle(size_t bytes);  // A slow disk (throttle_mb_s): waits until the rate allows `bytes` more.
  void CloseWhenStopped();      // The file closed with the caller's final metadata.
  // Queues `item` against the byte budget (sets and results share it); false: dropped, counted
  // in *dropped.
  template <typename T>
  bool Enqueue(std::deque<T>* queue, T item, size_t bytes, uint64_t* dropped);
  Status Open();
  Status CheckFreeSpace() const;  // The watchdog: an error below min_free_bytes.
  Status CloseFile(const std::map<std::string, std::string>* metadata);
  std::string PathOf(int index) const;
  Rig rig_;
  RecordWriterOptions o_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::deque<formats::FrameSet> sets_;
  struct Imu {
    formats::ImuSample sample;
    int64_t device_ns;
  };
  std::deque<Imu> imu_;
  struct PendingResult {
    size_t bytes;
    ResultFn write;
  };
  std::deque<PendingResult> results_;
  bool stopping_ = false, failed_ = false;
  Status error_;
  RecordWriterStats stats_;
  std::unique_ptr<formats::LogWriter> file_;
  int64_t file_start_ns_ = -1;
  uint64_t file_bytes_ = 0;
  uint64_t bytes_at_space_check_ = 0;  // file_bytes_ at the last free-space check.
  std::chrono::steady_clock::time_point throttle_start_;
  uint64_t throttled_bytes_ = 0;
  MetadataFn final_metadata_;
  std::thread thread_;
};

}  // namespace omni::recorder
