/* lsm9ds1-sim: runs the real firmware image (build/gait-fw.elf) in simavr as an ATmega328P at
 * 8 MHz, with a simulated LSM9DS1 on its TWI bus and its UART on a pseudo-terminal.
 *
 * The LSM9DS1 model covers what the firmware touches: the accelerometer/gyroscope part at
 * 0x6B and the magnetometer at 0x1E (optional), WHO_AM_I, the CTRL registers (only writable
 * registers take writes; the rest are counted as firmware errors), software reset, the
 * output data rate chosen by CTRL_REG1_G / CTRL_REG6_XL / CTRL_REG1_M and CTRL_REG3_M,
 * STATUS_REG / STATUS_REG_M data-ready bits (cleared by reading the axis' Z high byte),
 * overwritten-unread samples, block data update (no update in the middle of a read), address
 * auto-increment (IF_ADD_INC for A/G, sub-address bit 7 for M) and the data-ready lines INT1
 * (XL, on D9) and INT2 (G, on D8) with the polarity of H_LACTIVE. It is not a model of the
 * sensing element: the registers hold a known signal, a function of the sample index, so the
 * host can check every value; the truth goes to CSV files.
 *
 * Simulated time is paced to the wall clock (the serial bridge fits device time to host time);
 * --fast runs as fast as it can. The summary (JSON) holds the configuration the firmware
 * wrote, the counts and the latencies measured in simulated cycles.
 *
 * usage: lsm9ds1-sim FIRMWARE.elf --pty LINK --duration S [--truth-dir DIR] [--summary FILE]
 *                    [--no-mag] [--ag-absent FROM:TO] [--fast]
 * --ag-absent: the accelerometer/gyroscope part leaves the bus between those simulated seconds
 * and returns at its power-on defaults (the firmware must notice and set it up again).
 * LSM9DS1_SIM_TRACE=1 prints every TWI message and status (debugging the bus). */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "avr_twi.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"

#define CPU_HZ 8000000u
#define AG_ADDR 0x6B
#define M_ADDR 0x1E
#define UART_BAUD_ACTUAL (CPU_HZ / 8.0 / 9.0) /* U2X, UBRR 8: what the firmware sets */

struct device {
    uint8_t addr; /* 7-bit */
    uint8_t regs[128];
    uint8_t ptr;
    uint8_t first_byte; /* the next written byte is the sub-address */
    uint8_t reading;
    uint8_t in_read;    /* a read touched the output registers: defer updates (BDU) */
    uint8_t present;    /* answers on the bus */
};

/* A part's sample clock. Its index n is device time: it goes on while the clock is stopped
 * (power-down, reset, off the bus), as the samples the part would have made. */
struct sample_clock {
    struct device *dev;
    void (*latch)(void); /* writes sample n into the output registers */
    uint8_t running;
    uint8_t pending; /* a sample is due but a read is in progress (BDU) */
    double odr;
    uint64_t t0, n, stop_cycle;
};

static struct {
    avr_t *avr;
    struct device ag, m;
    struct device *selected;
    /* sample clocks of the accelerometer/gyroscope and of the magnetometer */
    struct sample_clock agc, mc;
    uint64_t last_drdy_cycle;
    /* pty */
    int master, slave;
    uint8_t out_buf[1 << 20];
    size_t out_len;
    uint8_t in_queue[64];
    size_t in_len;
    /* truth */
    FILE *ag_csv, *m_csv;
    /* counts and measurements */
    uint64_t samples_overwritten, mag_overwritten;
    uint64_t readonly_writes, reserved_reads, nacked_addresses;
    uint64_t bytes_out, frames_sample, frames_info, frames_other, pty_dropped;
    uint64_t drdy_cycle[256]; /* by sample index mod 256, to time each frame */
    uint8_t frame[96];
    uint64_t frame_pos;
    uint64_t latency_max, latency_sum, late_frames;
    uint64_t frame_first_cycle, prev_frame_end, service_max, service_sum, service_n;
    uint64_t txn_start, read_txn_max, read_txn_bytes, txn_total, txn_n;
    uint64_t cmd_bytes;
    /* a drop-out of the accelerometer/gyroscope part (a loose connector, a brown-out) */
    double absent_from, absent_to;
    uint64_t dropouts;
    uint8_t mag_fitted;
    /* pacing */
    int fast;
    struct timespec wall0;
} S;

static volatile sig_atomic_t stop_requested;
static void on_signal(int sig) { (void)sig; stop_requested = 1; }

/* ---- the known signal ---- */
static void ag_signal(uint64_t n, double t, int16_t acc[3], int16_t gyr[3], int16_t *temp)
{
    const double w = 2 * M_PI;
    acc[0] = (int16_t)lround(2000 * sin(w * 0.9 * t));
    acc[1] = (int16_t)(uint16_t)(n * 257 + 11); /* sweeps every byte value, zeros included */
    acc[2] = (int16_t)lround(4098 + 1500 * sin(w * 1.8 * t));
    gyr[0] = (int16_t)lround(3000 * sin(w * 0.9 * t + 1));
    gyr[1] = (int16_t)(uint16_t)(0u - n * 97u);
    gyr[2] = (int16_t)(uint16_t)(n ^ 0x5A5Au);
    *temp = (int16_t)lround(16 * t / 10); /* +0.1 °C/s */
}

static void m_signal(uint64_t n, double t, int16_t mag[3])
{
    mag[0] = (int16_t)lround(1500 * cos(2 * M_PI * 0.2 * t));
    mag[1] = (int16_t)lround(1500 * sin(2 * M_PI * 0.2 * t));
    mag[2] = (int16_t)(-3000 + (int16_t)(n % 700));
}

static void put16(uint8_t *r, int16_t v)
{
    r[0] = (uint8_t)((uint16_t)v & 0xFF);
    r[1] = (uint8_t)((uint16_t)v >> 8);
}

/* ---- data-ready lines ---- */
static void update_pins(void)
{
    if (!S.ag.present) { /* nothing drives the lines: the MCU's pull-ups hold them high */
        avr_raise_irq(avr_io_getirq(S.avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 1), 1);
        avr_raise_irq(avr_io_getirq(S.avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 0), 1);
        return;
    }
    uint8_t active_low = (S.ag.regs[0x22] & 0x20) != 0;
    uint8_t xl = (S.ag.regs[0x0C] & 0x01) && (S.ag.regs[0x17] & 0x01);
    uint8_t g = (S.ag.regs[0x0D] & 0x02) && (S.ag.regs[0x17] & 0x02);
    avr_raise_irq(avr_io_getirq(S.avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 1), active_low ? !xl : xl);
    avr_raise_irq(avr_io_getirq(S.avr, AVR_IOCTL_IOPORT_GETIRQ('B'), 0), active_low ? !g : g);
}

/* ---- output data rates from the configuration ---- */
static double gyro_odr(uint8_t r)
{
    static const double t[8] = {0, 14.9, 59.5, 119, 238, 476, 952, 0};
    return t[r >> 5];
}
static double xl_odr(uint8_t r)
{
    static const double t[8] = {0, 10, 50, 119, 238, 476, 952, 0};
    return t[r >> 5];
}
static double m_odr(uint8_t r1, uint8_t r3)
{
    static const double t[8] = {0.625, 1.25, 2.5, 5, 10, 20, 40, 80};
    return (r3 & 0x03) == 0 ? t[(r1 >> 2) & 7] : 0;
}

static uint64_t at_cycle(uint64_t t0, uint64_t n, double odr)
{
    return t0 + (uint64_t)llround((double)n * CPU_HZ / odr);
}

static void latch_ag(void)
{
    double t = (double)S.agc.n / S.agc.odr;
    int16_t acc[3], gyr[3], temp;
    ag_signal(S.agc.n, t, acc, gyr, &temp);
    uint8_t *r = S.ag.regs;
    if (r[0x17] & 0x03)
        S.samples_overwritten++;
    put16(r + 0x15, temp);
    for (int i = 0; i < 3; i++) {
        put16(r + 0x18 + 2 * i, gyr[i]);
        put16(r + 0x28 + 2 * i, acc[i]);
    }
    r[0x17] |= 0x07; /* TDA GDA XLDA */
    if (S.ag_csv)
        fprintf(S.ag_csv, "%llu,%.9f,%d,%d,%d,%d,%d,%d,%d\n", (unsigned long long)S.agc.n, t,
                acc[0], acc[1], acc[2], gyr[0], gyr[1], gyr[2], temp);
    S.last_drdy_cycle = S.avr->cycle;
    S.drdy_cycle[S.agc.n & 0xFF] = S.avr->cycle;
    S.agc.n++;
    update_pins();
}

static void latch_m(void)
{
    double t = (double)S.mc.n / S.mc.odr;
    int16_t mag[3];
    m_signal(S.mc.n, t, mag);
    uint8_t *r = S.m.regs;
    if (r[0x27] & 0x08) {
        S.mag_overwritten++;
        r[0x27] |= 0x80; /* ZYXOR */
    }
    for (int i = 0; i < 3; i++)
        put16(r + 0x28 + 2 * i, mag[i]);
    r[0x27] |= 0x0F;
    if (S.m_csv)
        fprintf(S.m_csv, "%llu,%.9f,%d,%d,%d\n", (unsigned long long)S.mc.n, t, mag[0], mag[1],
                mag[2]);
    S.mc.n++;
}

static uint64_t at_cycle(uint64_t t0, uint64_t n, double odr);

static avr_cycle_count_t clock_tick(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    struct sample_clock *c = param;
    if (!c->running)
        return 0;
    if (c->dev->in_read)
        c->pending = 1; /* BDU: the output registers change after the read */
    else
        c->latch();
    return at_cycle(c->t0, c->n + c->pending, c->odr);
}

static void clock_stop(struct sample_clock *c)
{
    if (c->running)
        c->stop_cycle = S.avr->cycle;
    c->running = 0;
    c->pending = 0;
    avr_cycle_timer_cancel(S.avr, clock_tick, c);
}

/* A new rate (0 = power-down) restarts the clock one period from now; the index goes on. */
static void clock_set_rate(struct sample_clock *c, double odr)
{
    if (odr == c->odr && c->running == (odr > 0))
        return;
    uint8_t was_running = c->running;
    clock_stop(c);
    if (odr > 0 && c->n > 0 && !was_running)
        c->n += (uint64_t)llround((double)(S.avr->cycle - c->stop_cycle) * odr / CPU_HZ);
    c->odr = odr;
    c->running = odr > 0;
    if (c->running) {
        c->t0 = S.avr->cycle - (uint64_t)llround((double)c->n * CPU_HZ / odr) +
                (uint64_t)llround(CPU_HZ / odr);
        avr_cycle_timer_register(S.avr, at_cycle(c->t0, c->n, odr) - S.avr->cycle, clock_tick,
                                 c);
    }
}

/* Samples due during a read that touched the output registers land when it ends. */
static void clock_release(struct sample_clock *c)
{
    c->dev->in_read = 0;
    if (c->pending) {
        c->pending = 0;
        c->latch();
    }
}

static void ag_reset(void)
{
    memset(S.ag.regs, 0, sizeof S.ag.regs);
    S.ag.regs[0x0F] = 0x68;
    S.ag.regs[0x1E] = 0x38;
    S.ag.regs[0x1F] = 0x38;
    S.ag.regs[0x22] = 0x04;
    clock_stop(&S.agc);
    update_pins();
}

static void m_reset(void)
{
    memset(S.m.regs, 0, sizeof S.m.regs);
    S.m.regs[0x0F] = 0x3D;
    S.m.regs[0x20] = 0x10;
    S.m.regs[0x22] = 0x03;
    clock_stop(&S.mc);
}

static void reschedule_ag(void)
{
    uint8_t *r = S.ag.regs;
    clock_set_rate(&S.agc, gyro_odr(r[0x10]) > 0 ? gyro_odr(r[0x10]) : xl_odr(r[0x20]));
}

static void reschedule_m(void)
{
    clock_set_rate(&S.mc, m_odr(S.m.regs[0x20], S.m.regs[0x22]));
}

/* The A/G part leaves the bus (power lost: registers and sample clock gone) and comes back
 * at its power-on defaults. Its sample index goes on with time, as the samples it would have
 * made, so the host's counter can be checked against it. */
static avr_cycle_count_t ag_leaves(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    (void)param;
    S.ag.present = 0;
    clock_stop(&S.agc);
    S.dropouts++;
    S.mag_fitted = S.m.present; /* one package, one connector: the magnetometer goes too */
    S.m.present = 0;
    clock_stop(&S.mc);
    update_pins();
    return 0;
}

static avr_cycle_count_t ag_returns(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)avr;
    (void)when;
    (void)param;
    S.ag.present = 1;
    ag_reset();
    S.m.present = S.mag_fitted;
    m_reset();
    return 0;
}

/* ---- register access ---- */
static int ag_writable(uint8_t a)
{
    return (a >= 0x04 && a <= 0x0D) || (a >= 0x10 && a <= 0x13) || (a >= 0x1E && a <= 0x24) ||
           a == 0x2E || (a >= 0x30 && a <= 0x37);
}
static int ag_readable(uint8_t a) { return (a >= 0x04 && a <= 0x0D) || (a >= 0x0F && a <= 0x37); }
static int m_writable(uint8_t a)
{
    return (a >= 0x05 && a <= 0x0A) || (a >= 0x20 && a <= 0x24) || a == 0x30 || a == 0x32 ||
           a == 0x33;
}
static int m_readable(uint8_t a)
{
    return (a >= 0x05 && a <= 0x0A) || a == 0x0F || (a >= 0x20 && a <= 0x24) ||
           (a >= 0x27 && a <= 0x2D) || (a >= 0x30 && a <= 0x33);
}

static void write_reg(struct device *d, uint8_t a, uint8_t v)
{
    if (d == &S.ag) {
        if (!ag_writable(a)) {
            S.readonly_writes++;
            return;
        }
        if (a == 0x22 && (v & 0x01)) { /* SW_RESET */
            ag_reset();
            return;
        }
        d->regs[a] = v;
        if (a == 0x10 || a == 0x20)
            reschedule_ag();
        update_pins();
    } else {
        if (!m_writable(a)) {
            S.readonly_writes++;
            return;
        }
        if (a == 0x21 && (v & 0x04)) { /* SOFT_RST */
            m_reset();
            return;
        }
        d->regs[a] = v;
        if (a == 0x20 || a == 0x22)
            reschedule_m();
    }
}

static uint8_t read_reg(struct device *d, uint8_t a)
{
    uint8_t v = d->regs[a & 0x7F];
    if (d == &S.ag) {
        if (!ag_readable(a))
            S.reserved_reads++;
        if (a >= 0x15 && a <= 0x2D)
            d->in_read = 1;
        if (a == 0x16)
            d->regs[0x17] &= (uint8_t)~0x04;
        if (a == 0x1D)
            d->regs[0x17] &= (uint8_t)~0x02;
        if (a == 0x2D)
            d->regs[0x17] &= (uint8_t)~0x01;
        update_pins();
    } else {
        if (!m_readable(a))
            S.reserved_reads++;
        if (a >= 0x28 && a <= 0x2D)
            d->in_read = 1;
        if (a == 0x2D)
            d->regs[0x27] &= (uint8_t)~0x88;
    }
    return v;
}

static void advance(struct device *d, int autoinc)
{
    if (autoinc)
        d->ptr = (uint8_t)((d->ptr + 1) & 0x7F);
}

static int autoinc(struct device *d)
{
    return d == &S.ag ? (S.ag.regs[0x22] & 0x04) != 0 : d->first_byte == 0x80;
}

static void end_transaction(void)
{
    if (S.selected) {
        S.txn_total += S.avr->cycle - S.txn_start;
        S.txn_n++;
    }
    if (S.selected && S.selected->reading) {
        uint64_t t = S.avr->cycle - S.txn_start;
        if (t > S.read_txn_max) {
            S.read_txn_max = t;
        }
    }
    clock_release(&S.agc);
    clock_release(&S.mc);
    S.selected = NULL;
}

/* Two bugs of simavr 1.6 (Debian's) in polled TWI master mode, fixed in later simavr: writing
 * one to TWINT does not clear it when the TWI interrupt is disabled, and SLA+W acknowledged
 * reads 0x28 (data ACK) instead of 0x18 (address ACK). The harness corrects both (TWINT is
 * cleared when the write that starts a bus action reaches the bus, TWSR is rewritten), so the
 * firmware sees what the ATmega328P does (datasheet §22.7, table 22-2) and carries no
 * simulator-specific code. */
#define TWSR_ADDR 0xB9
#define TWCR_ADDR 0xBC
#define TWINT_BIT 0x80
static uint8_t sla_w_pending;
static void twi_status_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    if (sla_w_pending && value == 0x28) {
        S.avr->data[TWSR_ADDR] = (uint8_t)((S.avr->data[TWSR_ADDR] & 0x07) | 0x18);
        value = 0x18;
    }
    if (value != 0x08 && value != 0x10)
        sla_w_pending = 0;
    if (getenv("LSM9DS1_SIM_TRACE"))
        fprintf(stderr, "twi %llu status %02x twcr %02x\n", (unsigned long long)S.avr->cycle, value, S.avr->data[0xBC]);
}

static void twi_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    avr_twi_msg_irq_t v;
    v.u.v = value;
    if (getenv("LSM9DS1_SIM_TRACE"))
        fprintf(stderr, "twi %llu msg %02x addr %02x data %02x twcr %02x\n",
                (unsigned long long)S.avr->cycle, v.u.twi.msg, v.u.twi.addr, v.u.twi.data, S.avr->data[0xBC]);
    avr_irq_t *to_master = avr_io_getirq(S.avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_INPUT);
    S.avr->data[TWCR_ADDR] &= (uint8_t)~TWINT_BIT; /* simavr 1.6, see above */
    if (v.u.twi.msg & TWI_COND_STOP)
        end_transaction();
    if (v.u.twi.msg & TWI_COND_START) {
        uint8_t a7 = v.u.twi.addr >> 1;
        struct device *d = a7 == AG_ADDR && S.ag.present ? &S.ag
                           : a7 == M_ADDR && S.m.present ? &S.m
                                                         : NULL;
        if (!S.selected)
            S.txn_start = S.avr->cycle;
        S.selected = d;
        if (!d) {
            S.nacked_addresses++;
            return; /* nobody acknowledges: the master sees a NACK */
        }
        sla_w_pending = !(v.u.twi.addr & 1);
        d->reading = v.u.twi.addr & 1;
        if (!d->reading)
            d->first_byte = 0xFF;
        avr_raise_irq(to_master, avr_twi_irq_msg(TWI_COND_ACK, v.u.twi.addr, 1));
        return;
    }
    struct device *d = S.selected;
    if (!d)
        return;
    if ((v.u.twi.msg & TWI_COND_WRITE) && !d->reading) {
        avr_raise_irq(to_master, avr_twi_irq_msg(TWI_COND_ACK, v.u.twi.addr, 1));
        if (d->first_byte == 0xFF) {
            d->first_byte = v.u.twi.data & 0x80;
            d->ptr = v.u.twi.data & 0x7F;
        } else {
            write_reg(d, d->ptr, v.u.twi.data);
            advance(d, autoinc(d));
        }
    }
    if ((v.u.twi.msg & TWI_COND_READ) && d->reading) {
        uint8_t b = read_reg(d, d->ptr);
        advance(d, autoinc(d));
        S.read_txn_bytes++;
        avr_raise_irq(to_master, avr_twi_irq_msg(TWI_COND_READ, v.u.twi.addr, b));
    }
}

/* ---- UART <-> pseudo-terminal ---- */
static void flush_out(void)
{
    while (S.out_len) {
        ssize_t w = write(S.master, S.out_buf, S.out_len);
        if (w <= 0)
            return; /* EAGAIN: the reader is slow; keep the bytes */
        memmove(S.out_buf, S.out_buf + w, S.out_len - (size_t)w);
        S.out_len -= (size_t)w;
    }
}

static void uart_hook(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    uint8_t b = (uint8_t)value;
    S.bytes_out++;
    if (S.out_len < sizeof S.out_buf)
        S.out_buf[S.out_len++] = b;
    else
        S.pty_dropped++;
    /* Frame bookkeeping: undo COBS to find the frame type and the sample counter, then time
     * the frame from its sample's data-ready to the end of its last byte on the wire. */
    if (b != 0) {
        if (S.frame_pos == 0)
            S.frame_first_cycle = S.avr->cycle;
        if (S.frame_pos < sizeof S.frame)
            S.frame[S.frame_pos] = b;
        S.frame_pos++;
        return;
    }
    uint8_t payload[sizeof S.frame];
    size_t len = 0, r = 0, n = S.frame_pos < sizeof S.frame ? S.frame_pos : 0;
    while (r < n) {
        uint8_t code = S.frame[r++];
        for (uint8_t i = 1; i < code && r < n; i++)
            payload[len++] = S.frame[r++];
        if (code < 0xFF && r < n)
            payload[len++] = 0;
    }
    S.frame_pos = 0;
    uint64_t end = S.avr->cycle + (uint64_t)(10.0 * CPU_HZ / UART_BAUD_ACTUAL);
    if (len >= 4 && payload[0] == 0x01) {
        S.frames_sample++;
        uint16_t counter = (uint16_t)(payload[2] | payload[3] << 8);
        uint64_t lat = end - S.drdy_cycle[counter & 0xFF];
        S.latency_sum += lat;
        if (lat > S.latency_max)
            S.latency_max = lat;
        if (lat > (uint64_t)(CPU_HZ / S.agc.odr))
            S.late_frames++;
        /* With the UART idle at data-ready, the first byte's time is the firmware's own
         * service time: bus reads + encoding. */
        uint64_t drdy = S.drdy_cycle[counter & 0xFF];
        if (S.prev_frame_end <= drdy) {
            uint64_t service = S.frame_first_cycle - drdy;
            S.service_sum += service;
            S.service_n++;
            if (service > S.service_max)
                S.service_max = service;
        }
    } else if (len >= 1 && payload[0] == 0x02) {
        S.frames_info++;
    } else {
        S.frames_other++;
    }
    S.prev_frame_end = end;
}

static double wall_since(const struct timespec *t0)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)(t.tv_sec - t0->tv_sec) + (double)(t.tv_nsec - t0->tv_nsec) * 1e-9;
}

/* Every simulated millisecond: pace to the wall clock, move bytes to and from the pty. */
static avr_cycle_count_t housekeeping(avr_t *avr, avr_cycle_count_t when, void *param)
{
    (void)param;
    flush_out();
    if (S.in_len == 0) {
        ssize_t r = read(S.master, S.in_queue, sizeof S.in_queue);
        if (r > 0)
            S.in_len = (size_t)r;
    }
    if (S.in_len) { /* one byte per millisecond: far below 115200 baud, never overruns */
        avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT),
                      S.in_queue[0]);
        memmove(S.in_queue, S.in_queue + 1, --S.in_len);
        S.cmd_bytes++;
    }
    if (!S.fast) {
        double ahead = (double)avr->cycle / CPU_HZ - wall_since(&S.wall0);
        if (ahead > 0.0005) {
            struct timespec d = {0, (long)(ahead * 1e9)};
            nanosleep(&d, NULL);
        }
    }
    return when + CPU_HZ / 1000;
}

static int open_pty(const char *link)
{
    S.master = posix_openpt(O_RDWR | O_NOCTTY);
    if (S.master < 0 || grantpt(S.master) || unlockpt(S.master))
        return -1;
    const char *name = ptsname(S.master);
    if (!name)
        return -1;
    /* Keep the slave open so the pty survives the reader closing and reopening it. */
    S.slave = open(name, O_RDWR | O_NOCTTY);
    if (S.slave < 0)
        return -1;
    struct termios tio;
    if (tcgetattr(S.slave, &tio))
        return -1;
    cfmakeraw(&tio);
    if (tcsetattr(S.slave, TCSANOW, &tio))
        return -1;
    fcntl(S.master, F_SETFL, fcntl(S.master, F_GETFL) | O_NONBLOCK);
    char tmp[4096];
    snprintf(tmp, sizeof tmp, "%s.tmp%d", link, (int)getpid());
    unlink(tmp);
    if (symlink(name, tmp) || rename(tmp, link))
        return -1;
    return 0;
}

static void usage(void)
{
    fprintf(stderr, "usage: lsm9ds1-sim FIRMWARE.elf --pty LINK --duration SECONDS "
                    "[--truth-dir DIR] [--summary FILE] [--no-mag] [--ag-absent FROM:TO] [--fast]\n");
    exit(2);
}

int main(int argc, char **argv)
{
    const char *elf = NULL, *link = NULL, *truth = NULL, *summary = NULL;
    double duration = 0;
    int mag = 1;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--pty") && i + 1 < argc)
            link = argv[++i];
        else if (!strcmp(argv[i], "--duration") && i + 1 < argc)
            duration = atof(argv[++i]);
        else if (!strcmp(argv[i], "--truth-dir") && i + 1 < argc)
            truth = argv[++i];
        else if (!strcmp(argv[i], "--summary") && i + 1 < argc)
            summary = argv[++i];
        else if (!strcmp(argv[i], "--ag-absent") && i + 1 < argc) {
            if (sscanf(argv[++i], "%lf:%lf", &S.absent_from, &S.absent_to) != 2 ||
                !(S.absent_to > S.absent_from && S.absent_from > 0))
                usage();
        } else if (!strcmp(argv[i], "--no-mag"))
            mag = 0;
        else if (!strcmp(argv[i], "--fast"))
            S.fast = 1;
        else if (argv[i][0] != '-' && !elf)
            elf = argv[i];
        else
            usage();
    }
    if (!elf || !link || !(duration > 0))
        usage();

    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw)) {
        fprintf(stderr, "lsm9ds1-sim: cannot read the firmware image %s\n", elf);
        return 1;
    }
    S.avr = avr_make_mcu_by_name("atmega328p");
    if (!S.avr) {
        fprintf(stderr, "lsm9ds1-sim: simavr has no atmega328p\n");
        return 1;
    }
    avr_init(S.avr);
    fw.frequency = CPU_HZ;
    avr_load_firmware(S.avr, &fw);
    S.avr->frequency = CPU_HZ;
    S.avr->log = LOG_ERROR;

    uint32_t flags = 0;
    avr_ioctl(S.avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POOL_SLEEP);
    avr_ioctl(S.avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);

    S.agc = (struct sample_clock){.dev = &S.ag, .latch = latch_ag};
    S.mc = (struct sample_clock){.dev = &S.m, .latch = latch_m};
    S.ag.addr = AG_ADDR;
    S.ag.present = 1;
    S.m.addr = M_ADDR;
    S.m.present = mag;
    ag_reset();
    m_reset();
    avr_irq_register_notify(avr_io_getirq(S.avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_OUTPUT),
                            twi_hook, NULL);
    avr_irq_register_notify(avr_io_getirq(S.avr, AVR_IOCTL_TWI_GETIRQ(0), TWI_IRQ_STATUS),
                            twi_status_hook, NULL);
    avr_irq_register_notify(avr_io_getirq(S.avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_hook, NULL);

    if (open_pty(link)) {
        fprintf(stderr, "lsm9ds1-sim: cannot create the pseudo-terminal %s: %s\n", link,
                strerror(errno));
        return 1;
    }
    if (truth) {
        char p[4096];
        snprintf(p, sizeof p, "%s/ag.csv", truth);
        S.ag_csv = fopen(p, "w");
        snprintf(p, sizeof p, "%s/mag.csv", truth);
        S.m_csv = fopen(p, "w");
        if (!S.ag_csv || !S.m_csv) {
            fprintf(stderr, "lsm9ds1-sim: cannot write the truth into %s\n", truth);
            return 1;
        }
        fprintf(S.ag_csv, "n,t_s,acc_x,acc_y,acc_z,gyr_x,gyr_y,gyr_z,temperature\n");
        fprintf(S.m_csv, "n,t_s,mag_x,mag_y,mag_z\n");
    }
    signal(SIGINT, on_signal);
    signal(SIGTERM, on_signal);
    clock_gettime(CLOCK_MONOTONIC, &S.wall0);
    avr_cycle_timer_register(S.avr, CPU_HZ / 1000, housekeeping, NULL);
    if (S.absent_to > 0) {
        avr_cycle_timer_register(S.avr, (avr_cycle_count_t)(S.absent_from * CPU_HZ), ag_leaves,
                                 NULL);
        avr_cycle_timer_register(S.avr, (avr_cycle_count_t)(S.absent_to * CPU_HZ), ag_returns,
                                 NULL);
    }
    fprintf(stderr, "lsm9ds1-sim: %s on %s (%s), %.0f simulated s\n", elf, link,
            ptsname(S.master), duration);

    uint64_t end = (uint64_t)(duration * CPU_HZ);
    int state = cpu_Running;
    while (!stop_requested && S.avr->cycle < end) {
        state = avr_run(S.avr);
        if (state == cpu_Done || state == cpu_Crashed)
            break;
    }
    flush_out();
    if (S.ag_csv)
        fclose(S.ag_csv);
    if (S.m_csv)
        fclose(S.m_csv);

    double sim_s = (double)S.avr->cycle / CPU_HZ;
    uint8_t *r = S.ag.regs;
    FILE *o = summary ? fopen(summary, "w") : stdout;
    if (!o)
        o = stdout;
    fprintf(o,
            "{\n  \"cpu_hz\": %u,\n  \"simulated_s\": %.6f,\n  \"wall_s\": %.3f,\n"
            "  \"crashed\": %s,\n"
            "  \"ctrl_reg1_g\": %u, \"ctrl_reg2_g\": %u, \"ctrl_reg6_xl\": %u, \"ctrl_reg7_xl\": %u,\n"
            "  \"ctrl_reg8\": %u, \"int1_ctrl\": %u, \"int2_ctrl\": %u,\n"
            "  \"ctrl_reg1_m\": %u, \"ctrl_reg2_m\": %u, \"ctrl_reg3_m\": %u,\n"
            "  \"ag_odr_hz\": %g, \"mag_odr_hz\": %g,\n"
            "  \"ag_samples\": %llu, \"mag_samples\": %llu,\n"
            "  \"ag_samples_overwritten_unread\": %llu, \"mag_samples_overwritten_unread\": %llu,\n"
            "  \"writes_to_read_only_registers\": %llu, \"reads_of_reserved_registers\": %llu,\n"
            "  \"nacked_addresses\": %llu, \"command_bytes_in\": %llu,\n"
            "  \"uart_bytes_out\": %llu, \"sample_frames\": %llu, \"device_info_frames\": %llu,\n"
            "  \"other_frames\": %llu, \"pty_bytes_dropped\": %llu,\n"
            "  \"drdy_to_frame_end_max_us\": %.1f, \"drdy_to_frame_end_mean_us\": %.1f,\n"
            "  \"frames_ending_after_the_next_sample\": %llu,\n"
            "  \"drdy_to_first_byte_max_us\": %.1f, \"drdy_to_first_byte_mean_us\": %.1f,\n"
            "  \"longest_read_transaction_us\": %.1f,\n"
            "  \"bus_transactions\": %llu, \"bus_busy_us\": %.0f, \"ag_dropouts\": %llu\n}\n",
            CPU_HZ, sim_s, wall_since(&S.wall0), state == cpu_Crashed ? "true" : "false", r[0x10],
            r[0x11], r[0x20], r[0x21], r[0x22], r[0x0C], r[0x0D], S.m.regs[0x20], S.m.regs[0x21],
            S.m.regs[0x22], S.agc.running ? S.agc.odr : 0, S.mc.running ? S.mc.odr : 0,
            (unsigned long long)S.agc.n, (unsigned long long)S.mc.n,
            (unsigned long long)S.samples_overwritten, (unsigned long long)S.mag_overwritten,
            (unsigned long long)S.readonly_writes, (unsigned long long)S.reserved_reads,
            (unsigned long long)S.nacked_addresses, (unsigned long long)S.cmd_bytes,
            (unsigned long long)S.bytes_out, (unsigned long long)S.frames_sample,
            (unsigned long long)S.frames_info, (unsigned long long)S.frames_other,
            (unsigned long long)S.pty_dropped, S.latency_max * 1e6 / CPU_HZ,
            S.frames_sample ? (double)S.latency_sum / (double)S.frames_sample * 1e6 / CPU_HZ : 0,
            (unsigned long long)S.late_frames, S.service_max * 1e6 / CPU_HZ,
            S.service_n ? (double)S.service_sum / (double)S.service_n * 1e6 / CPU_HZ : 0,
            S.read_txn_max * 1e6 / CPU_HZ, (unsigned long long)S.txn_n,
            (double)S.txn_total * 1e6 / CPU_HZ, (unsigned long long)S.dropouts);
    if (o != stdout)
        fclose(o);
    return state == cpu_Crashed ? 3 : 0;
}
