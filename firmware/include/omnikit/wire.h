/* OmniKit's firmware wire protocol: what the trigger MCU sends the onboard computer over a serial
 * line (raw IMU samples and trigger pulses, stamped by the MCU's microsecond clock), and the MCU's
 * trigger scheduler. Portable C99, no allocation, no libc beyond <stdint.h>/<stddef.h>/<string.h>:
 * the same file builds for the MCU and for the host (encoder and decoder, unit-tested there).
 *
 * Frame (little endian):
 *   0xA5 0x5A | type u8 | seq u8 | len u8 | payload[len] | crc u16
 * crc: CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) over type, seq, len and the payload.
 * seq counts frames per type (mod 256), so the host sees every lost frame.
 */
#ifndef OMNIKIT_WIRE_H_
#define OMNIKIT_WIRE_H_

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define OMK_SYNC0 0xA5u
#define OMK_SYNC1 0x5Au
#define OMK_HEADER_SIZE 5u /* sync (2), type, seq, len */
#define OMK_CRC_SIZE 2u
#define OMK_MAX_PAYLOAD 64u
#define OMK_MAX_FRAME (OMK_HEADER_SIZE + OMK_MAX_PAYLOAD + OMK_CRC_SIZE)

enum omk_type {
  OMK_TYPE_RAW_IMU = 0x01, /* struct omk_raw_imu */
  OMK_TYPE_TRIGGER = 0x02, /* struct omk_trigger */
};

/* Raw IMU sample, as the sensor gives it (the scales say what one count is). 28 bytes. */
struct omk_raw_imu {
  uint64_t mcu_time_us;  /* Sample time on the MCU clock. */
  int16_t gyro[3];       /* Counts; gyro_scale rad/s per count. */
  int16_t accel[3];      /* Counts; accel_scale m/s^2 per count. */
  float gyro_scale;
  float accel_scale;
};
#define OMK_RAW_IMU_SIZE 28u

/* A trigger pulse's rising edge. 16 bytes. */
struct omk_trigger {
  uint64_t mcu_time_us;  /* Rising edge on the MCU clock. */
  uint32_t count;        /* Pulses since start (gaps: missed pulses). */
  uint32_t exposure_us;  /* Commanded exposure (0: unknown). */
};
#define OMK_TRIGGER_SIZE 16u

uint16_t omk_crc16(const uint8_t* data, size_t len, uint16_t crc);

/* Encodes one frame into out (capacity cap); returns its size, 0 when it does not fit or len is
 * over OMK_MAX_PAYLOAD. */
size_t omk_encode_frame(uint8_t type, uint8_t seq, const uint8_t* payload, uint8_t len, uint8_t* out, size_t cap);
size_t omk_encode_raw_imu(const struct omk_raw_imu* m, uint8_t seq, uint8_t* out, size_t cap);
size_t omk_encode_trigger(const struct omk_trigger* m, uint8_t seq, uint8_t* out, size_t cap);
/* Payload decoders: 0 on success, -1 on a wrong length. */
int omk_decode_raw_imu(const uint8_t* payload, uint8_t len, struct omk_raw_imu* m);
int omk_decode_trigger(const uint8_t* payload, uint8_t len, struct omk_trigger* m);

/* Streaming decoder: feed bytes one by one; garbage, truncated frames and bad CRCs are skipped
 * (and counted), the decoder resynchronizes on the next sync pair. */
struct omk_decoder {
  uint8_t buf[OMK_MAX_FRAME];
  size_t n;            /* Bytes of the current frame so far. */
  uint32_t frames;     /* Good frames. */
  uint32_t crc_errors; /* Frames dropped for their CRC. */
  uint32_t bad_length; /* Headers with a length over OMK_MAX_PAYLOAD. */
  uint32_t skipped;    /* Bytes skipped while looking for a sync pair. */
  /* The last complete frame (valid after omk_decoder_feed returned 1, until the next call). */
  uint8_t type, seq, len;
  uint8_t frame[OMK_MAX_PAYLOAD];
  const uint8_t* payload; /* = frame */
};
void omk_decoder_init(struct omk_decoder* d);
/* Returns 1 when `byte` completed a good frame (type, seq, len, payload set), else 0. At most
 * one frame per call; bytes left over from a resynchronization are kept for the next calls. */
int omk_decoder_feed(struct omk_decoder* d, uint8_t byte);
/* The next frame already in the buffer, without a new byte (after a 1, call it until it returns
 * 0: a resynchronization can leave whole frames behind). */
int omk_decoder_next(struct omk_decoder* d);

/* Frame-loss accounting per type from the sequence numbers. */
struct omk_seq_tracker {
  int started;
  uint8_t last;
  uint32_t lost;
};
/* Records seq; returns how many frames were lost just before it. */
uint32_t omk_seq_update(struct omk_seq_tracker* t, uint8_t seq);

/* The MCU's trigger scheduler: pulses at start + k * period (no accumulated drift), each
 * width_us high. Polled from the MCU's main loop or a timer interrupt with the current time. */
struct omk_trigger_scheduler {
  uint64_t start_us, period_us, width_us;
  uint32_t next_k;   /* Index of the next pulse to start. */
  int high;          /* Output level. */
  uint64_t edge_us;  /* When the current pulse went high. */
  uint32_t missed;   /* Pulses skipped because the loop came too late. */
  uint64_t max_late_us; /* A pulse later than this after its grid point is skipped (init: the
                         * period). Set period / 4 where a late pulse would crowd the next one. */
};
/* width_us must be < period_us; returns -1 otherwise. */
int omk_trigger_init(struct omk_trigger_scheduler* s, uint64_t start_us, uint64_t period_us, uint64_t width_us);
/* Updates the output for time now_us. Returns 1 when a rising edge happened in this call (then
 * *edge is its message: now_us, when the output went high, and the pulse's index on the grid),
 * else 0. A loop late by at most max_late_us fires late; by more, the passed pulses are skipped. */
int omk_trigger_poll(struct omk_trigger_scheduler* s, uint64_t now_us, struct omk_trigger* edge);

#ifdef __cplusplus
}
#endif

#endif /* OMNIKIT_WIRE_H_ */
