# Firmware for the sensor unit (ATmega328P at 8 MHz + LSM9DS1), its host tests and the
# simavr harness. `make` builds build/gait-fw.{elf,hex} and prints flash/RAM use;
# `make check` runs the encoder's host tests against protocol/vectors (native gcc only);
# `make sim` builds the simulator harness (needs Debian's libsimavr-dev).
MCU := atmega328p
F_CPU := 8000000UL
BUILD := build
AVR_CC ?= avr-gcc
AVR_OBJCOPY ?= avr-objcopy
AVR_SIZE ?= avr-size
CC ?= cc

WARN := -Wall -Wextra -Werror -Wshadow -Wconversion
SRC := src/main.c src/protocol.c src/twi.c src/uart.c
HDR := $(wildcard src/*.h)
AVR_CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=c11 $(WARN) -Wno-conversion \
	-ffunction-sections -fdata-sections -Wl,--gc-sections

.PHONY: all check sim clean size
all: $(BUILD)/gait-fw.hex size

$(BUILD)/gait-fw.elf: $(SRC) $(HDR) | $(BUILD)
	$(AVR_CC) $(AVR_CFLAGS) $(SRC) -o $@

$(BUILD)/gait-fw.hex: $(BUILD)/gait-fw.elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

# Flash = .text + .data (initial values live in flash); RAM = .data + .bss (the stack comes on top).
size: $(BUILD)/gait-fw.elf
	@$(AVR_SIZE) -A $< | awk '/^\.text/{t=$$2} /^\.data/{d=$$2} /^\.bss/{b=$$2} \
	END{printf "gait-fw: flash %d of 32768 bytes (%.1f %%), RAM %d of 2048 bytes (%.1f %%) before the stack\n", \
	t+d, 100*(t+d)/32768, d+b, 100*(d+b)/2048}' | tee $(BUILD)/size.txt

$(BUILD)/host/test_protocol: test/test_protocol.c src/protocol.c src/protocol.h | $(BUILD)
	mkdir -p $(BUILD)/host
	$(CC) -std=c11 -O1 -g $(WARN) -fsanitize=address,undefined -Isrc test/test_protocol.c src/protocol.c -o $@

check: $(BUILD)/host/test_protocol
	$(BUILD)/host/test_protocol protocol/vectors

$(BUILD)/lsm9ds1-sim: sim/lsm9ds1_sim.c | $(BUILD)
	$(CC) -std=gnu11 -O2 -Wall -Wextra -Werror -I/usr/include/simavr sim/lsm9ds1_sim.c -o $@ -lsimavr -lm

sim: $(BUILD)/lsm9ds1-sim $(BUILD)/gait-fw.elf

$(BUILD):
	mkdir -p $(BUILD)

clean:
	rm -rf $(BUILD)
