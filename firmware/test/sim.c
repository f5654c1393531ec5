/*
 * sim.c - runs the real firmware ELF in simavr and checks what it does to the pins.
 *
 *   sim check  ELF VECTORS.csv ORDER FAILSAFE_MS
 *       Every byte of VECTORS in ORDER, injected on the UART, must give the expected
 *       direction pins and PWM compare values; then the failsafe: with FAILSAFE_MS > 0
 *       the motors stop that long after the last byte (in simulated time) and not
 *       before, and regular bytes keep them running; with 0 they never stop.
 *
 *   sim bridge ELF PTY LEFT,RIGHT...
 *       End-to-end: feeds every byte that arrives on the tty PTY into the simulated
 *       UART. The resulting motor states must step through the given LEFT,RIGHT list in
 *       order (repeats of the current state, e.g. keepalive resends, are fine). Prints
 *       "ready" once PTY is open. Simulated time advances only per byte received, so the
 *       result does not depend on how fast the host machine is.
 *
 * What "state" means is read from the chip, never decoded here: the H-bridge direction
 * pins (PORT registers, via simavr's ioport state) and Timer0's compare registers. The
 * expected duty is computed from docs/protocol.md's rule, |speed| * 255 / 7 with -8 as -7.
 * Pins come from ../board.h, the same header the firmware is built with.
 */
#define _DEFAULT_SOURCE /* cfmakeraw */

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"

#include "board.h"

#define STR_(x) #x
#define STR(x) STR_(x)
#define PORT_LETTER(p) (STR(p)[0])

/* Data-space addresses, ATmega48/88/168 datasheet, "Register Summary". */
#define ADDR_TCCR0A 0x44
#define ADDR_TCCR0B 0x45
#define ADDR_OCR0A 0x47
#define ADDR_OCR0B 0x48
#define ADDR_DDRD 0x2A
#define TCCR0A_COM0A1 (1 << 7)
#define TCCR0A_COM0B1 (1 << 5)
#define TCCR0A_WGM00 (1 << 0)

static int passed, failed;
static avr_t *avr;
static avr_irq_t *uart_in;

static void fail(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "FAIL: ");
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    failed++;
}

static void die(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fprintf(stderr, "sim: ");
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
    exit(2);
}

/* Simulated time must not wait for the wall clock: simavr's default sleep callback
 * usleeps while the core sleeps. */
static void no_sleep(avr_t *a, avr_cycle_count_t how_long)
{
    (void)a;
    (void)how_long;
}

static double now_ms(void)
{
    return (double)avr->cycle * 1000.0 / (double)F_CPU;
}

static void run_ms(double ms)
{
    avr_cycle_count_t end = avr->cycle + (avr_cycle_count_t)(ms * (double)F_CPU / 1000.0);
    while (avr->cycle < end) {
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed)
            die("firmware stopped (state %d) at %.3f ms", state, now_ms());
    }
}

static void boot(const char *elf)
{
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(elf, &fw) != 0)
        die("cannot read %s", elf);
    avr = avr_make_mcu_by_name("atmega168");
    if (!avr)
        die("simavr has no atmega168");
    avr_init(avr);
    avr->log = LOG_ERROR;
    fw.frequency = F_CPU;
    avr_load_firmware(avr, &fw);
    avr->sleep = no_sleep;

    uint32_t flags = 0;
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    if (!uart_in)
        die("no UART0 input IRQ");
    /* Past init: the receiver drops bytes until the firmware enables it. */
    run_ms(5);
}

/* A byte on the wire, then long enough for it to arrive (about 1.1 ms at 9600 baud)
 * and be applied. */
static void send_byte(uint8_t b)
{
    avr_raise_irq(uart_in, b);
    run_ms(3);
}

static avr_ioport_state_t port_state(char letter)
{
    avr_ioport_state_t st;
    memset(&st, 0, sizeof st);
    if (avr_ioctl(avr, AVR_IOCTL_IOPORT_GETSTATE(letter), &st) != 0)
        die("no port %c", letter);
    return st;
}

static int pin_high(char letter, int bit)
{
    return (port_state(letter).port >> bit) & 1;
}

static int pin_output(char letter, int bit)
{
    return (port_state(letter).ddr >> bit) & 1;
}

typedef struct {
    int in1, in2; /* direction pins */
    int ocr;      /* PWM compare value */
} motor_state_t;

static motor_state_t read_left(void)
{
    motor_state_t m;
    m.in1 = pin_high(PORT_LETTER(LEFT_IN1_PORT), LEFT_IN1_BIT);
    m.in2 = pin_high(PORT_LETTER(LEFT_IN2_PORT), LEFT_IN2_BIT);
    m.ocr = avr->data[PORT_LETTER(LEFT_PWM) == 'A' ? ADDR_OCR0A : ADDR_OCR0B];
    return m;
}

static motor_state_t read_right(void)
{
    motor_state_t m;
    m.in1 = pin_high(PORT_LETTER(RIGHT_IN1_PORT), RIGHT_IN1_BIT);
    m.in2 = pin_high(PORT_LETTER(RIGHT_IN2_PORT), RIGHT_IN2_BIT);
    m.ocr = avr->data[PORT_LETTER(RIGHT_PWM) == 'A' ? ADDR_OCR0A : ADDR_OCR0B];
    return m;
}

/* What a motor at `speed` must look like: forward IN1, reverse IN2, stopped neither. */
static motor_state_t expected(int speed)
{
    motor_state_t m;
    int mag = speed < 0 ? -speed : speed;
    if (mag > 7)
        mag = 7;
    m.in1 = speed > 0;
    m.in2 = speed < 0;
    m.ocr = mag * 255 / 7;
    return m;
}

static int same(motor_state_t a, motor_state_t b)
{
    return a.in1 == b.in1 && a.in2 == b.in2 && a.ocr == b.ocr;
}

/* Whether the chip is in the state for (left, right); describes a mismatch in `why`. */
static int state_is(int left, int right, char *why, size_t n)
{
    motor_state_t l = read_left(), r = read_right();
    motor_state_t el = expected(left), er = expected(right);
    if (same(l, el) && same(r, er))
        return 1;
    snprintf(why, n,
             "want left %+d (in1 %d in2 %d ocr %d) right %+d (in1 %d in2 %d ocr %d), "
             "chip has left in1 %d in2 %d ocr %d, right in1 %d in2 %d ocr %d",
             left, el.in1, el.in2, el.ocr, right, er.in1, er.in2, er.ocr, l.in1, l.in2, l.ocr,
             r.in1, r.in2, r.ocr);
    return 0;
}

static void expect_state(int left, int right, const char *what)
{
    char why[400];
    if (state_is(left, right, why, sizeof why))
        passed++;
    else
        fail("%s at %.1f ms: %s", what, now_ms(), why);
}

/* Outputs configured and Timer0 producing PWM on both channels. */
static void check_setup(void)
{
    struct {
        char port;
        int bit;
        const char *name;
    } pins[] = {
        {PORT_LETTER(LEFT_IN1_PORT), LEFT_IN1_BIT, "LEFT_IN1"},
        {PORT_LETTER(LEFT_IN2_PORT), LEFT_IN2_BIT, "LEFT_IN2"},
        {PORT_LETTER(RIGHT_IN1_PORT), RIGHT_IN1_BIT, "RIGHT_IN1"},
        {PORT_LETTER(RIGHT_IN2_PORT), RIGHT_IN2_BIT, "RIGHT_IN2"},
        {'D', 6, "OC0A (PD6)"},
        {'D', 5, "OC0B (PD5)"},
    };
    for (size_t i = 0; i < sizeof pins / sizeof pins[0]; i++) {
        if (pin_output(pins[i].port, pins[i].bit))
            passed++;
        else
            fail("%s (P%c%d) is not an output", pins[i].name, pins[i].port, pins[i].bit);
    }
    uint8_t a = avr->data[ADDR_TCCR0A], b = avr->data[ADDR_TCCR0B];
    if ((a & (TCCR0A_COM0A1 | TCCR0A_COM0B1 | TCCR0A_WGM00)) ==
            (TCCR0A_COM0A1 | TCCR0A_COM0B1 | TCCR0A_WGM00) &&
        (b & 0x07) != 0)
        passed++;
    else
        fail("Timer0 not in phase correct PWM with both outputs on: TCCR0A %02x TCCR0B %02x",
             a, b);
    expect_state(0, 0, "after reset");
}

static int parse_order(const char *s)
{
    if (strcmp(s, "left-right") == 0)
        return NIBBLE_ORDER_LEFT_RIGHT;
    if (strcmp(s, "right-left") == 0)
        return NIBBLE_ORDER_RIGHT_LEFT;
    die("unknown order %s", s);
    return -1;
}

/* Every vector row of `order`: inject the byte, compare the pins. */
static void check_vectors(const char *path, const char *order)
{
    FILE *f = fopen(path, "r");
    if (!f)
        die("%s: %s", path, strerror(errno));
    char line[256];
    int rows = 0;
    while (fgets(line, sizeof line, f)) {
        unsigned byte;
        char name[32];
        int left, right;
        if (sscanf(line, "0x%x,%31[^,],%d,%d", &byte, name, &left, &right) != 4)
            continue; /* comments and the header */
        if (strcmp(name, order) != 0)
            continue;
        rows++;
        send_byte((uint8_t)byte);
        char what[64];
        snprintf(what, sizeof what, "byte 0x%02x (%s)", byte, order);
        expect_state(left, right, what);
    }
    fclose(f);
    if (rows != 256)
        fail("%s: %d rows for %s, expected 256", path, rows, order);
}

static void check_failsafe(int failsafe_ms)
{
    /* 0x77 / 0x5D: both motors forward in either order; distinct from stop. */
    send_byte(0x77);
    double sent = now_ms() - 3; /* send_byte ran 3 ms past the injection */
    if (failsafe_ms == 0) {
        run_ms(3000);
        expect_state(7, 7, "FAILSAFE_MS 0: still driving 3 s after the last byte");
        return;
    }
    /* Still driving a little before the deadline, stopped a little after it. The margin
     * covers the byte's time on the wire and the 1 ms tick. */
    run_ms(sent + failsafe_ms - 10 - now_ms());
    expect_state(7, 7, "just before the failsafe deadline");
    run_ms(20);
    expect_state(0, 0, "just after the failsafe deadline");
    /* A byte brings it back... */
    send_byte(0x77);
    expect_state(7, 7, "first byte after the failsafe");
    /* ...and bytes every 200 ms (slower than the host's 100 ms, faster than the
     * failsafe) keep it running for 3 s. */
    for (int i = 0; i < 15; i++) {
        run_ms(197);
        expect_state(7, 7, "regular bytes keep the motors running");
        send_byte(0x77);
    }
    /* A framing-clean stop byte stops at once, without waiting for the failsafe. */
    send_byte(0x00);
    expect_state(0, 0, "stop byte");
}

static int cmd_check(int argc, char **argv)
{
    if (argc != 6)
        die("usage: sim check ELF VECTORS.csv ORDER FAILSAFE_MS");
    const char *elf = argv[2], *vectors = argv[3], *order = argv[4];
    int failsafe_ms = atoi(argv[5]);
    parse_order(order);
    boot(elf);
    check_setup();
    check_vectors(vectors, order);
    check_failsafe(failsafe_ms);
    printf("simavr %s: %d passed, %d failed\n", elf, passed, failed);
    return failed ? 1 : 0;
}

static double wall_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec / 1e9;
}

static int cmd_bridge(int argc, char **argv)
{
    if (argc < 5)
        die("usage: sim bridge ELF PTY LEFT,RIGHT...");
    const char *elf = argv[2], *pty = argv[3];
    int n = argc - 4;
    int *want_l = calloc((size_t)n, sizeof(int)), *want_r = calloc((size_t)n, sizeof(int));
    for (int i = 0; i < n; i++)
        if (sscanf(argv[4 + i], "%d,%d", &want_l[i], &want_r[i]) != 2)
            die("%s is not LEFT,RIGHT", argv[4 + i]);

    boot(elf);
    check_setup();

    int fd = open(pty, O_RDWR | O_NOCTTY);
    if (fd < 0)
        die("open %s: %s", pty, strerror(errno));
    struct termios tio;
    if (tcgetattr(fd, &tio) == 0) {
        cfmakeraw(&tio);
        tcsetattr(fd, TCSANOW, &tio);
    }
    printf("ready\n");
    fflush(stdout);

    /* The state before the next expected one; the firmware boots stopped. */
    int cur_l = 0, cur_r = 0, next = 0, bytes = 0;
    double deadline = wall_s() + 60;
    while (next < n) {
        double left = deadline - wall_s();
        if (left <= 0) {
            fail("timed out after %d bytes, waiting for state %d of %d (%+d,%+d)", bytes,
                 next + 1, n, want_l[next], want_r[next]);
            break;
        }
        struct pollfd p = {.fd = fd, .events = POLLIN};
        int r = poll(&p, 1, (int)(left * 1000) + 1);
        if (r < 0 && errno == EINTR)
            continue;
        if (r <= 0)
            continue;
        uint8_t buf[64];
        ssize_t got = read(fd, buf, sizeof buf);
        if (got < 0 && (errno == EINTR || errno == EAGAIN))
            continue;
        if (got <= 0) {
            fail("%s closed after %d bytes", pty, bytes);
            break;
        }
        for (ssize_t i = 0; i < got && next < n; i++) {
            bytes++;
            send_byte(buf[i]);
            char why[400], why_cur[400];
            if (state_is(want_l[next], want_r[next], why, sizeof why)) {
                printf("byte %d 0x%02x: state %d of %d, left %+d right %+d (ocr %d, %d)\n",
                       bytes, buf[i], next + 1, n, want_l[next], want_r[next],
                       read_left().ocr, read_right().ocr);
                passed++;
                cur_l = want_l[next];
                cur_r = want_r[next];
                next++;
            } else if (!state_is(cur_l, cur_r, why_cur, sizeof why_cur)) {
                fail("byte %d 0x%02x gave neither state %d (%+d,%+d) nor the current "
                     "(%+d,%+d): %s",
                     bytes, buf[i], next + 1, want_l[next], want_r[next], cur_l, cur_r, why);
                next = n;
            }
        }
    }
    close(fd);
    printf("e2e %s: %d passed, %d failed (%d bytes)\n", elf, passed, failed, bytes);
    return failed ? 1 : 0;
}

int main(int argc, char **argv)
{
    setvbuf(stdout, NULL, _IOLBF, 0);
    if (argc >= 2 && strcmp(argv[1], "check") == 0)
        return cmd_check(argc, argv);
    if (argc >= 2 && strcmp(argv[1], "bridge") == 0)
        return cmd_bridge(argc, argv);
    die("usage: sim check ELF VECTORS ORDER FAILSAFE_MS | sim bridge ELF PTY LEFT,RIGHT...");
    return 2;
}
