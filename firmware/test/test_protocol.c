/* Host tests of the firmware's protocol encoder (src/protocol.c, compiled natively): every
 * single-frame vector of protocol/vectors (the bytes the Rust decoder is tested with) must come
 * out byte for byte; plus the CRC check value and COBS round trips of random payloads.
 * Run: make -C firmware check */
#define _POSIX_C_SOURCE 200809L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "protocol.h"

static int failures;

#define CHECK(cond, ...)                                                                   \
    do {                                                                                   \
        if (!(cond)) {                                                                     \
            fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__);                           \
            fprintf(stderr, __VA_ARGS__);                                                  \
            fputc('\n', stderr);                                                           \
            failures++;                                                                    \
        }                                                                                  \
    } while (0)

static size_t read_file(const char *dir, const char *name, uint8_t *buf, size_t cap)
{
    char path[1024];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *f = fopen(path, "rb");
    if (!f) {
        fprintf(stderr, "cannot open %s\n", path);
        exit(2);
    }
    size_t n = fread(buf, 1, cap, f);
    fclose(f);
    return n;
}

static void compare(const char *dir, const char *file, const uint8_t *got, uint8_t len)
{
    uint8_t want[256];
    size_t n = read_file(dir, file, want, sizeof want);
    int same = n == len && memcmp(want, got, len) == 0;
    CHECK(same, "%s: encoder output differs from the committed vector", file);
    if (!same) {
        fprintf(stderr, "  want:");
        for (size_t i = 0; i < n; i++)
            fprintf(stderr, " %02x", want[i]);
        fprintf(stderr, "\n  got: ");
        for (uint8_t i = 0; i < len; i++)
            fprintf(stderr, " %02x", got[i]);
        fputc('\n', stderr);
    }
}

static int parse_opt(const char *tok, int16_t *v)
{
    if (strcmp(tok, "-") == 0)
        return 0;
    *v = (int16_t)strtol(tok, NULL, 10);
    return 1;
}

/* One line of vectors.txt; returns 1 when it was a vector. */
static int check_line(const char *dir, char *line)
{
    char *save = NULL;
    char *tok[32];
    int n = 0;
    for (char *t = strtok_r(line, " \n", &save); t && n < 32; t = strtok_r(NULL, " \n", &save))
        tok[n++] = t;
    if (n == 0 || tok[0][0] == '#')
        return 0;
    uint8_t out[FRAME_MAX];
    uint8_t len;
    if (strcmp(tok[0], "sample") == 0) {
        CHECK(n == 14, "sample line with %d fields", n);
        if (n != 14)
            return 1;
        struct sample s = {0};
        s.counter = (uint16_t)strtoul(tok[2], NULL, 10);
        if (atoi(tok[3]))
            s.flags |= SAMPLE_OVERRUN;
        for (int i = 0; i < 3; i++) {
            s.acc[i] = (int16_t)strtol(tok[4 + i], NULL, 10);
            s.gyr[i] = (int16_t)strtol(tok[7 + i], NULL, 10);
        }
        int mag = 0;
        for (int i = 0; i < 3; i++)
            mag += parse_opt(tok[10 + i], &s.mag[i]);
        if (mag == 3)
            s.flags |= SAMPLE_HAS_MAG;
        if (parse_opt(tok[13], &s.temperature))
            s.flags |= SAMPLE_HAS_TEMPERATURE;
        len = frame_sample(&s, out);
    } else if (strcmp(tok[0], "device_info") == 0) {
        CHECK(n >= 10, "device_info line with %d fields", n);
        if (n < 10)
            return 1;
        CHECK(atoi(tok[2]) == PROTOCOL_VERSION, "vector protocol version %s", tok[2]);
        char name[FIRMWARE_NAME_MAX + 1] = "";
        for (int i = 9; i < n; i++) { /* the version string has spaces */
            if (i > 9)
                strncat(name, " ", sizeof name - strlen(name) - 1);
            strncat(name, tok[i], sizeof name - strlen(name) - 1);
        }
        struct device_info d = {
            .sensor = (uint8_t)atoi(tok[3]),
            .acc_range_g = (uint8_t)atoi(tok[4]),
            .gyr_range_dps = (uint16_t)atoi(tok[5]),
            .mag_range_gauss = (uint8_t)atoi(tok[6]),
            .odr_decihz = (uint16_t)atoi(tok[7]),
            .mag_odr_decihz = (uint16_t)atoi(tok[8]),
            .firmware = name,
        };
        len = frame_device_info(&d, out);
    } else {
        CHECK(0, "unknown vector kind %s", tok[0]);
        return 1;
    }
    CHECK(len <= FRAME_MAX, "%s: frame of %u bytes", tok[1], len);
    compare(dir, tok[1], out, len);
    return 1;
}

/* Reference COBS decoder (one block), to check the encoder on payloads no vector has. */
static int cobs_decode(const uint8_t *in, size_t len, uint8_t *out)
{
    size_t r = 0;
    int w = 0;
    while (r < len) {
        uint8_t code = in[r++];
        if (code == 0)
            return -1;
        for (uint8_t i = 1; i < code; i++) {
            if (r >= len || in[r] == 0)
                return -1;
            out[w++] = in[r++];
        }
        if (code < 0xFF && r < len)
            out[w++] = 0;
    }
    return w;
}

static void random_payloads(void)
{
    uint32_t x = 12345;
    for (int round = 0; round < 20000; round++) {
        uint8_t payload[PAYLOAD_MAX];
        uint8_t len = (uint8_t)(round % (PAYLOAD_MAX + 1));
        for (uint8_t i = 0; i < len; i++) {
            x = x * 1664525u + 1013904223u;
            /* a third zeros, so runs of zeros and of non-zeros both occur */
            payload[i] = (x >> 24) % 3 == 0 ? 0 : (uint8_t)(x >> 16);
        }
        uint8_t wire[FRAME_MAX + 8];
        memset(wire, 0xEE, sizeof wire);
        uint8_t n = frame_encode(payload, len, wire);
        CHECK(n == len + 4 && n <= FRAME_MAX, "length %u for a %u-byte payload", n, len);
        CHECK(wire[n - 1] == 0, "no delimiter");
        CHECK(wire[n] == 0xEE, "wrote past the frame");
        for (uint8_t i = 0; i + 1 < n; i++)
            CHECK(wire[i] != 0, "0x00 inside a frame at %u", i);
        uint8_t back[PAYLOAD_MAX + 2];
        int m = cobs_decode(wire, (size_t)(n - 1), back);
        CHECK(m == len + 2, "decoded %d bytes of %u", m, len + 2);
        if (m != len + 2)
            continue;
        CHECK(memcmp(back, payload, len) == 0, "payload differs after a round trip");
        uint16_t crc = crc16_ccitt_false(payload, len);
        CHECK(back[len] == (uint8_t)crc && back[len + 1] == (uint8_t)(crc >> 8), "CRC bytes");
        if (failures)
            return;
    }
    uint8_t too_long[PAYLOAD_MAX + 1] = {0};
    uint8_t wire[FRAME_MAX + 8];
    CHECK(frame_encode(too_long, PAYLOAD_MAX + 1, wire) == 0, "a too long payload was framed");
}

int main(int argc, char **argv)
{
    const char *dir = argc > 1 ? argv[1] : "protocol/vectors";
    CHECK(crc16_ccitt_false((const uint8_t *)"123456789", 9) == 0x29B1, "CRC check value");

    char path[1024];
    snprintf(path, sizeof path, "%s/vectors.txt", dir);
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "cannot open %s\n", path);
        return 2;
    }
    char line[512];
    int vectors = 0;
    while (fgets(line, sizeof line, f))
        vectors += check_line(dir, line);
    fclose(f);
    CHECK(vectors >= 5, "only %d vectors in %s", vectors, path);

    random_payloads();
    if (failures) {
        fprintf(stderr, "%d failure(s)\n", failures);
        return 1;
    }
    printf("protocol encoder: %d vectors byte for byte, CRC check value, 20000 COBS round trips: ok\n",
           vectors);
    return 0;
}
