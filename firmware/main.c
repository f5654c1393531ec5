/*
 * main.c - stereopilot motor controller: bytes in on the serial line, PWM out.
 * Initialises, then loops: apply each byte, stop when the host goes quiet, sleep.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

#include "failsafe.h"
#include "motors.h"
#include "protocol.h"
#include "uart.h"

int main(void)
{
    motors_init();
    uart_init();
    failsafe_init();
    sei();

    uint8_t driving = 0;
    set_sleep_mode(SLEEP_MODE_IDLE); /* timers and USART keep running */
    for (;;) {
        uint8_t byte;
        if (uart_take(&byte)) {
            motor_cmd_t cmd = protocol_decode(byte);
            failsafe_feed();
            motors_set(cmd.left, cmd.right);
            driving = 1;
        } else if (driving && failsafe_expired()) {
            motors_stop();
            driving = 0;
        } else {
            /* Sleep until the next interrupt (a byte, or the 1 ms tick). Interrupts are
             * off while checking, and `sei` takes effect only after the next instruction,
             * so a byte arriving between the check and `sleep` still wakes us. */
            cli();
            if (!uart_pending()) {
                sleep_enable();
                sei();
                sleep_cpu();
                sleep_disable();
            }
            sei();
        }
    }
}
