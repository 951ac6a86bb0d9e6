/*
 * SoftArm pressure protocol, version 1: the device side, in portable C99.
 *
 * The specification is docs/pressure-protocol.md; this core is what the
 * reference device (softarm.emulator.pressure_device) does, byte for byte,
 * and passes the same conformance tests (tests/firmware/).
 *
 * The core does no I/O of its own. A board port provides a small hardware
 * interface (sa_hal): set one regulator's output, open the vent valves,
 * optionally read a measured pressure, read a millisecond clock, and write
 * bytes to the host. It calls sa_receive() with the bytes that arrived and
 * sa_poll() often (every millisecond is plenty) for the watchdog.
 *
 * No dynamic memory, no floating point, no recursion; about 60 bytes of
 * receive buffer and 36 bytes of transmit buffer on the stack.
 */
#ifndef SOFTARM_PROTOCOL_H
#define SOFTARM_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define SA_PROTOCOL_VERSION 1u
#define SA_CHANNELS 3u
#define SA_MAX_FRAME 64u          /* longest encoded frame accepted (bytes before the 0x00) */
#define SA_SEQ_UNSOLICITED 0u
#define SA_DEFAULT_CORRUPT_LIMIT 3u

/* Message types. */
enum {
    SA_HELLO = 0x01, SA_ARM = 0x02, SA_SET_PRESSURES = 0x03, SA_VENT = 0x04,
    SA_HEARTBEAT = 0x05, SA_GET_STATUS = 0x06,
    SA_ACK = 0x80, SA_HELLO_REPLY = 0x81, SA_NAK = 0x82, SA_STATUS = 0x83,
    SA_ACK_MEASURED = 0x84, SA_HELLO_REPLY_SENSED = 0x85 /* boards with pressure sensors */
};

/* Device states. */
enum { SA_DISARMED = 0, SA_ARMED = 1, SA_TRIPPED = 2 };

/* Vent reasons (STATUS). */
enum {
    SA_REASON_NONE = 0, SA_REASON_COMMAND = 1, SA_REASON_WATCHDOG = 2,
    SA_REASON_CORRUPT_FRAMES = 3, SA_REASON_OUT_OF_RANGE = 4, SA_REASON_POWER_UP = 5
};

/* NAK error codes. */
enum {
    SA_ERR_BAD_FRAME = 1, SA_ERR_UNKNOWN_TYPE = 2, SA_ERR_BAD_LENGTH = 3, SA_ERR_NOT_ARMED = 4,
    SA_ERR_OUT_OF_RANGE = 5, SA_ERR_VERSION_MISMATCH = 6, SA_ERR_NO_HELLO = 7
};

/* The hardware interface a board port provides. */
typedef struct {
    /* Drive the proportional regulator of chamber 0..2 to `mbar` (gauge). */
    void (*set_pressure)(void *ctx, uint8_t chamber, uint16_t mbar);
    /* Vent: every regulator to 0 bar and the vent valves open, at once. */
    void (*vent)(void *ctx);
    /* Optional (NULL when the board has no sensors): measured pressure of a
     * chamber [mbar]; return 0 on success. With it the board announces its
     * sensors (HELLO_REPLY_SENSED) and every ACK is an ACK_MEASURED. */
    int (*read_pressure)(void *ctx, uint8_t chamber, uint16_t *mbar);
    /* Milliseconds since some start; wraps at 2^32 (handled). */
    uint32_t (*millis)(void *ctx);
    /* Send bytes to the host (blocking, or queued by the port). */
    void (*write)(void *ctx, const uint8_t *data, size_t length);
    void *ctx;
} sa_hal;

typedef struct {
    sa_hal hal;
    uint16_t p_max_mbar;      /* highest setpoint accepted */
    uint16_t watchdog_ms;     /* vent when armed and no valid request for this long */
    uint8_t corrupt_limit;    /* vent after this many corrupt frames in a row (armed) */
    uint8_t state;
    uint8_t vent_reason;
    uint8_t hello_done;
    uint8_t corrupt_in_row;
    uint8_t have_valid;
    uint16_t setpoints[SA_CHANNELS];
    uint32_t last_valid_ms;
    uint8_t rx[SA_MAX_FRAME];
    uint8_t rx_length;
    uint8_t rx_overflow;
    uint32_t frames_received; /* valid requests handled */
    uint32_t corrupt_frames;  /* corrupt frames seen */
} sa_device;

/* Power-up: vent, DISARMED (reason POWER_UP). */
void sa_init(sa_device *device, const sa_hal *hal, uint16_t p_max_mbar, uint16_t watchdog_ms);
/* Bytes from the host, in order, as they arrive (any chunking). */
void sa_receive(sa_device *device, const uint8_t *data, size_t length);
/* Run the watchdog; call at least every millisecond or two. */
void sa_poll(sa_device *device);

/* Building blocks, exposed for tests and other ports. */
uint16_t sa_crc16(const uint8_t *data, size_t length);  /* CRC-16/CCITT-FALSE */
/* COBS: return the output length, or -1 on bad input / no room. */
int sa_cobs_encode(const uint8_t *in, size_t length, uint8_t *out, size_t capacity);
int sa_cobs_decode(const uint8_t *in, size_t length, uint8_t *out, size_t capacity);

#ifdef __cplusplus
}
#endif

#endif /* SOFTARM_PROTOCOL_H */
