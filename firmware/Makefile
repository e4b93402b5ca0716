# Kilobot programs for the ATmega328P (avr-gcc; Debian: gcc-avr avr-libc binutils-avr).
#
#   make KILOLIB=/path/to/kilolib   every program's Intel-HEX image in $(BUILD)/, linked with
#                                   the kilolib checkout's build/kilolib.a (built when missing)
#   make check                      compile every program for the ATmega328P against
#                                   include/kilolib.h (objects only, no kilolib needed)
#
# The same sources run in the simulator through sim_backend/native.

PROGRAMS := pvm cpvm s_cpvm cs_cpvm rw_pvm calibration survey placement hello
BUILD ?= build
CC := avr-gcc
OBJCOPY := avr-objcopy
CFLAGS := -mmcu=atmega328p -DF_CPU=8000000UL -Os -std=gnu99 -Wall -Wextra \
          -funsigned-char -funsigned-bitfields -fpack-struct -fshort-enums -MMD -MP \
          -Werror=implicit-function-declaration
FLASH_SECTIONS := -R .eeprom -R .fuse -R .lock -R .signature
KILOLIB_A = $(KILOLIB)/build/kilolib.a
CHECK_OBJECTS := $(PROGRAMS:%=$(BUILD)/check/%.o)
HEX := $(PROGRAMS:%=$(BUILD)/%.hex)

.PHONY: all check clean toolchain
.SECONDARY:

ifeq ($(strip $(KILOLIB)),)
all:
	@echo "firmware: KILOLIB is not set: make KILOLIB=/path/to/kilolib builds the images; make check compile-checks without it" >&2; exit 2
else
all: toolchain $(HEX)
endif

check: toolchain $(CHECK_OBJECTS)
	@echo "firmware: $(words $(CHECK_OBJECTS)) programs compile for the ATmega328P"

toolchain:
	@command -v $(CC) >/dev/null || { echo "firmware: $(CC) not found; install gcc-avr avr-libc binutils-avr" >&2; exit 1; }

$(BUILD)/check/%.o: %.c | $(BUILD)/check
	$(CC) $(CFLAGS) -Iinclude -c $< -o $@

$(BUILD)/%.elf: %.c $(KILOLIB_A) | $(BUILD)
	$(CC) $(CFLAGS) -I$(KILOLIB) -Iinclude $< $(KILOLIB_A) -o $@

$(BUILD)/%.hex: $(BUILD)/%.elf
	$(OBJCOPY) -O ihex $(FLASH_SECTIONS) $< $@

$(KILOLIB_A):
	$(MAKE) -C $(KILOLIB) build/kilolib.a

$(BUILD) $(BUILD)/check:
	mkdir -p $@

clean:
	rm -rf $(BUILD)

-include $(CHECK_OBJECTS:.o=.d) $(HEX:.hex=.d)
