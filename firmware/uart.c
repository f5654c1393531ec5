/*
 * uart.c - USART0 receive interrupt and a one-byte mailbox.
 * Owns USART0 and nothing else. Datasheet (ATmega48/88/168): section 19, USART0.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "board.h"
#include "uart.h"

/* Computes UBRRH_VALUE, UBRRL_VALUE and USE_2X from F_CPU and BAUD; warns when the
 * rate error exceeds 2%. */
#include <util/setbaud.h>

static volatile uint8_t rx_byte;
static volatile uint8_t rx_ready;

void uart_init(void)
{
    UBRR0H = UBRRH_VALUE;
    UBRR0L = UBRRL_VALUE;
#if USE_2X
    UCSR0A |= _BV(U2X0);
#else
    UCSR0A &= ~_BV(U2X0);
#endif
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8 data bits, no parity, 1 stop bit */
    UCSR0B = _BV(RXEN0) | _BV(RXCIE0);  /* receive only, interrupt on complete */
}

ISR(USART_RX_vect)
{
    /* The status flags belong to the byte in UDR0 and must be read before it
     * (datasheet 19.7.4). A framing or parity error means line noise: a wrong byte
     * could command a wrong speed, so it is dropped and does not feed the failsafe. */
    uint8_t status = UCSR0A;
    uint8_t byte = UDR0;
    if (status & (_BV(FE0) | _BV(UPE0)))
        return;
    rx_byte = byte;
    rx_ready = 1;
}

uint8_t uart_take(uint8_t *byte)
{
    uint8_t got = 0;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        if (rx_ready) {
            *byte = rx_byte;
            rx_ready = 0;
            got = 1;
        }
    }
    return got;
}

uint8_t uart_pending(void)
{
    return rx_ready;
}
