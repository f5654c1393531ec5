/*
 * protocol.h - the one-byte motor protocol (docs/protocol.md): two signed 4-bit speeds.
 * Pure C with no AVR headers, so the host tests compile the same protocol.c.
 */
#ifndef PROTOCOL_H
#define PROTOCOL_H

#include <stdint.h>

#include "board.h"

/* What one byte asks for: a speed per motor, -8..7, positive forward. */
typedef struct {
    int8_t left;
    int8_t right;
} motor_cmd_t;

/* The speeds `byte` sets when the upper nibble is the motor `order` says
 * (NIBBLE_ORDER_LEFT_RIGHT or NIBBLE_ORDER_RIGHT_LEFT). Every byte is valid. */
motor_cmd_t protocol_decode_order(uint8_t byte, uint8_t order);

/* protocol_decode_order with this build's NIBBLE_ORDER. */
static inline motor_cmd_t protocol_decode(uint8_t byte)
{
    return protocol_decode_order(byte, NIBBLE_ORDER);
}

/* PWM compare value (0..255) for a speed's magnitude: |speed| * 255 / 7, rounded down;
 * -8 saturates at full like -7, so full forward and full reverse are equally fast. */
uint8_t protocol_duty(int8_t speed);

#endif
