// ResultsWriter: the results log (--out-log) and the recording's results.
#include "stages.h"

#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include <fmt/format.h>

#include "omni/core/file_util.h"
#include "omni/formats/feature_tracks.h"
#include "omni/formats/pointcloud_io.h"
#include "omni/recorder/mavlink.h"
#include "omni/recorder/sources.h"
#include "omni/viewer/rig_stream.h"

namespace omni::live::internal {

using recorder::HostNowNs;

// --- ResultsWriter ---

Result<std::unique_ptr<ResultsWriter>> ResultsWriter::Create(const std::string& out_log, const std::string& record_out, const Rig& rig,
                                                             viewer::RigStream* view) {
  auto r = std::make_unique<ResultsWriter>();
  r->enabled_ = !out_log.empty() || !record_out.empty() || view != nullptr;
  r->view_ = view;
  if (!out_log.empty()) {
    OMNI_ASSIGN_OR_RETURN(r->log_, formats::LogWriter::Create(out_log, rig));
  }
  return r;
}

Status ResultsWriter::Write(size_t bytes, const recorder::RecordWriter::ResultFn& write) {
  if (recorder::RecordWriter* r = recording_.load()) r->PushResult(bytes, write);
  if (!log_ && !view_) return Status::Ok();
  std::lock_guard<std::mutex> l(mu_);
  if (view_) (void)write(view_->results());  // A view never stops the flight (it counts its own drops).
  return log_ ? write(log_.get()) : Status::Ok();
}

Status ResultsWriter::Close(const std::map<std::string, std::string>& metadata) {
  if (view_) {
    std::lock_guard<std::mutex> l(mu_);
    (void)view_->results()->Close();  // The whole paths, last.
  }
  if (!log_) return Status::Ok();
  OMNI_RETURN_IF_ERROR(log_->WriteMetadata("omni_live", metadata));
  return log_->Close();
}

}  // namespace omni::live::internal
