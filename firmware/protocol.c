/*
 * protocol.c - decoding the motor byte; see protocol.h and docs/protocol.md.
 */
#include "protocol.h"

/* A nibble as a two's complement number: 0..7 as is, 8..15 as -8..-1. Written without
 * shifting a negative value right, which C leaves implementation-defined. */
static int8_t nibble_speed(uint8_t nibble)
{
    nibble &= 0x0F;
    return nibble >= 8 ? (int8_t)(nibble - 16) : (int8_t)nibble;
}

motor_cmd_t protocol_decode_order(uint8_t byte, uint8_t order)
{
    int8_t hi = nibble_speed(byte >> 4);
    int8_t lo = nibble_speed(byte);
    motor_cmd_t cmd;
    if (order == NIBBLE_ORDER_RIGHT_LEFT) {
        cmd.left = lo;
        cmd.right = hi;
    } else {
        cmd.left = hi;
        cmd.right = lo;
    }
    return cmd;
}

/* |speed| * 255 / 7 for 0..7; a table, not a division, on a chip without a divider. */
static const uint8_t duty_of_magnitude[8] = {0, 36, 72, 109, 145, 182, 218, 255};

uint8_t protocol_duty(int8_t speed)
{
    uint8_t m = speed < 0 ? (uint8_t)(-speed) : (uint8_t)speed;
    return duty_of_magnitude[m > 7 ? 7 : m];
}
