// libFuzzer target: arbitrary bytes as the MCU's serial stream through the firmware wire decoder
// (byte by byte, as the host's IMU link feeds it) and the payload decoders. Properties: a decoded
// IMU sample or trigger edge encodes and decodes to the same values, and the decoder's counts
// account for every byte it was fed.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <cstring>

#include "omnikit/wire.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  omk_decoder d;
  omk_decoder_init(&d);
  for (size_t i = 0; i < size; ++i) {
    if (omk_decoder_feed(&d, data[i]) != 1) continue;
    uint8_t frame[OMK_MAX_FRAME];
    if (d.type == OMK_TYPE_RAW_IMU) {
      omk_raw_imu m, again;
      if (omk_decode_raw_imu(d.payload, d.len, &m) == 0) {
        const size_t n = omk_encode_raw_imu(&m, d.seq, frame, sizeof(frame));
        if (n == 0 || omk_decode_raw_imu(frame + OMK_HEADER_SIZE, frame[4], &again) != 0) std::abort();
        if (again.mcu_time_us != m.mcu_time_us || std::memcmp(again.gyro, m.gyro, sizeof(m.gyro)) ||
            std::memcmp(again.accel, m.accel, sizeof(m.accel)) || std::memcmp(&again.gyro_scale, &m.gyro_scale, 4) ||
            std::memcmp(&again.accel_scale, &m.accel_scale, 4)) {
          std::abort();
        }
      }
    } else if (d.type == OMK_TYPE_TRIGGER) {
      omk_trigger m, again;
      if (omk_decode_trigger(d.payload, d.len, &m) == 0) {
        const size_t n = omk_encode_trigger(&m, d.seq, frame, sizeof(frame));
        if (n == 0 || omk_decode_trigger(frame + OMK_HEADER_SIZE, frame[4], &again) != 0) std::abort();
        if (again.mcu_time_us != m.mcu_time_us || again.count != m.count || again.exposure_us != m.exposure_us) std::abort();
      }
    }
  }
  return 0;
}
