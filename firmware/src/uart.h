/* USART0 at 115200 baud 8N1: interrupt-driven transmit ring, received bytes to a callback. */
#ifndef GAIT_FW_UART_H
#define GAIT_FW_UART_H

#include <stdint.h>

void uart_init(void);
/* Queues all len bytes, or none when the ring lacks room (returns 0 then). */
uint8_t uart_write_all(const uint8_t *data, uint8_t len);
/* The oldest byte received and not yet taken, or -1. */
int16_t uart_take_byte(void);

#endif
