#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>

#define BAUD 115200UL
/* Double speed (U2X0): UBRR = F_CPU / (8 * BAUD) - 1 = 7.68 -> 8 at 8 MHz, i.e. 111 111 baud
 * (-3.5 %), as the Arduino core does on the 8 MHz Pro Mini; within the HC-05's tolerance. */
#define UBRR_VALUE ((F_CPU + 4 * BAUD) / (8 * BAUD) - 1)

/* 128 bytes: four frames with magnetometer and temperature, so the ring absorbs one late
 * sample without dropping. Power of two, indices wrap with the mask. */
#define TX_SIZE 128
#define TX_MASK (TX_SIZE - 1)

static uint8_t tx_ring[TX_SIZE];
static volatile uint8_t tx_head;
static volatile uint8_t tx_tail;
/* Commands arrive back to back (the host sends `i` then `s`): keep a few. */
#define RX_SIZE 8
#define RX_MASK (RX_SIZE - 1)
static uint8_t rx_ring[RX_SIZE];
static volatile uint8_t rx_head;
static volatile uint8_t rx_tail;

void uart_init(void)
{
    UCSR0A = _BV(U2X0); /* before UBRR: simavr derives its byte time when UBRR is written */
    UBRR0H = (uint8_t)(UBRR_VALUE >> 8);
    UBRR0L = (uint8_t)UBRR_VALUE;
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

uint8_t uart_write_all(const uint8_t *data, uint8_t len)
{
    uint8_t head = tx_head;
    uint8_t used = (uint8_t)(head - tx_tail) & TX_MASK;
    if ((uint8_t)(TX_SIZE - 1 - used) < len)
        return 0;
    for (uint8_t i = 0; i < len; i++) {
        tx_ring[head] = data[i];
        head = (head + 1) & TX_MASK;
    }
    tx_head = head;
    UCSR0B |= _BV(UDRIE0);
    return 1;
}

int16_t uart_take_byte(void)
{
    uint8_t tail = rx_tail;
    if (tail == rx_head)
        return -1;
    uint8_t b = rx_ring[tail];
    rx_tail = (tail + 1) & RX_MASK;
    return b;
}

ISR(USART_RX_vect)
{
    uint8_t b = UDR0;
    uint8_t next = (rx_head + 1) & RX_MASK;
    if (next != rx_tail) { /* a full ring drops the byte: commands are idempotent */
        rx_ring[rx_head] = b;
        rx_head = next;
    }
}

ISR(USART_UDRE_vect)
{
    uint8_t tail = tx_tail;
    if (tail == tx_head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_ring[tail];
    tx_tail = (tail + 1) & TX_MASK;
}
