/*
 * motors.h - two DC motors on an H-bridge: Timer0 PWM for speed, two direction pins each.
 */
#ifndef MOTORS_H
#define MOTORS_H

#include <stdint.h>

/* Direction pins as outputs, low; PWM running at duty 0: both motors stopped. */
void motors_init(void);

/* Speeds -8..7, positive forward (see protocol_duty for the duty). */
void motors_set(int8_t left, int8_t right);

/* Both motors stopped (coast). */
void motors_stop(void);

#endif
