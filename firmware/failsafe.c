/*
 * failsafe.c - milliseconds since the last byte, counted by a Timer2 interrupt.
 * Owns Timer2. Datasheet (ATmega48/88/168): section 17, 8-bit Timer/Counter2.
 *
 * The interrupt only counts; main.c stops the motors. Stopping from the interrupt
 * would race with main's read-modify-write of the direction ports.
 */
#include "failsafe.h"

#if FAILSAFE_MS > 0

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

/* CTC with clk/128: F_CPU / 128 / 1000 counts per millisecond (125 at 16 MHz, exact;
 * 62 at 8 MHz, 0.8% short). */
#define TICK_COUNTS (F_CPU / 128UL / 1000UL)
#if TICK_COUNTS < 2 || TICK_COUNTS > 256
#error "F_CPU gives no 1 ms Timer2 tick with clk/128"
#endif

static volatile uint16_t quiet_ms;

void failsafe_init(void)
{
    quiet_ms = 0;
    OCR2A = (uint8_t)(TICK_COUNTS - 1);
    TCCR2A = _BV(WGM21);             /* CTC, TOP = OCR2A */
    TCCR2B = _BV(CS22) | _BV(CS20);  /* clk/128 */
    TIMSK2 = _BV(OCIE2A);
}

ISR(TIMER2_COMPA_vect)
{
    if (quiet_ms != UINT16_MAX)
        quiet_ms++;
}

void failsafe_feed(void)
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        quiet_ms = 0;
    }
}

uint8_t failsafe_expired(void)
{
    uint16_t ms;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        ms = quiet_ms;
    }
    return ms >= FAILSAFE_MS;
}

#endif
