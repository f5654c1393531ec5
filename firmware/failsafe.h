/*
 * failsafe.h - stop the motors when the host goes quiet (FAILSAFE_MS in board.h).
 * With FAILSAFE_MS 0 everything here compiles to nothing and Timer2 stays off.
 */
#ifndef FAILSAFE_H
#define FAILSAFE_H

#include <stdint.h>

#include "board.h"

#if FAILSAFE_MS > 65535
#error "FAILSAFE_MS must fit in 16 bits"
#endif

#if FAILSAFE_MS > 0
/* Starts a 1 ms tick on Timer2. */
void failsafe_init(void);
/* A valid byte arrived: restart the count. */
void failsafe_feed(void);
/* Whether FAILSAFE_MS have passed since the last feed (or since init). */
uint8_t failsafe_expired(void);
#else
static inline void failsafe_init(void) {}
static inline void failsafe_feed(void) {}
static inline uint8_t failsafe_expired(void) { return 0; }
#endif

#endif
