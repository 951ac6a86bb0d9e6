/*
 * snapshot.h -- FMU states: copies of everything that determines an
 * instance's future (time, states, inputs, parameters, solver settings and
 * the integrator's step size), and their serialized byte form.
 *
 * Serialized layout (native byte order, checked by a marker):
 *   "SoftArmFMUState" NUL (16 bytes) | uint32 format version | uint32 0x01020304
 *   | uint32 token length | token bytes | uint32 nx, nu, np, nsettings
 *   | int32 interface, mode, x_from_parameters, stop_time_defined
 *   | double time, start_time, stop_time, solver h, solver err_old
 *   | double x[nx], u[nu], p[np], settings[nsettings]
 *   | uint64 FNV-1a hash of all bytes before it
 */
#ifndef SOFTARM_SNAPSHOT_H
#define SOFTARM_SNAPSHOT_H

#include <stddef.h>

#include "instance.h"

#ifdef __cplusplus
extern "C" {
#endif

#define SNAPSHOT_FORMAT_VERSION 1u

typedef struct Snapshot Snapshot;

/* Copy the instance into *snapshot, allocating it if *snapshot is NULL. */
RtStatus snapshot_get(Instance *inst, Snapshot **snapshot);
RtStatus snapshot_set(Instance *inst, const Snapshot *snapshot);
/* Free *snapshot (NULL is fine) and set it to NULL. */
RtStatus snapshot_free(Instance *inst, Snapshot **snapshot);

size_t snapshot_serialized_size(const ModelInfo *model);
RtStatus snapshot_serialize(Instance *inst, const Snapshot *snapshot, unsigned char *bytes,
                            size_t size);
/* Checks the bytes (logging every problem) and allocates *snapshot. */
RtStatus snapshot_deserialize(Instance *inst, const unsigned char *bytes, size_t size,
                              Snapshot **snapshot);

#ifdef __cplusplus
}
#endif

#endif /* SOFTARM_SNAPSHOT_H */
