/*
 * test_protocol.c - protocol.c compiled for the host, checked against the shared vectors
 * (docs/protocol-vectors.csv, also read by crates/motor/tests/vectors.rs).
 *
 *   test_protocol VECTORS.csv
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "protocol.h"

static int passed, failed;

#define CHECK(cond, ...)                                                                 \
    do {                                                                                 \
        if (cond) {                                                                      \
            passed++;                                                                    \
        } else {                                                                         \
            failed++;                                                                    \
            fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__);                         \
            fprintf(stderr, __VA_ARGS__);                                                \
            fputc('\n', stderr);                                                         \
        }                                                                                \
    } while (0)

static int parse_order(const char *s)
{
    if (strcmp(s, "left-right") == 0)
        return NIBBLE_ORDER_LEFT_RIGHT;
    if (strcmp(s, "right-left") == 0)
        return NIBBLE_ORDER_RIGHT_LEFT;
    return -1;
}

static void check_vectors(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        perror(path);
        exit(2);
    }
    char line[256];
    int lineno = 0, header = 0, rows = 0;
    unsigned char seen[2][256] = {{0}};
    while (fgets(line, sizeof line, f)) {
        lineno++;
        line[strcspn(line, "\r\n")] = 0;
        if (line[0] == '#' || line[0] == 0)
            continue;
        if (!header) {
            CHECK(strcmp(line, "byte,order,left,right") == 0, "%s:%d: header %s", path,
                  lineno, line);
            header = 1;
            continue;
        }
        unsigned byte;
        char order_name[32];
        int left, right;
        if (sscanf(line, "0x%x,%31[^,],%d,%d", &byte, order_name, &left, &right) != 4 ||
            byte > 255) {
            CHECK(0, "%s:%d: cannot parse %s", path, lineno, line);
            continue;
        }
        int order = parse_order(order_name);
        if (order < 0) {
            CHECK(0, "%s:%d: unknown order %s", path, lineno, order_name);
            continue;
        }
        rows++;
        CHECK(!seen[order][byte], "%s:%d: 0x%02x %s repeated", path, lineno, byte, order_name);
        seen[order][byte] = 1;
        motor_cmd_t c = protocol_decode_order((uint8_t)byte, (uint8_t)order);
        CHECK(c.left == left && c.right == right,
              "%s:%d: 0x%02x %s: decoded left %d right %d, vector says %d %d", path, lineno,
              byte, order_name, c.left, c.right, left, right);
    }
    fclose(f);
    CHECK(header, "%s: no header", path);
    CHECK(rows == 512, "%s: %d rows, expected 512 (every byte in both orders)", path, rows);
}

static void check_default_order(void)
{
    /* protocol_decode uses this build's NIBBLE_ORDER, board.h's default upper = left. */
    CHECK(NIBBLE_ORDER == NIBBLE_ORDER_LEFT_RIGHT, "default NIBBLE_ORDER is %d", NIBBLE_ORDER);
    for (int b = 0; b < 256; b++) {
        motor_cmd_t a = protocol_decode((uint8_t)b);
        motor_cmd_t e = protocol_decode_order((uint8_t)b, NIBBLE_ORDER_LEFT_RIGHT);
        CHECK(a.left == e.left && a.right == e.right, "protocol_decode(0x%02x)", b);
    }
}

static void check_duty(void)
{
    /* docs/protocol.md: duty = min(|speed|, 7) * 255 / 7, rounded down. */
    for (int s = -8; s <= 7; s++) {
        int m = abs(s) > 7 ? 7 : abs(s);
        int want = m * 255 / 7;
        CHECK(protocol_duty((int8_t)s) == want, "duty(%d) = %d, want %d", s,
              protocol_duty((int8_t)s), want);
    }
    CHECK(protocol_duty(0) == 0, "stopped is duty 0");
    CHECK(protocol_duty(7) == 255 && protocol_duty(-7) == 255 && protocol_duty(-8) == 255,
          "full speed is duty 255 both ways");
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s VECTORS.csv\n", argv[0]);
        return 2;
    }
    check_vectors(argv[1]);
    check_default_order();
    check_duty();
    printf("protocol: %d passed, %d failed\n", passed, failed);
    return failed ? 1 : 0;
}
