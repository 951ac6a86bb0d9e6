/* Native (host computer) board port: the regulators and valves are variables, the clock is settable. */
#ifndef SA_NATIVE_H
#define SA_NATIVE_H

#include "../core/softarm_protocol.h"

typedef struct {
    sa_device device;
    uint32_t now_ms;            /* the clock the core reads */
    uint16_t outputs[SA_CHANNELS]; /* regulator outputs [mbar] */
    uint32_t vents;             /* times the vent valves were opened */
    uint8_t out[512];           /* bytes written to the host since the last take */
    size_t out_length;
    size_t out_dropped;
    int32_t measured[SA_CHANNELS]; /* with sensors: what they read [mbar] (-1: the regulator output) */
} sa_native;

/* sensors: 0 (read_pressure NULL) or 1 (the board measures its chambers: `measured`). */
void sa_native_init(sa_native *board, uint16_t p_max_mbar, uint16_t watchdog_ms, uint8_t corrupt_limit,
                    int sensors);

#endif
