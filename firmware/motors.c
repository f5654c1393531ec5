/*
 * motors.c - speed and direction of the two motors. Owns Timer0 (PWM) and the
 * direction pins named in board.h. Datasheet (ATmega48/88/168): section 14,
 * 8-bit Timer/Counter0 with PWM.
 */
#include <avr/io.h>

#include "board.h"
#include "motors.h"
#include "protocol.h"

/* board.h names pins by port letter and bit; these paste them into registers. */
#define CAT_(a, b) a##b
#define CAT(a, b) CAT_(a, b)
#define PIN_PORT(pin) CAT(PORT, CAT(pin, _PORT))
#define PIN_DDR(pin) CAT(DDR, CAT(pin, _PORT))
#define PIN_MASK(pin) _BV(CAT(pin, _BIT))
#define PIN_HIGH(pin) (PIN_PORT(pin) |= PIN_MASK(pin))
#define PIN_LOW(pin) (PIN_PORT(pin) &= (uint8_t)~PIN_MASK(pin))
#define PIN_OUTPUT(pin) (PIN_DDR(pin) |= PIN_MASK(pin))

#define PWM_OCR(ch) CAT(OCR0, ch)
#define PWM_COM1(ch) CAT(CAT(COM0, ch), 1)

/* Sets IN1/IN2 of one motor for the sign of `speed` and its enable duty. The compare
 * register is double-buffered in PWM mode (updated at TOP), so the duty changes on a
 * period boundary without a glitch. */
#define DRIVE(motor, speed)                                                              \
    do {                                                                                 \
        if ((speed) > 0) {                                                               \
            PIN_LOW(motor##_IN2);                                                        \
            PIN_HIGH(motor##_IN1);                                                       \
        } else if ((speed) < 0) {                                                        \
            PIN_LOW(motor##_IN1);                                                        \
            PIN_HIGH(motor##_IN2);                                                       \
        } else {                                                                         \
            PIN_LOW(motor##_IN1);                                                        \
            PIN_LOW(motor##_IN2);                                                        \
        }                                                                                \
        PWM_OCR(motor##_PWM) = protocol_duty(speed);                                     \
    } while (0)

void motors_init(void)
{
    PIN_LOW(LEFT_IN1);
    PIN_LOW(LEFT_IN2);
    PIN_LOW(RIGHT_IN1);
    PIN_LOW(RIGHT_IN2);
    PIN_OUTPUT(LEFT_IN1);
    PIN_OUTPUT(LEFT_IN2);
    PIN_OUTPUT(RIGHT_IN1);
    PIN_OUTPUT(RIGHT_IN2);

    OCR0A = 0;
    OCR0B = 0;
    /* Phase correct PWM, TOP 0xFF (WGM0 = 1), non-inverting on both outputs
     * (COM0x = 2): OCR 0 is constantly low and 255 constantly high, unlike fast PWM,
     * whose OCR 0 still emits a one-tick spike (datasheet 14.7.4). */
    TCCR0A = _BV(COM0A1) | _BV(COM0B1) | _BV(WGM00);
    /* clk/64: F_CPU / 64 / 510 = 490 Hz at 16 MHz, quiet enough for small motors. */
    TCCR0B = _BV(CS01) | _BV(CS00);
    DDRD |= _BV(PD6) | _BV(PD5); /* OC0A, OC0B */
}

void motors_set(int8_t left, int8_t right)
{
    DRIVE(LEFT, left);
    DRIVE(RIGHT, right);
}

void motors_stop(void)
{
    motors_set(0, 0);
}
