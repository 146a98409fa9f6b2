#include "omni/recorder/record_writer.h"

#include <malloc.h>
#include <sys/statvfs.h>

#include <filesystem>

#include <fmt/format.h>

namespace omni::recorder {

void KeepFreedMemory() {
  mallopt(M_MMAP_THRESHOLD, 64 << 20);  // Images (up to 64 MB) come from the heap...
  mallopt(M_TRIM_THRESHOLD, 1 << 30);   // ...which keeps what is freed for the next frames.
}

namespace {

size_t BytesOf(const formats::FrameSet& s) {
  size_t n = 0;
  for (const auto& im : s.images) n += im ? im->data.size() : 0;
  return n;
}

}  // namespace

formats::LogWriterOptions RecordingLogOptions() {
  formats::LogWriterOptions o;
  o.mcap.compression = formats::Compression::kLz4;
  o.mcap.compression_level = 0;
  o.mcap.chunk_size_bytes = 1u << 20;
  o.mcap.chunk_duration_ns = 1'000'000'000;
  o.mcap.data_crc = false;
  return o;
}

Status RecordWriterOptions::Validate() const {
  const double chunk_s = log.mcap.chunk_duration_ns * 1e-9;
  if (!(chunk_s > 0) || chunk_s > 10) return InvalidArgumentError(fmt::format("writer.chunk_s: {} (0 to 10 s)", chunk_s));
  constexpr uint64_t kNegative = ~uint64_t{0};  // A negative MB count in the file (VisitFields).
  const bool negative = log.mcap.chunk_size_bytes == kNegative || max_queued_bytes == kNegative || split_bytes == kNegative || min_free_bytes == kNegative;
  if (negative || log.mcap.chunk_size_bytes < (1u << 20) || max_queued_bytes < (16u << 20) || !(split_s >= 0)) {
    return InvalidArgumentError("writer: chunk_mb >= 1, max_queue_mb >= 16, split_mb / split_s / min_free_mb >= 0");
  }
  if (!(throttle_mb_s >= 0)) return InvalidArgumentError("writer.throttle_mb_s must be >= 0");
  return Status::Ok();
}

Result<std::unique_ptr<RecordWriter>> RecordWriter::Start(const Rig& rig, const RecordWriterOptions& o) {
  if (o.path.empty()) return InvalidArgumentError("record: no output path");
  if (o.split_s < 0) return InvalidArgumentError("record: split duration must be >= 0");
  std::unique_ptr<RecordWriter> w(new RecordWriter(rig, o));
  OMNI_RETURN_IF_ERROR(w->Open());
  w->thread_ = std::thread([p = w.get()] { p->Run(); });
  return w;
}

RecordWriter::~RecordWriter() {
  if (thread_.joinable()) (void)Stop();
}

std::string RecordWriter::PathOf(int index) const {
  if (index == 0) return o_.path;
  const std::filesystem::path p(o_.path);
  return (p.parent_path() / fmt::format("{}_{:03d}{}", p.stem().string(), index, p.extension().string())).string();
}

std::optional<uint64_t> FreeBytesFor(const std::string& path) {
  const std::filesystem::path dir = std::filesystem::absolute(path).parent_path();
  struct statvfs vfs {};
  if (statvfs(dir.c_str(), &vfs) != 0) return std::nullopt;
  return static_cast<uint64_t>(vfs.f_bavail) * vfs.f_frsize;
}

Status RecordWriter::CheckFreeSpace() const {
  const std::optional<uint64_t> free_bytes = FreeBytesFor(o_.path);
  if (!free_bytes || *free_bytes >= o_.min_free_bytes) return Status::Ok();  // Unknown: the writes will tell.
  return FailedPreconditionError(fmt::format("{}: {:.1f} GB free, below the {:.1f} GB limit", std::filesystem::absolute(o_.path).parent_path().string(),
                                             *free_bytes / 1e9, o_.min_free_bytes / 1e9));
}

Status RecordWriter::Open() {
  OMNI_RETURN_IF_ERROR(CheckFreeSpace());  // Before a file is started too.
  const std::string path = PathOf(stats_.files);
  OMNI_ASSIGN_OR_RETURN(file_, formats::LogWriter::Create(path, rig_, o_.log));
  stats_.paths.push_back(path);
  ++stats_.files;
  file_start_ns_ = -1;
  file_bytes_ = 0;
  bytes_at_space_check_ = 0;
  return Status::Ok();
}

Status RecordWriter::CloseFile(const std::map<std::string, std::string>* metadata) {
  if (!file_) return Status::Ok();
  Status s = Status::Ok();
  if (metadata && !metadata->empty()) {
    s = file_->WriteMetadata("omni_record", *metadata);
  }
  Status c = file_->Close();
  file_.reset();
  return s.ok() ? c : s;
}

template <typename T>
bool RecordWriter::Enqueue(std::deque<T>* queue, T item, size_t bytes, uint64_t* dropped) {
  {
    std::lock_guard<std::mutex> l(mu_);
    if (stopping_ || failed_ || stats_.queue_bytes + bytes > o_.max_queued_bytes) {
      ++*dropped;
      return false;
    }
    stats_.queue_bytes += bytes;
    stats_.queue_peak_bytes = std::max(stats_.queue_peak_bytes, stats_.queue_bytes);
    queue->push_back(std::move(item));
  }
  cv_.notify_one();
  return true;
}

bool RecordWriter::Push(formats::FrameSet set) {
  const size_t bytes = BytesOf(set);
  return Enqueue(&sets_, std::move(set), bytes, &stats_.sets_dropped);
}

bool RecordWriter::Push(const formats::ImuSample& sample, int64_t device_ns) {
  {
    std::lock_guard<std::mutex> l(mu_);
    if (stopping_ || failed_ || imu_.size() >= 100000) {  // 200 s at 500 Hz: only a dead writer.
      ++stats_.imu_dropped;
      return false;
    }
    imu_.push_back({sample, device_ns});
  }
  cv_.notify_one();
  return true;
}

bool RecordWriter::PushResult(size_t bytes, ResultFn write) {
  return Enqueue(&results_, PendingResult{bytes, std::move(write)}, bytes, &stats_.results_dropped);
}

void RecordWriter::Run() {
  const auto flush_period = std::chrono::duration<double>(o_.flush_interval_s);
  auto last_flush = std::chrono::steady_clock::now();
  throttle_start_ = std::chrono::steady_clock::now();
  while (true) {
    std::deque<formats::FrameSet> sets;
    std::deque<Imu> imu;
    std::deque<PendingResult> results;
    {
      std::unique_lock<std::mutex> l(mu_);
      cv_.wait_for(l, flush_period, [&] { return stopping_ || !sets_.empty() || !imu_.empty() || !results_.empty(); });
      if (sets_.empty() && imu_.empty() && results_.empty() && stopping_) break;
      sets.swap(sets_);
      imu.swap(imu_);
      results.swap(results_);
    }
    Status s = Status::Ok();
    // The open chunk goes out at least every flush interval of wall time, whatever the log time
    // does (a stalled stream must not keep data in memory): the most a crash can lose.
    if (file_ && std::chrono::steady_clock::now() - last_flush >= flush_period) {
      s = file_->mcap().FlushChunk();
      last_flush = std::chrono::steady_clock::now();
    }
    if (s.ok()) s = WriteSensorData(&sets, &imu);
    // Results after (their stamps lag the sensor data's by the pipeline's latency).
    if (s.ok()) s = WriteResults(&results);
    if (!s.ok()) {
      Fail(s, sets.size(), imu.size(), results.size());
      break;
    }
  }
  CloseWhenStopped();
}

void RecordWriter::Throttle(size_t bytes) {
  if (o_.throttle_mb_s <= 0) return;
  throttled_bytes_ += bytes;
  std::this_thread::sleep_until(throttle_start_ + std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                                                      std::chrono::duration<double>(throttled_bytes_ / (o_.throttle_mb_s * 1e6))));
}

Status RecordWriter::WriteSensorData(std::deque<formats::FrameSet>* sets, std::deque<Imu>* imu) {
  Status s = Status::Ok();
  while (s.ok() && (!sets->empty() || !imu->empty())) {
    const bool take_imu = !imu->empty() && (sets->empty() || imu->front().sample.t_ns <= sets->front().t_ns);
    const int64_t t = take_imu ? imu->front().sample.t_ns : sets->front().t_ns;
    if (file_start_ns_ < 0) file_start_ns_ = t;
    const bool split = (o_.split_bytes > 0 && file_bytes_ >= o_.split_bytes) || (o_.split_s > 0 && (t - file_start_ns_) * 1e-9 >= o_.split_s);
    if (split) {
      OMNI_RETURN_IF_ERROR(CloseFile(nullptr));
      OMNI_RETURN_IF_ERROR(Open());
      file_start_ns_ = t;
    }
    if (take_imu) {
      s = WriteImu(imu->front());
      imu->pop_front();
    } else {
      s = WriteSet(sets->front());
      sets->pop_front();
    }
    if (s.ok() && file_bytes_ - bytes_at_space_check_ >= (64u << 20)) {
      bytes_at_space_check_ = file_bytes_;
      s = CheckFreeSpace();
      if (!s.ok()) s = FailedPreconditionError(s.message() + ": recording stopped");
    }
  }
  return s;
}

Status RecordWriter::WriteImu(const Imu& m) {
  Status s = file_->WriteImu(m.sample);
  if (s.ok() && m.device_ns >= 0) s = file_->WriteTimeReference(kImuTimeReferenceTopic, m.sample.t_ns, m.device_ns, "flight_controller");
  if (s.ok()) {
    std::lock_guard<std::mutex> l(mu_);
    ++stats_.imu_written;
    stats_.bytes_written += 48;
  }
  file_bytes_ += 48;
  return s;
}

Status RecordWriter::WriteSet(const formats::FrameSet& set) {
  const size_t bytes = BytesOf(set);
  Status s = file_->WriteFrameSet(set);
  {
    std::lock_guard<std::mutex> l(mu_);
    stats_.queue_bytes -= bytes;
    if (s.ok()) ++stats_.sets_written, stats_.bytes_written += bytes;
  }
  file_bytes_ += bytes;
  Throttle(bytes);
  return s;
}

Status RecordWriter::WriteResults(std::deque<PendingResult>* results) {
  Status s = Status::Ok();
  while (s.ok() && !results->empty()) {
    s = results->front().write(file_.get());
    std::lock_guard<std::mutex> l(mu_);
    stats_.queue_bytes -= results->front().bytes;
    if (s.ok()) ++stats_.results_written, stats_.bytes_written += results->front().bytes;
    file_bytes_ += results->front().bytes;
    results->pop_front();
  }
  return s;
}

// Stop cleanly: what was written stays in a closed, valid file; the rest is counted.
void RecordWriter::Fail(const Status& s, size_t sets, size_t imu, size_t results) {
  std::lock_guard<std::mutex> l(mu_);
  failed_ = true;
  error_ = s;
  stats_.stopped = s.message();
  stats_.sets_dropped += sets + sets_.size();
  stats_.imu_dropped += imu + imu_.size();
  stats_.results_dropped += results + results_.size();
  stats_.queue_bytes = 0;
  sets_.clear();
  imu_.clear();
  results_.clear();
}

// After a failure the file is closed when Stop comes (with the caller's summary); pushes are
// refused and counted meanwhile.
void RecordWriter::CloseWhenStopped() {
  MetadataFn make;
  RecordWriterStats now;
  {
    std::unique_lock<std::mutex> l(mu_);
    cv_.wait(l, [&] { return stopping_; });
    make = final_metadata_;
    now = stats_;
  }
  const std::map<std::string, std::string> md = make ? make(now) : std::map<std::string, std::string>{};
  Status c = CloseFile(&md);
  std::lock_guard<std::mutex> l(mu_);
  if (!c.ok() && error_.ok()) error_ = c, failed_ = true;
}

Result<RecordWriterStats> RecordWriter::Stop(const std::map<std::string, std::string>& metadata) {
  return Stop(MetadataFn([metadata](const RecordWriterStats&) { return metadata; }));
}

Result<RecordWriterStats> RecordWriter::Stop(MetadataFn metadata) {
  {
    std::lock_guard<std::mutex> l(mu_);
    stopping_ = true;
    final_metadata_ = metadata;
  }
  cv_.notify_one();
  if (thread_.joinable()) thread_.join();
  std::lock_guard<std::mutex> l(mu_);
  if (!error_.ok()) return error_;
  return stats_;
}

RecordWriterStats RecordWriter::stats() const {
  std::lock_guard<std::mutex> l(mu_);
  return stats_;
}

}  // namespace omni::recorder
