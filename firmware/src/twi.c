#include "twi.h"

#include <avr/io.h>
#include <util/twi.h>

/* 400 kHz (fast mode) at 8 MHz: SCL = F_CPU / (16 + 2 * TWBR * prescaler). */
#define TWI_HZ 400000UL
/* ~2 ms at 8 MHz: far longer than one byte (22.5 us at 400 kHz), so only a dead bus trips it */
#define TWI_SPINS 4000U

void twi_init(void)
{
    TWSR = 0; /* prescaler 1 */
    TWBR = (uint8_t)((F_CPU / TWI_HZ - 16) / 2);
    TWCR = _BV(TWEN);
}

static uint8_t wait(void)
{
    for (uint16_t i = 0; i < TWI_SPINS; i++)
        if (TWCR & _BV(TWINT))
            return TW_STATUS;
    /* A stuck bus: drop the transfer and re-enable the interface. */
    TWCR = 0;
    TWCR = _BV(TWEN);
    return 0xFF;
}

static void stop(void)
{
    TWCR = _BV(TWINT) | _BV(TWEN) | _BV(TWSTO);
    for (uint16_t i = 0; i < TWI_SPINS && (TWCR & _BV(TWSTO)); i++) {
    }
}

static uint8_t start(uint8_t sla, uint8_t ok_start)
{
    TWCR = _BV(TWINT) | _BV(TWSTA) | _BV(TWEN);
    uint8_t s = wait();
    if (s != ok_start && s != TW_REP_START)
        return s ? s : 0xFE;
    TWDR = sla;
    TWCR = _BV(TWINT) | _BV(TWEN);
    s = wait();
    uint8_t want = (sla & 1) ? TW_MR_SLA_ACK : TW_MT_SLA_ACK;
    return s == want ? 0 : (s ? s : 0xFE);
}

static uint8_t send(uint8_t byte)
{
    TWDR = byte;
    TWCR = _BV(TWINT) | _BV(TWEN);
    uint8_t s = wait();
    return s == TW_MT_DATA_ACK ? 0 : (s ? s : 0xFE);
}

uint8_t twi_write_reg(uint8_t addr, uint8_t reg, uint8_t value)
{
    uint8_t e = start((uint8_t)(addr << 1), TW_START);
    if (!e)
        e = send(reg);
    if (!e)
        e = send(value);
    stop();
    return e;
}

uint8_t twi_read_regs(uint8_t addr, uint8_t reg, uint8_t *out, uint8_t len)
{
    uint8_t e = start((uint8_t)(addr << 1), TW_START);
    if (!e)
        e = send(reg);
    if (!e)
        e = start((uint8_t)((addr << 1) | 1), TW_REP_START);
    for (uint8_t i = 0; !e && i < len; i++) {
        uint8_t last = i + 1 == len;
        /* ACK every byte but the last, which the master NACKs before STOP */
        TWCR = _BV(TWINT) | _BV(TWEN) | (last ? 0 : _BV(TWEA));
        uint8_t s = wait();
        if (s != (last ? TW_MR_DATA_NACK : TW_MR_DATA_ACK)) {
            e = s ? s : 0xFE;
            break;
        }
        out[i] = TWDR;
    }
    stop();
    return e;
}
