#include "protocol.h"

uint16_t crc16_ccitt_false(const uint8_t *data, uint8_t len)
{
    uint16_t crc = 0xFFFF;
    while (len--) {
        /* Byte-wise form without a table (saves 512 bytes of flash on the AVR). */
        uint16_t x = (uint8_t)((crc >> 8) ^ *data++);
        x ^= x >> 4;
        crc = (uint16_t)((crc << 8) ^ (x << 12) ^ (x << 5) ^ x);
    }
    return crc;
}

/* Consistent Overhead Byte Stuffing of in[0..len) (len < 254, so one block), then the
 * delimiter. Returns the bytes written: len + 2. */
static uint8_t cobs_encode(const uint8_t *in, uint8_t len, uint8_t *out)
{
    uint8_t code_at = 0;
    uint8_t code = 1;
    uint8_t w = 1;
    for (uint8_t i = 0; i < len; i++) {
        if (in[i] == 0) {
            out[code_at] = code;
            code_at = w++;
            code = 1;
        } else {
            out[w++] = in[i];
            code++;
        }
    }
    out[code_at] = code;
    out[w++] = 0x00;
    return w;
}

uint8_t frame_encode(const uint8_t *payload, uint8_t len, uint8_t *out)
{
    uint8_t buf[PAYLOAD_MAX + 2];
    if (len > PAYLOAD_MAX)
        return 0;
    for (uint8_t i = 0; i < len; i++)
        buf[i] = payload[i];
    uint16_t crc = crc16_ccitt_false(payload, len);
    buf[len] = (uint8_t)crc;
    buf[len + 1] = (uint8_t)(crc >> 8);
    return cobs_encode(buf, (uint8_t)(len + 2), out);
}

static uint8_t put16(uint8_t *p, uint8_t at, uint16_t v)
{
    p[at] = (uint8_t)v;
    p[at + 1] = (uint8_t)(v >> 8);
    return (uint8_t)(at + 2);
}

static uint8_t put3(uint8_t *p, uint8_t at, const int16_t v[3])
{
    for (uint8_t i = 0; i < 3; i++)
        at = put16(p, at, (uint16_t)v[i]);
    return at;
}

uint8_t frame_sample(const struct sample *s, uint8_t *out)
{
    uint8_t p[24];
    uint8_t flags = s->flags & (SAMPLE_HAS_MAG | SAMPLE_HAS_TEMPERATURE | SAMPLE_OVERRUN);
    p[0] = FRAME_SAMPLE;
    p[1] = flags;
    uint8_t n = put16(p, 2, s->counter);
    n = put3(p, n, s->acc);
    n = put3(p, n, s->gyr);
    if (flags & SAMPLE_HAS_MAG)
        n = put3(p, n, s->mag);
    if (flags & SAMPLE_HAS_TEMPERATURE)
        n = put16(p, n, (uint16_t)s->temperature);
    return frame_encode(p, n, out);
}

uint8_t frame_device_info(const struct device_info *d, uint8_t *out)
{
    uint8_t p[12 + FIRMWARE_NAME_MAX];
    p[0] = FRAME_DEVICE_INFO;
    p[1] = PROTOCOL_VERSION;
    p[2] = d->sensor;
    p[3] = d->acc_range_g;
    put16(p, 4, d->gyr_range_dps);
    p[6] = d->mag_range_gauss;
    put16(p, 7, d->odr_decihz);
    put16(p, 9, d->mag_odr_decihz);
    uint8_t len = 0;
    while (d->firmware && d->firmware[len] && len < FIRMWARE_NAME_MAX) {
        p[12 + len] = (uint8_t)d->firmware[len];
        len++;
    }
    p[11] = len;
    return frame_encode(p, (uint8_t)(12 + len), out);
}
