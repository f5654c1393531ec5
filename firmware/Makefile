# stereopilot motor controller firmware: ATmega168, avr-gcc + avr-libc.
#
#   make            build build/stereopilot-motor.elf
#   make hex        Intel hex for avrdude
#   make size       flash and RAM use
#   make flash      program the board (PROGRAMMER, AVRDUDE_PORT below; not run in CI)
#   make test       host unit tests, simavr tests, pty end-to-end test
#
# Board settings (clock, baud, pins, NIBBLE_ORDER, FAILSAFE_MS) live in board.h; override
# one for a build with DEFS, e.g. `make DEFS=-DFAILSAFE_MS=0`.

MCU      = atmega168
TARGET   = stereopilot-motor
SOURCES  = main.c uart.c motors.c protocol.c failsafe.c
HEADERS  = board.h uart.h motors.h protocol.h failsafe.h
OBJECTS  = $(SOURCES:%.c=$(BUILD)/%.o)
DEFS     =

# avrdude: e.g. `make flash PROGRAMMER=arduino AVRDUDE_PORT=/dev/ttyUSB0 AVRDUDE_BAUD=19200`
PROGRAMMER   ?= usbasp
AVRDUDE_PORT ?= usb
AVRDUDE_BAUD ?=
AVRDUDE_PART ?= m168

CC      = avr-gcc
OBJCOPY = avr-objcopy
SIZE    = avr-size
AVRDUDE = avrdude
HOSTCC ?= cc

BUILD   = build
VECTORS = ../docs/protocol-vectors.csv

CFLAGS  = -mmcu=$(MCU) -Os -std=gnu99 -Wall -Wextra -Werror -ffunction-sections \
          -fdata-sections $(DEFS)
LDFLAGS = -mmcu=$(MCU) -Wl,--gc-sections

SIM_CFLAGS = -O2 -std=gnu99 -Wall -Wextra -Werror $(shell pkg-config --cflags simavr)
SIM_LIBS   = $(shell pkg-config --libs simavr) -lelf

ELF = $(BUILD)/$(TARGET).elf
# Test builds of the other compile-time settings.
ELF_NOFAILSAFE = $(BUILD)/variant-nofailsafe.elf
ELF_RIGHTLEFT  = $(BUILD)/variant-rightleft.elf

.PHONY: all hex size flash test host-test sim-test e2e-test clean

all: $(ELF)

hex: $(BUILD)/$(TARGET).hex

size: $(ELF)
	$(SIZE) --format=avr --mcu=$(MCU) $<

flash: $(BUILD)/$(TARGET).hex
	$(AVRDUDE) -p $(AVRDUDE_PART) -c $(PROGRAMMER) -P $(AVRDUDE_PORT) \
	  $(if $(AVRDUDE_BAUD),-b $(AVRDUDE_BAUD)) -U flash:w:$<:i

$(BUILD)/%.o: %.c $(HEADERS) | $(BUILD)
	$(CC) $(CFLAGS) -c $< -o $@

$(ELF): $(OBJECTS)
	$(CC) $(LDFLAGS) $^ -o $@

$(BUILD)/%.hex: $(BUILD)/%.elf
	$(OBJCOPY) -O ihex -R .eeprom $< $@

$(ELF_NOFAILSAFE): $(SOURCES) $(HEADERS) | $(BUILD)
	$(CC) $(CFLAGS) -DFAILSAFE_MS=0 $(LDFLAGS) $(SOURCES) -o $@

$(ELF_RIGHTLEFT): $(SOURCES) $(HEADERS) | $(BUILD)
	$(CC) $(CFLAGS) -DNIBBLE_ORDER=NIBBLE_ORDER_RIGHT_LEFT $(LDFLAGS) $(SOURCES) -o $@

$(BUILD):
	mkdir -p $@

# ---- tests ----

test: host-test sim-test e2e-test

# protocol.c compiled for the host, against the shared vectors.
$(BUILD)/test_protocol: test/test_protocol.c protocol.c protocol.h board.h | $(BUILD)
	$(HOSTCC) -O2 -std=c99 -Wall -Wextra -Werror -I. test/test_protocol.c protocol.c -o $@

host-test: $(BUILD)/test_protocol
	$(BUILD)/test_protocol $(VECTORS)

# The simavr harness: runs the real ELF.
$(BUILD)/sim: test/sim.c board.h | $(BUILD)
	$(HOSTCC) $(SIM_CFLAGS) -I. test/sim.c -o $@ $(SIM_LIBS)

sim-test: $(BUILD)/sim $(ELF) $(ELF_NOFAILSAFE) $(ELF_RIGHTLEFT)
	$(BUILD)/sim check $(ELF) $(VECTORS) left-right 500
	$(BUILD)/sim check $(ELF_NOFAILSAFE) $(VECTORS) left-right 0
	$(BUILD)/sim check $(ELF_RIGHTLEFT) $(VECTORS) right-left 500

# Rust SerialSink -> socat pty -> simulated firmware.
e2e-test: $(BUILD)/sim $(ELF) $(ELF_RIGHTLEFT)
	bash test/e2e.sh $(BUILD)/sim $(ELF) left-right
	bash test/e2e.sh $(BUILD)/sim $(ELF_RIGHTLEFT) right-left

clean:
	rm -rf $(BUILD)
