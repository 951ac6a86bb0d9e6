/* SoftArm pressure protocol v1, device side (see softarm_protocol.h, docs/pressure-protocol.md). */
#include "softarm_protocol.h"

#include <string.h>

uint16_t sa_crc16(const uint8_t *data, size_t length)
{
    uint16_t crc = 0xFFFFu;
    size_t i;
    int bit;
    for (i = 0; i < length; ++i) {
        crc ^= (uint16_t)((uint16_t)data[i] << 8);
        for (bit = 0; bit < 8; ++bit)
            crc = (uint16_t)((crc & 0x8000u) ? (((unsigned)crc << 1) ^ 0x1021u) : ((unsigned)crc << 1));
    }
    return crc;
}

int sa_cobs_encode(const uint8_t *in, size_t length, uint8_t *out, size_t capacity)
{
    size_t read, write = 1, code_at = 0;
    uint8_t code = 1;
    if (capacity < 1)
        return -1;
    for (read = 0; read < length; ++read) {
        if (in[read] != 0) {
            if (write >= capacity)
                return -1;
            out[write++] = in[read];
            ++code;
        }
        if (in[read] == 0 || code == 0xFF) {
            out[code_at] = code;
            if (write >= capacity)
                return -1;
            code_at = write++;
            code = 1;
        }
    }
    out[code_at] = code;
    return (int)write;
}

int sa_cobs_decode(const uint8_t *in, size_t length, uint8_t *out, size_t capacity)
{
    size_t read = 0, write = 0;
    while (read < length) {
        uint8_t code = in[read++];
        uint8_t i;
        if (code == 0)
            return -1;
        for (i = 1; i < code; ++i) {
            if (read >= length || write >= capacity || in[read] == 0)
                return -1; /* the block runs past the end */
            out[write++] = in[read++];
        }
        if (code != 0xFF && read < length) {
            if (write >= capacity)
                return -1;
            out[write++] = 0;
        }
    }
    return (int)write;
}

/* Body length of a known type, or -1 for a type this device does not know. */
static int body_size(uint8_t type)
{
    switch (type) {
    case SA_HELLO: return 1;
    case SA_ARM: case SA_VENT: case SA_HEARTBEAT: case SA_GET_STATUS: return 0;
    case SA_SET_PRESSURES: return 6;
    case SA_ACK: return 7;
    case SA_HELLO_REPLY: return 6;
    case SA_NAK: return 1;
    case SA_STATUS: return 8;
    case SA_ACK_MEASURED: return 13;
    case SA_HELLO_REPLY_SENSED: return 7;
    default: return -1;
    }
}

static void put_u16(uint8_t *at, uint16_t value)
{
    at[0] = (uint8_t)(value & 0xFFu);
    at[1] = (uint8_t)(value >> 8);
}

static void send(sa_device *d, uint8_t type, uint8_t seq, const uint8_t *body, size_t body_length)
{
    uint8_t payload[2 + 13 + 2];
    uint8_t wire[sizeof payload + 2 + 1];
    uint16_t crc;
    int n;
    payload[0] = type;
    payload[1] = seq;
    if (body_length)
        memcpy(payload + 2, body, body_length);
    crc = sa_crc16(payload, 2 + body_length);
    payload[2 + body_length] = (uint8_t)(crc >> 8); /* big-endian */
    payload[3 + body_length] = (uint8_t)(crc & 0xFFu);
    n = sa_cobs_encode(payload, 4 + body_length, wire, sizeof wire - 1);
    if (n < 0)
        return;
    wire[n++] = 0x00;
    d->hal.write(d->hal.ctx, wire, (size_t)n);
}

static void send_ack(sa_device *d, uint8_t seq)
{
    uint8_t body[13];
    uint8_t ch;
    body[0] = d->state;
    for (ch = 0; ch < SA_CHANNELS; ++ch)
        put_u16(body + 1 + 2 * ch, d->setpoints[ch]);
    if (!d->hal.read_pressure) {
        send(d, SA_ACK, seq, body, 7);
        return;
    }
    /* A board with sensors: ACK_MEASURED, what the sensors read now (a chamber whose
     * sensor fails to read reports its setpoint). */
    for (ch = 0; ch < SA_CHANNELS; ++ch) {
        uint16_t mbar = d->setpoints[ch];
        if (d->hal.read_pressure(d->hal.ctx, ch, &mbar) != 0)
            mbar = d->setpoints[ch];
        put_u16(body + 7 + 2 * ch, mbar);
    }
    send(d, SA_ACK_MEASURED, seq, body, sizeof body);
}

static void send_status(sa_device *d, uint8_t seq)
{
    uint8_t body[8];
    body[0] = d->state;
    body[1] = d->vent_reason;
    put_u16(body + 2, d->setpoints[0]);
    put_u16(body + 4, d->setpoints[1]);
    put_u16(body + 6, d->setpoints[2]);
    send(d, SA_STATUS, seq, body, sizeof body);
}

static void send_nak(sa_device *d, uint8_t seq, uint8_t code)
{
    send(d, SA_NAK, seq, &code, 1);
}

static void vent(sa_device *d, uint8_t reason, uint8_t state)
{
    uint8_t ch;
    /* Hardware first: the chambers must not wait for the bookkeeping. */
    d->hal.vent(d->hal.ctx);
    for (ch = 0; ch < SA_CHANNELS; ++ch)
        d->setpoints[ch] = 0;
    d->state = state;
    d->vent_reason = reason;
}

void sa_init(sa_device *d, const sa_hal *hal, uint16_t p_max_mbar, uint16_t watchdog_ms)
{
    memset(d, 0, sizeof *d);
    d->hal = *hal;
    d->p_max_mbar = p_max_mbar;
    d->watchdog_ms = watchdog_ms;
    d->corrupt_limit = SA_DEFAULT_CORRUPT_LIMIT;
    vent(d, SA_REASON_POWER_UP, SA_DISARMED);
}

static void corrupt(sa_device *d)
{
    d->corrupt_frames++;
    if (d->corrupt_in_row < 0xFF)
        d->corrupt_in_row++;
    send_nak(d, SA_SEQ_UNSOLICITED, SA_ERR_BAD_FRAME);
    if (d->corrupt_in_row >= d->corrupt_limit && d->state == SA_ARMED) {
        vent(d, SA_REASON_CORRUPT_FRAMES, SA_TRIPPED);
        send_status(d, SA_SEQ_UNSOLICITED);
    }
}

static uint16_t get_u16(const uint8_t *at)
{
    return (uint16_t)(at[0] | (at[1] << 8));
}

static void handle(sa_device *d, uint8_t type, uint8_t seq, const uint8_t *body, uint32_t now)
{
    d->frames_received++;
    d->corrupt_in_row = 0;
    d->last_valid_ms = now; /* any valid request feeds the watchdog */
    d->have_valid = 1;
    switch (type) {
    case SA_HELLO: {
        uint8_t reply[7];
        if (d->state == SA_ARMED)
            vent(d, SA_REASON_COMMAND, SA_DISARMED);
        d->state = SA_DISARMED;
        d->hello_done = (uint8_t)(body[0] == SA_PROTOCOL_VERSION);
        reply[0] = SA_PROTOCOL_VERSION;
        reply[1] = SA_CHANNELS;
        put_u16(reply + 2, d->p_max_mbar);
        put_u16(reply + 4, d->watchdog_ms);
        if (d->hal.read_pressure) {
            reply[6] = 0x07; /* every chamber has a sensor */
            send(d, SA_HELLO_REPLY_SENSED, seq, reply, 7);
        } else {
            send(d, SA_HELLO_REPLY, seq, reply, 6);
        }
        return;
    }
    case SA_ARM:
        if (!d->hello_done) {
            send_nak(d, seq, SA_ERR_NO_HELLO);
            return;
        }
        d->state = SA_ARMED; /* from DISARMED/TRIPPED the setpoints are 0; while ARMED they are kept */
        d->vent_reason = SA_REASON_NONE;
        send_ack(d, seq);
        return;
    case SA_VENT:
        vent(d, SA_REASON_COMMAND, SA_DISARMED);
        send_ack(d, seq);
        return;
    case SA_GET_STATUS:
        send_status(d, seq);
        return;
    case SA_SET_PRESSURES:
    case SA_HEARTBEAT:
        if (d->state != SA_ARMED) {
            send_nak(d, seq, SA_ERR_NOT_ARMED);
            return;
        }
        if (type == SA_SET_PRESSURES) {
            uint16_t p[SA_CHANNELS];
            uint8_t ch;
            for (ch = 0; ch < SA_CHANNELS; ++ch) {
                p[ch] = get_u16(body + 2 * ch);
                if (p[ch] > d->p_max_mbar) {
                    /* A setpoint above the limit is a host bug: vent, do not clip. */
                    vent(d, SA_REASON_OUT_OF_RANGE, SA_TRIPPED);
                    send_nak(d, seq, SA_ERR_OUT_OF_RANGE);
                    return;
                }
            }
            for (ch = 0; ch < SA_CHANNELS; ++ch) {
                d->setpoints[ch] = p[ch];
                d->hal.set_pressure(d->hal.ctx, ch, p[ch]);
            }
        }
        send_ack(d, seq);
        return;
    default:
        return; /* not reached: frame() filters */
    }
}

/* One complete run of bytes between delimiters. */
static void frame(sa_device *d, uint32_t now)
{
    uint8_t payload[SA_MAX_FRAME];
    int n, size;
    uint16_t crc;
    uint8_t type, seq;
    if (d->rx_overflow) {
        corrupt(d);
        return;
    }
    n = sa_cobs_decode(d->rx, d->rx_length, payload, sizeof payload);
    if (n < 4) {
        corrupt(d);
        return;
    }
    crc = (uint16_t)((payload[n - 2] << 8) | payload[n - 1]);
    if (sa_crc16(payload, (size_t)(n - 2)) != crc) {
        corrupt(d);
        return;
    }
    type = payload[0];
    seq = payload[1];
    size = body_size(type);
    if (size < 0) {
        /* Intact but unknown: refused by name; nothing else changes. */
        send_nak(d, seq, SA_ERR_UNKNOWN_TYPE);
        return;
    }
    if (n - 4 != size || seq == SA_SEQ_UNSOLICITED) {
        corrupt(d); /* wrong body length, or a request numbered 0 */
        return;
    }
    if (type >= 0x80) {
        send_nak(d, seq, SA_ERR_UNKNOWN_TYPE); /* a reply type sent to the device */
        return;
    }
    handle(d, type, seq, payload + 2, now);
}

void sa_receive(sa_device *d, const uint8_t *data, size_t length)
{
    uint32_t now = d->hal.millis(d->hal.ctx);
    size_t i;
    for (i = 0; i < length; ++i) {
        uint8_t byte = data[i];
        if (byte != 0x00) {
            if (d->rx_length < SA_MAX_FRAME)
                d->rx[d->rx_length++] = byte;
            else
                d->rx_overflow = 1;
            continue;
        }
        if (d->rx_length == 0 && !d->rx_overflow)
            continue; /* empty frames are idle fill */
        frame(d, now);
        d->rx_length = 0;
        d->rx_overflow = 0;
    }
}

void sa_poll(sa_device *d)
{
    uint32_t now;
    if (d->state != SA_ARMED || !d->have_valid)
        return;
    now = d->hal.millis(d->hal.ctx);
    if ((uint32_t)(now - d->last_valid_ms) > d->watchdog_ms) {
        vent(d, SA_REASON_WATCHDOG, SA_TRIPPED);
        send_status(d, SA_SEQ_UNSOLICITED);
    }
}
