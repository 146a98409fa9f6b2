// libFuzzer target: the calibration module's readers. Byte 0 picks one: 0, a calibration target
// file (Kalibr target YAML or Basalt aprilgrid JSON: CalibrationTarget::Load, what omni calib and
// omni sim --target read); 1, a detections cache (RecordingDetections::Load, what omni calib run
// reads back). Properties: a loaded target validates, and written back as Kalibr YAML loads again
// to the same target; loaded detections written back load again with the same shape and corners.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "omni/calibration/detections.h"
#include "omni/calibration/target.h"
#include "omni/core/file_util.h"

using namespace omni;
using namespace omni::calibration;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = [] {
    char t[] = "/tmp/omni_fuzz_target.XXXXXX";
    return std::string(mkdtemp(t));
  }();
  if (size < 1) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  const std::string path = dir + "/in", back = dir + "/back";
  if (!WriteFileAtomically(path, text).ok()) return 0;
  if (data[0] % 2 == 0) {
    Result<CalibrationTarget> t = CalibrationTarget::Load(path);
    if (!t.ok()) return 0;
    if (!t->Validate().ok()) std::abort();
    if (!t->SaveKalibr(back).ok()) std::abort();
    Result<CalibrationTarget> again = CalibrationTarget::Load(back);
    if (!again.ok() || again->Summary() != t->Summary() || again->NumPoints() != t->NumPoints()) std::abort();
    return 0;
  }
  Result<RecordingDetections> d = RecordingDetections::Load(path);
  if (!d.ok()) return 0;
  if (!d->Save(back).ok()) std::abort();
  Result<RecordingDetections> again = RecordingDetections::Load(back);
  if (!again.ok() || again->views.size() != d->views.size() || again->t_ns != d->t_ns) std::abort();
  for (size_t e = 0; e < d->views.size(); ++e) {
    for (size_t f = 0; f < d->views[e].size(); ++f) {
      if (again->views[e][f].ids != d->views[e][f].ids) std::abort();
    }
  }
  return 0;
}
