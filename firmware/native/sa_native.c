/* Native board port and the C interface the Python tests and the emulator load (ctypes). */
#include "sa_native.h"

#include <stdlib.h>
#include <string.h>

static void set_pressure(void *ctx, uint8_t chamber, uint16_t mbar)
{
    ((sa_native *)ctx)->outputs[chamber] = mbar;
}

static void vent(void *ctx)
{
    sa_native *board = ctx;
    memset(board->outputs, 0, sizeof board->outputs);
    board->vents++;
}

static uint32_t millis(void *ctx)
{
    return ((sa_native *)ctx)->now_ms;
}

static void write_bytes(void *ctx, const uint8_t *data, size_t length)
{
    sa_native *board = ctx;
    size_t room = sizeof board->out - board->out_length;
    size_t n = length < room ? length : room;
    memcpy(board->out + board->out_length, data, n);
    board->out_length += n;
    board->out_dropped += length - n;
}

static int read_pressure(void *ctx, uint8_t chamber, uint16_t *mbar)
{
    sa_native *board = ctx;
    *mbar = board->measured[chamber] < 0 ? board->outputs[chamber] : (uint16_t)board->measured[chamber];
    return 0;
}

void sa_native_init(sa_native *board, uint16_t p_max_mbar, uint16_t watchdog_ms, uint8_t corrupt_limit,
                    int sensors)
{
    sa_hal hal;
    uint8_t ch;
    memset(board, 0, sizeof *board);
    for (ch = 0; ch < SA_CHANNELS; ++ch)
        board->measured[ch] = -1;
    hal.set_pressure = set_pressure;
    hal.vent = vent;
    hal.read_pressure = sensors ? read_pressure : NULL;
    hal.millis = millis;
    hal.write = write_bytes;
    hal.ctx = board;
    sa_init(&board->device, &hal, p_max_mbar, watchdog_ms);
    board->device.corrupt_limit = corrupt_limit;
}

/* -- the ctypes interface (softarm.emulator.native_firmware) -------------------- */

sa_native *sa_lib_new(uint16_t p_max_mbar, uint16_t watchdog_ms, uint8_t corrupt_limit, int sensors)
{
    sa_native *board = malloc(sizeof *board);
    if (board)
        sa_native_init(board, p_max_mbar, watchdog_ms, corrupt_limit, sensors);
    return board;
}

void sa_lib_set_measured(sa_native *board, int chamber, int32_t mbar) { board->measured[chamber] = mbar; }

void sa_lib_free(sa_native *board) { free(board); }

static size_t take(sa_native *board, uint8_t *out, size_t capacity)
{
    size_t n = board->out_length < capacity ? board->out_length : capacity;
    memcpy(out, board->out, n);
    memmove(board->out, board->out + n, board->out_length - n);
    board->out_length -= n;
    return n;
}

/* Bytes that arrived at now_ms; the watchdog runs first when run_watchdog_first. */
size_t sa_lib_receive(sa_native *board, const uint8_t *data, size_t length, uint32_t now_ms,
                      int run_watchdog_first, uint8_t *out, size_t capacity)
{
    board->now_ms = now_ms;
    if (run_watchdog_first)
        sa_poll(&board->device);
    sa_receive(&board->device, data, length);
    if (!run_watchdog_first)
        sa_poll(&board->device);
    return take(board, out, capacity);
}

size_t sa_lib_poll(sa_native *board, uint32_t now_ms, uint8_t *out, size_t capacity)
{
    board->now_ms = now_ms;
    sa_poll(&board->device);
    return take(board, out, capacity);
}

uint16_t sa_lib_output(const sa_native *board, int chamber) { return board->outputs[chamber]; }
uint16_t sa_lib_setpoint(const sa_native *board, int chamber) { return board->device.setpoints[chamber]; }
int sa_lib_state(const sa_native *board) { return board->device.state; }
int sa_lib_vent_reason(const sa_native *board) { return board->device.vent_reason; }
uint32_t sa_lib_vents(const sa_native *board) { return board->vents; }
uint32_t sa_lib_frames_received(const sa_native *board) { return board->device.frames_received; }
uint32_t sa_lib_corrupt_frames(const sa_native *board) { return board->device.corrupt_frames; }
uint16_t sa_lib_crc16(const uint8_t *data, size_t length) { return sa_crc16(data, length); }
int sa_lib_cobs_encode(const uint8_t *in, size_t n, uint8_t *out, size_t cap) { return sa_cobs_encode(in, n, out, cap); }
int sa_lib_cobs_decode(const uint8_t *in, size_t n, uint8_t *out, size_t cap) { return sa_cobs_decode(in, n, out, cap); }

/* The board loses power (the emulator exits): everything vented, back to the power-up state. */
void sa_lib_power_off(sa_native *board)
{
    sa_init(&board->device, &board->device.hal, board->device.p_max_mbar, board->device.watchdog_ms);
}
