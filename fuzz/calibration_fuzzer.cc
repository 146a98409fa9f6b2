// libFuzzer target: arbitrary bytes as a calibration file through LoadCalibration, the reader
// `omni calib show`, `omni vio --camchain` and `omni sim --rig` use (content detection: Kalibr
// camchain and IMU YAML, Basalt JSON, camodocal, EuRoC sensor.yaml, VINS-Fusion, imu_utils).
// Property: a rig with cameras, written back as a Kalibr camchain, parses again to the same cameras.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "omni/core/file_util.h"
#include "omni/core/rig.h"

using namespace omni;

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string dir = [] {
    char t[] = "/tmp/omni_fuzz_calib.XXXXXX";
    return std::string(mkdtemp(t));
  }();
  const std::string text(reinterpret_cast<const char*>(data), size);
  (void)ParseKalibrImu(text, "fuzz.yaml");
  const std::string path = dir + "/c.yaml";
  if (!WriteFileAtomically(path, text).ok()) return 0;
  Result<Rig> rig = LoadCalibration(path);
  if (!rig.ok() || rig->cameras.empty()) return 0;
  (void)rig->ExtrinsicsConsistency();
  Result<Rig> back = ParseKalibrCamchain(ToKalibrCamchainYaml(*rig), "back.yaml");
  if (!back.ok() || back->cameras.size() != rig->cameras.size()) std::abort();
  for (size_t i = 0; i < rig->cameras.size(); ++i) {
    if (back->cameras[i].model->width() != rig->cameras[i].model->width()) std::abort();
    if (back->cameras[i].model->height() != rig->cameras[i].model->height()) std::abort();
  }
  return 0;
}
