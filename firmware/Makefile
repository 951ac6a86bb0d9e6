# Native builds of the firmware core (gcc or clang); the Arduino sketch is built by the Arduino tools.
CC ?= gcc
CFLAGS ?= -std=c99 -O2 -Wall -Wextra -pedantic -Werror
BUILD ?= build

all: $(BUILD)/softarm_fw_native $(BUILD)/libsoftarm_fw.so

$(BUILD):
	mkdir -p $(BUILD)

$(BUILD)/softarm_fw_native: core/softarm_protocol.c native/sa_native.c native/main.c | $(BUILD)
	$(CC) $(CFLAGS) -o $@ $^

$(BUILD)/libsoftarm_fw.so: core/softarm_protocol.c native/sa_native.c | $(BUILD)
	$(CC) $(CFLAGS) -shared -fPIC -o $@ $^

clean:
	rm -rf $(BUILD)

.PHONY: all clean
