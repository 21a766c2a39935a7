/* Blocking TWI (I2C) master for the ATmega328P, every wait bounded. */
#ifndef GAIT_FW_TWI_H
#define GAIT_FW_TWI_H

#include <stdint.h>

void twi_init(void);
/* Return 0 on success, a nonzero TWI status (or 0xFF on a timeout) on failure. */
uint8_t twi_write_reg(uint8_t addr, uint8_t reg, uint8_t value);
uint8_t twi_read_regs(uint8_t addr, uint8_t reg, uint8_t *out, uint8_t len);

#endif
