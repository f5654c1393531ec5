/*
 * uart.h - USART0 receive: BAUD 8N1 from board.h, interrupt driven.
 */
#ifndef UART_H
#define UART_H

#include <stdint.h>

/* Sets the baud rate and frame, enables the receiver and its interrupt. */
void uart_init(void);

/* Takes the latest byte received since the last call: 1 and *byte set, or 0.
 * Only the latest byte is kept: the protocol is a state, not a stream, and the
 * host resends it, so an older unread byte is worth nothing. */
uint8_t uart_take(uint8_t *byte);

/* Whether a byte is waiting; call with interrupts disabled to sleep without a race. */
uint8_t uart_pending(void);

#endif
