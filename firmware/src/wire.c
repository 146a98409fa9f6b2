#include "omnikit/wire.h"

#include <string.h>

uint16_t omk_crc16(const uint8_t* data, size_t len, uint16_t crc) {
  for (size_t i = 0; i < len; ++i) {
    crc ^= (uint16_t)((uint16_t)data[i] << 8);
    for (int b = 0; b < 8; ++b) crc = (crc & 0x8000u) ? (uint16_t)((crc << 1) ^ 0x1021u) : (uint16_t)(crc << 1);
  }
  return crc;
}

static void put_u16(uint8_t* p, uint16_t v) {
  p[0] = (uint8_t)v;
  p[1] = (uint8_t)(v >> 8);
}
static void put_u32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = (uint8_t)(v >> (8 * i));
}
static void put_u64(uint8_t* p, uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = (uint8_t)(v >> (8 * i));
}
static uint16_t get_u16(const uint8_t* p) { return (uint16_t)(p[0] | (p[1] << 8)); }
static uint32_t get_u32(const uint8_t* p) {
  uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
static uint64_t get_u64(const uint8_t* p) {
  uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}
static void put_f32(uint8_t* p, float f) {
  uint32_t u;
  memcpy(&u, &f, 4);
  put_u32(p, u);
}
static float get_f32(const uint8_t* p) {
  const uint32_t u = get_u32(p);
  float f;
  memcpy(&f, &u, 4);
  return f;
}

size_t omk_encode_frame(uint8_t type, uint8_t seq, const uint8_t* payload, uint8_t len, uint8_t* out, size_t cap) {
  const size_t size = OMK_HEADER_SIZE + (size_t)len + OMK_CRC_SIZE;
  if (len > OMK_MAX_PAYLOAD || cap < size) return 0;
  out[0] = OMK_SYNC0;
  out[1] = OMK_SYNC1;
  out[2] = type;
  out[3] = seq;
  out[4] = len;
  if (len) memcpy(out + OMK_HEADER_SIZE, payload, len);
  put_u16(out + OMK_HEADER_SIZE + len, omk_crc16(out + 2, 3u + len, 0xFFFFu));
  return size;
}

size_t omk_encode_raw_imu(const struct omk_raw_imu* m, uint8_t seq, uint8_t* out, size_t cap) {
  uint8_t p[OMK_RAW_IMU_SIZE];
  put_u64(p, m->mcu_time_us);
  for (int i = 0; i < 3; ++i) put_u16(p + 8 + 2 * i, (uint16_t)m->gyro[i]);
  for (int i = 0; i < 3; ++i) put_u16(p + 14 + 2 * i, (uint16_t)m->accel[i]);
  put_f32(p + 20, m->gyro_scale);
  put_f32(p + 24, m->accel_scale);
  return omk_encode_frame(OMK_TYPE_RAW_IMU, seq, p, OMK_RAW_IMU_SIZE, out, cap);
}

size_t omk_encode_trigger(const struct omk_trigger* m, uint8_t seq, uint8_t* out, size_t cap) {
  uint8_t p[OMK_TRIGGER_SIZE];
  put_u64(p, m->mcu_time_us);
  put_u32(p + 8, m->count);
  put_u32(p + 12, m->exposure_us);
  return omk_encode_frame(OMK_TYPE_TRIGGER, seq, p, OMK_TRIGGER_SIZE, out, cap);
}

int omk_decode_raw_imu(const uint8_t* p, uint8_t len, struct omk_raw_imu* m) {
  if (len != OMK_RAW_IMU_SIZE) return -1;
  m->mcu_time_us = get_u64(p);
  for (int i = 0; i < 3; ++i) m->gyro[i] = (int16_t)get_u16(p + 8 + 2 * i);
  for (int i = 0; i < 3; ++i) m->accel[i] = (int16_t)get_u16(p + 14 + 2 * i);
  m->gyro_scale = get_f32(p + 20);
  m->accel_scale = get_f32(p + 24);
  return 0;
}

int omk_decode_trigger(const uint8_t* p, uint8_t len, struct omk_trigger* m) {
  if (len != OMK_TRIGGER_SIZE) return -1;
  m->mcu_time_us = get_u64(p);
  m->count = get_u32(p + 8);
  m->exposure_us = get_u32(p + 12);
  return 0;
}

void omk_decoder_init(struct omk_decoder* d) { memset(d, 0, sizeof(*d)); }

/* Drops the first byte of the buffer and rescans it for a sync pair (a frame may start inside
 * a broken one). */
static void resync(struct omk_decoder* d) {
  size_t i = 1;
  while (i < d->n && !(d->buf[i] == OMK_SYNC0 && (i + 1 == d->n || d->buf[i + 1] == OMK_SYNC1))) ++i;
  d->skipped += (uint32_t)i;
  memmove(d->buf, d->buf + i, d->n - i);
  d->n -= i;
}

int omk_decoder_feed(struct omk_decoder* d, uint8_t byte) {
  /* n < OMK_MAX_FRAME here: an incomplete frame is shorter than its size, and what is left
   * after a frame is at least a frame's minimum size shorter than the buffer. */
  d->buf[d->n++] = byte;
  return omk_decoder_next(d);
}

int omk_decoder_next(struct omk_decoder* d) {
  for (;;) {
    if (d->n == 0) return 0;
    if (d->n >= 1 && d->buf[0] != OMK_SYNC0) {
      resync(d);
      continue;
    }
    if (d->n >= 2 && d->buf[1] != OMK_SYNC1) {
      resync(d);
      continue;
    }
    if (d->n >= OMK_HEADER_SIZE && d->buf[4] > OMK_MAX_PAYLOAD) {
      ++d->bad_length;
      resync(d);
      continue;
    }
    if (d->n < OMK_HEADER_SIZE) return 0;
    const size_t len = d->buf[4], size = OMK_HEADER_SIZE + len + OMK_CRC_SIZE;
    if (d->n < size) return 0;
    const uint16_t crc = omk_crc16(d->buf + 2, 3u + len, 0xFFFFu);
    if (crc != get_u16(d->buf + OMK_HEADER_SIZE + len)) {
      ++d->crc_errors;
      resync(d);
      continue;
    }
    /* A good frame: copied out; bytes after it (left from a resync) stay for the next call. */
    d->type = d->buf[2];
    d->seq = d->buf[3];
    d->len = (uint8_t)len;
    memcpy(d->frame, d->buf + OMK_HEADER_SIZE, len);
    d->payload = d->frame;
    ++d->frames;
    memmove(d->buf, d->buf + size, d->n - size);
    d->n -= size;
    return 1;
  }
}

uint32_t omk_seq_update(struct omk_seq_tracker* t, uint8_t seq) {
  uint32_t lost = 0;
  if (t->started) lost = (uint8_t)(seq - t->last - 1u);
  t->started = 1;
  t->last = seq;
  t->lost += lost;
  return lost;
}

int omk_trigger_init(struct omk_trigger_scheduler* s, uint64_t start_us, uint64_t period_us, uint64_t width_us) {
  if (period_us == 0 || width_us == 0 || width_us >= period_us) return -1;
  memset(s, 0, sizeof(*s));
  s->start_us = start_us;
  s->period_us = period_us;
  s->width_us = width_us;
  s->max_late_us = period_us;
  return 0;
}

int omk_trigger_poll(struct omk_trigger_scheduler* s, uint64_t now_us, struct omk_trigger* edge) {
  if (s->high && now_us >= s->edge_us + s->width_us) s->high = 0;
  if (now_us < s->start_us) return 0;
  const uint64_t due = s->start_us + (uint64_t)s->next_k * s->period_us;
  if (now_us < due) return 0;
  /* The loop came late: pulses whose whole period has passed are skipped (counted), never
   * fired late in a burst. */
  const uint64_t k_now = (now_us - s->start_us) / s->period_us;
  if (k_now > s->next_k) {
    s->missed += (uint32_t)(k_now - s->next_k);
    s->next_k = (uint32_t)k_now;
  }
  /* Later than max_late_us after its grid point: this pulse is skipped too (it would crowd the next). */
  if (now_us - (s->start_us + (uint64_t)s->next_k * s->period_us) > s->max_late_us) {
    ++s->missed;
    ++s->next_k;
    return 0;
  }
  s->high = 1;
  s->edge_us = now_us; /* The output goes high now (polled: at most one loop period late). */
  if (edge) {
    edge->mcu_time_us = now_us;
    edge->count = s->next_k;
    edge->exposure_us = 0;
  }
  ++s->next_k;
  return 1;
}
