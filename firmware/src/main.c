/* gait-fw: the sensor unit (thesis appendix A, rewritten on avr-libc). ATmega328P at 8 MHz
 * (Arduino Pro Mini 3.3 V), LSM9DS1 on I2C at 400 kHz, HC-05 on the UART at 115200 baud.
 *
 * The sensor is read at every data-ready, streaming or not, so the sample counter is the
 * device's clock (sample n was measured at n / 238 Hz); frames go out only between `s` and
 * `x`. A sample the firmware could not read or send still advances the counter, and the next
 * frame carries the overrun flag, so the host counts every loss. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/delay.h>

#include "lsm9ds1.h"
#include "protocol.h"
#include "twi.h"
#include "uart.h"

#define FIRMWARE_VERSION "gait-fw 1.0.0"

/* Data-ready lines, active low: INT1 (accelerometer) on D9 = PB1, INT2 (gyroscope) on D8 = PB0. */
#define DRDY_XL _BV(PB1)
#define DRDY_G _BV(PB0)

/* Timer 1 free-running at F_CPU / 64 = 125 kHz (8 us per tick; wraps every 524 ms). */
#define TICKS_PER_S (F_CPU / 64)
/* No data-ready for 100 ms: the sensor is gone or lost its configuration; set it up again. */
#define DRDY_TIMEOUT_TICKS (TICKS_PER_S / 10)
#define TEMPERATURE_EVERY 238 /* once per second */
#define RETRY_TICKS (TICKS_PER_S / 10)
#define NOT_READY_LIMIT 8 /* data-ready lines low without data: the sensor was reset */
#define BUS_ERROR_LIMIT 3

static uint8_t sensor_ok;
static uint8_t mag_ok;
static uint8_t streaming;

static uint8_t configure_ag(void)
{
    static const uint8_t regs[][2] = {
        {CTRL_REG1_G, CFG_CTRL_REG1_G},   {CTRL_REG2_G, CFG_CTRL_REG2_G},
        {CTRL_REG3_G, 0x00},              {CTRL_REG4, 0x38},
        {CTRL_REG5_XL, 0x38},             {CTRL_REG6_XL, CFG_CTRL_REG6_XL},
        {CTRL_REG7_XL, CFG_CTRL_REG7_XL}, {CTRL_REG8, CFG_CTRL_REG8},
        {INT1_CTRL, CFG_INT1_CTRL},       {INT2_CTRL, CFG_INT2_CTRL},
    };
    uint8_t v = 0;
    if (twi_read_regs(LSM9DS1_AG_ADDR, WHO_AM_I, &v, 1) || v != WHO_AM_I_AG_VALUE)
        return 0;
    if (twi_write_reg(LSM9DS1_AG_ADDR, CTRL_REG8, CTRL_REG8_SW_RESET))
        return 0;
    _delay_ms(10);
    for (uint8_t i = 0; i < sizeof regs / sizeof regs[0]; i++)
        if (twi_write_reg(LSM9DS1_AG_ADDR, regs[i][0], regs[i][1]))
            return 0;
    /* Read back what sets rate and ranges: a half-configured sensor must not stream. */
    uint8_t g = 0, xl = 0;
    if (twi_read_regs(LSM9DS1_AG_ADDR, CTRL_REG1_G, &g, 1) ||
        twi_read_regs(LSM9DS1_AG_ADDR, CTRL_REG6_XL, &xl, 1))
        return 0;
    return g == CFG_CTRL_REG1_G && xl == CFG_CTRL_REG6_XL;
}

static uint8_t configure_mag(void)
{
    static const uint8_t regs[][2] = {
        {CTRL_REG1_M, CFG_CTRL_REG1_M}, {CTRL_REG2_M, CFG_CTRL_REG2_M},
        {CTRL_REG4_M, CFG_CTRL_REG4_M}, {CTRL_REG5_M, CFG_CTRL_REG5_M},
        {CTRL_REG3_M, CFG_CTRL_REG3_M}, /* last: starts the conversions */
    };
    uint8_t v = 0;
    if (twi_read_regs(LSM9DS1_M_ADDR, WHO_AM_I_M, &v, 1) || v != WHO_AM_I_M_VALUE)
        return 0; /* the magnetometer is optional */
    for (uint8_t i = 0; i < sizeof regs / sizeof regs[0]; i++)
        if (twi_write_reg(LSM9DS1_M_ADDR, regs[i][0], regs[i][1]))
            return 0;
    return 1;
}

static void send_device_info(void)
{
    struct device_info d = {
        .sensor = sensor_ok ? SENSOR_LSM9DS1 : SENSOR_NONE,
        .acc_range_g = CFG_ACC_RANGE_G,
        .gyr_range_dps = CFG_GYR_RANGE_DPS,
        .mag_range_gauss = mag_ok ? CFG_MAG_RANGE_GAUSS : 0,
        .odr_decihz = CFG_ODR_DECIHZ,
        .mag_odr_decihz = mag_ok ? CFG_MAG_ODR_DECIHZ : 0,
        .firmware = FIRMWARE_VERSION,
    };
    uint8_t frame[FRAME_MAX];
    uint8_t n = frame_device_info(&d, frame);
    /* The ring drains at ~11 bytes/ms; wait for room rather than lose the answer. */
    while (!uart_write_all(frame, n)) {
    }
}

static void handle_command(uint8_t c)
{
    switch (c) {
    case 's':
        send_device_info();
        streaming = 1;
        break;
    case 'x':
        streaming = 0;
        break;
    case 'i':
        send_device_info();
        break;
    default:
        break; /* PROTOCOL.md: any other byte is ignored */
    }
}

static int16_t le16(const uint8_t *p)
{
    return (int16_t)((uint16_t)p[0] | ((uint16_t)p[1] << 8));
}

enum read_result { READ_OK, READ_BUS_ERROR, READ_NOT_READY };

/* Reads one sample. READ_NOT_READY: the lines said data-ready but STATUS_REG did not (a sensor
 * that lost its configuration drives its interrupt lines low, active-high by default). */
static enum read_result read_sample(struct sample *s, uint8_t want_temperature)
{
    /* OUT_TEMP_L .. OUT_Z_H_G (0x15..0x1D) in one burst: temperature, status, gyroscope. */
    uint8_t g[9];
    uint8_t a[6];
    if (twi_read_regs(LSM9DS1_AG_ADDR, OUT_TEMP_L, g, sizeof g))
        return READ_BUS_ERROR;
    if ((g[2] & (STATUS_XLDA | STATUS_GDA)) != (STATUS_XLDA | STATUS_GDA))
        return READ_NOT_READY;
    if (twi_read_regs(LSM9DS1_AG_ADDR, OUT_X_L_XL, a, sizeof a))
        return READ_BUS_ERROR;
    for (uint8_t i = 0; i < 3; i++) {
        s->acc[i] = le16(a + 2 * i);
        s->gyr[i] = le16(g + 3 + 2 * i);
    }
    s->flags = 0;
    if (want_temperature) {
        s->temperature = le16(g);
        s->flags |= SAMPLE_HAS_TEMPERATURE;
    }
    if (mag_ok) {
        uint8_t status = 0;
        uint8_t m[6];
        if (!twi_read_regs(LSM9DS1_M_ADDR, STATUS_REG_M, &status, 1) &&
            (status & STATUS_M_ZYXDA) &&
            !twi_read_regs(LSM9DS1_M_ADDR, OUT_X_L_M | M_AUTO_INCREMENT, m, sizeof m)) {
            for (uint8_t i = 0; i < 3; i++)
                s->mag[i] = le16(m + 2 * i);
            s->flags |= SAMPLE_HAS_MAG;
        }
    }
    return READ_OK;
}

/* Sample periods in `ticks` of timer 1, rounded; exact for gaps of any length. */
static uint32_t periods_in(uint32_t ticks)
{
    const uint32_t odr = CFG_ODR_DECIHZ / 10;
    return ticks / TICKS_PER_S * odr + ((ticks % TICKS_PER_S) * odr + TICKS_PER_S / 2) / TICKS_PER_S;
}

int main(void)
{
    DDRB &= (uint8_t)~(DRDY_XL | DRDY_G);
    PORTB |= DRDY_XL | DRDY_G; /* pull-ups, as the thesis's INPUT_PULLUP */
    TCCR1A = 0;
    TCCR1B = _BV(CS11) | _BV(CS10); /* clk/64 */
    uart_init();
    twi_init();
    sei();
    _delay_ms(20); /* LSM9DS1 boot time */

    uint16_t counter = 0;
    uint8_t overrun = 0;
    uint8_t have_last = 0;
    uint16_t last_poll = TCNT1;
    uint32_t since_sample = 0; /* timer ticks since the last sample read */
    uint32_t idle = 0;         /* ticks without data-ready */
    uint32_t since_setup = RETRY_TICKS;
    uint8_t not_ready = 0, bus_errors = 0;
    uint8_t temperature_in = 0;
    struct sample s;

    for (;;) {
        int16_t c;
        while ((c = uart_take_byte()) >= 0)
            handle_command((uint8_t)c);

        uint16_t now = TCNT1;
        uint16_t dt = (uint16_t)(now - last_poll);
        last_poll = now;
        since_sample += dt;
        idle += dt;
        since_setup += dt;
        /* A sensor that stopped (no data-ready for 100 ms), lost its configuration (lines low
         * without data) or left the bus is set up again, every 100 ms until it answers. */
        if (sensor_ok && (idle > DRDY_TIMEOUT_TICKS || not_ready > NOT_READY_LIMIT ||
                          bus_errors > BUS_ERROR_LIMIT))
            sensor_ok = 0;
        if (!sensor_ok) {
            if (since_setup >= RETRY_TICKS) {
                sensor_ok = configure_ag();
                mag_ok = sensor_ok && configure_mag();
                if (sensor_ok && streaming)
                    send_device_info(); /* the host learns the sensor (and magnetometer) is back */
                /* last_poll stays: the next loop adds the set-up time to since_sample */
                since_setup = idle = 0;
                not_ready = bus_errors = 0;
            }
            continue;
        }
        if (PINB & (DRDY_XL | DRDY_G))
            continue; /* both lines low = both sensors have a new sample */

        uint8_t want_temperature = temperature_in == 0;
        enum read_result r = read_sample(&s, want_temperature);
        if (r == READ_NOT_READY) {
            not_ready++;
            continue;
        }
        if (r == READ_BUS_ERROR) {
            bus_errors++;
            overrun = 1; /* the sample is lost; the next one's time says how many */
            continue;
        }
        not_ready = bus_errors = 0;
        idle = 0;
        temperature_in = want_temperature ? TEMPERATURE_EVERY - 1 : temperature_in - 1;

        /* The counter is the device's clock: samples the sensor made since the last read, from
         * timer 1 (8 us resolution). More than one means some were overwritten or lost (a bus
         * error, the sensor gone for a while). */
        if (have_last) {
            uint32_t periods = periods_in(since_sample);
            if (periods > 1) {
                counter += (uint16_t)(periods - 1);
                overrun = 1;
            }
        }
        have_last = 1;
        since_sample = 0;

        s.counter = counter;
        if (overrun)
            s.flags |= SAMPLE_OVERRUN;
        if (streaming) {
            uint8_t frame[FRAME_MAX];
            uint8_t n = frame_sample(&s, frame);
            overrun = !uart_write_all(frame, n);
        } else {
            overrun = 0;
        }
        counter++;
    }
}
