/* Encoder of the sensor-unit wire protocol, version 1 (firmware/PROTOCOL.md).
 * Portable C99 with no AVR dependency: the firmware links it, and so do the host tests
 * (test/test_protocol.c), which check it against the shared vectors in protocol/vectors. */
#ifndef GAIT_FW_PROTOCOL_H
#define GAIT_FW_PROTOCOL_H

#include <stdint.h>

#define PROTOCOL_VERSION 1
#define SENSOR_LSM9DS1 1
#define SENSOR_NONE 0

#define FRAME_SAMPLE 0x01
#define FRAME_DEVICE_INFO 0x02

#define SAMPLE_HAS_MAG 0x01
#define SAMPLE_HAS_TEMPERATURE 0x02
#define SAMPLE_OVERRUN 0x04

#define PAYLOAD_MAX 64
/* payload + CRC, one COBS code byte per 254 bytes (one here), the 0x00 delimiter */
#define FRAME_MAX (PAYLOAD_MAX + 2 + 1 + 1)
#define FIRMWARE_NAME_MAX 32

struct sample {
    uint16_t counter;
    uint8_t flags; /* SAMPLE_* */
    int16_t acc[3];
    int16_t gyr[3];
    int16_t mag[3];      /* sent only with SAMPLE_HAS_MAG */
    int16_t temperature; /* sent only with SAMPLE_HAS_TEMPERATURE */
};

struct device_info {
    uint8_t sensor;
    uint8_t acc_range_g;
    uint16_t gyr_range_dps;
    uint8_t mag_range_gauss; /* 0 = no magnetometer */
    uint16_t odr_decihz;
    uint16_t mag_odr_decihz;
    const char *firmware; /* ASCII, at most FIRMWARE_NAME_MAX bytes are sent */
};

/* CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0. */
uint16_t crc16_ccitt_false(const uint8_t *data, uint8_t len);

/* Frames: write COBS(payload || CRC) || 0x00 into out (FRAME_MAX bytes) and return its length. */
uint8_t frame_sample(const struct sample *s, uint8_t *out);
uint8_t frame_device_info(const struct device_info *d, uint8_t *out);

/* The framing step itself: payload (len <= PAYLOAD_MAX) -> wire bytes; returns the length. */
uint8_t frame_encode(const uint8_t *payload, uint8_t len, uint8_t *out);

#endif
