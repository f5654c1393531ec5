/*
 * board.h - everything about the board in one place: clock, serial line, protocol
 * settings and pin wiring. Change this file (or override on the make command line,
 * e.g. `make DEFS=-DFAILSAFE_MS=0`) for another board; no other file names a pin.
 *
 * Deliberately free of <avr/io.h>: the host-side tests include it too, to learn the
 * clock and which pins to watch.
 *
 * Target: ATmega168 (DIP-28) at 16 MHz from an external crystal, as on the common
 * Arduino-style boards. The original Minyboard's clock is not recorded; if yours runs
 * at 8 MHz (internal RC), set F_CPU to 8000000UL: 9600 baud is still within 0.2%.
 * Pin numbers in comments are DIP-28 package pins (ATmega48/88/168 datasheet, Fig. 1-1).
 */
#ifndef BOARD_H
#define BOARD_H

/* ---- clock and serial line ---- */
#ifndef F_CPU
#define F_CPU 16000000UL
#endif

/* 8 data bits, no parity, 1 stop bit. The host's default (motor::DEFAULT_BAUD). */
#ifndef BAUD
#define BAUD 9600
#endif

/* ---- protocol (docs/protocol.md) ---- */
#define NIBBLE_ORDER_LEFT_RIGHT 0 /* upper nibble = left motor (default) */
#define NIBBLE_ORDER_RIGHT_LEFT 1 /* upper nibble = right motor */
#ifndef NIBBLE_ORDER
#define NIBBLE_ORDER NIBBLE_ORDER_LEFT_RIGHT
#endif

/*
 * Failsafe: both motors stop when no byte has arrived for FAILSAFE_MS milliseconds.
 * The host resends at least every 100 ms. 0 restores the original behaviour (hold the
 * last speed forever). At most 65535.
 */
#ifndef FAILSAFE_MS
#define FAILSAFE_MS 500
#endif

/* ---- wiring: one H-bridge channel per motor (L298N / L293D style) ----
 *
 * Each motor has an enable input driven by PWM (the speed) and two direction inputs:
 * IN1=1 IN2=0 forward, IN1=0 IN2=1 reverse, both 0 with enable 0 = stopped (coast).
 *
 * The PWM outputs are Timer0's compare outputs, fixed by the silicon:
 *   OC0A = PD6 (pin 12), OC0B = PD5 (pin 11).
 * LEFT_PWM / RIGHT_PWM pick which of the two drives which motor (A or B).
 * Direction pins are (port letter, bit) pairs; any free pins will do.
 * PD0 (pin 2) is RXD from the USB-serial adapter's TX; PD1 (pin 3) TXD is unused.
 */
#define LEFT_PWM A /* OC0A, PD6, pin 12 -> left enable (ENA) */
#define RIGHT_PWM B /* OC0B, PD5, pin 11 -> right enable (ENB) */

#define LEFT_IN1_PORT D /* PD7, pin 13 -> IN1 */
#define LEFT_IN1_BIT 7
#define LEFT_IN2_PORT B /* PB0, pin 14 -> IN2 */
#define LEFT_IN2_BIT 0
#define RIGHT_IN1_PORT D /* PD4, pin 6 -> IN3 */
#define RIGHT_IN1_BIT 4
#define RIGHT_IN2_PORT D /* PD3, pin 5 -> IN4 */
#define RIGHT_IN2_BIT 3

#endif
