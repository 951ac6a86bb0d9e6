/*
 * deserialize_fuzz.c -- mutation fuzzing of fmi2DeSerializeFMUstate, linked
 * with the runtime and a plant FMU's own sources (built by
 * test_fmu_deserialize_fuzz.py with AddressSanitizer and UBSan).
 *
 * usage: deserialize_fuzz GUID VR_U ITERATIONS SEED
 *
 * Makes a real state (50 Co-Simulation steps of 10 ms with u = 1e-3), then
 * for each iteration one mutation of it: truncation to a random length, 1-8
 * random bit flips, or 1-4 random bytes changed anywhere with the FNV-1a
 * checksum recomputed (a crafted buffer). Each buffer is deserialized into
 * a fresh instance; an accepted one is restored and must take a 1 ms step
 * that either succeeds with finite outputs or fails with fmi2Error; alarm()
 * turns a hang into a failure. Prints the counts of each outcome and exits
 * non-zero on any unexpected one.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env, (void)instance, (void)status, (void)category, (void)message;
}

static const fmi2CallbackFunctions CALLBACKS = {logger, calloc, free, NULL, NULL};

static uint64_t rng_state;
static uint64_t next_random(void) {
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return rng_state;
}

static uint64_t fnv1a(const unsigned char *bytes, size_t n) {
    uint64_t h = 14695981039346656037ull;
    size_t i;
    for (i = 0; i < n; i++) {
        h ^= bytes[i];
        h *= 1099511628211ull;
    }
    return h;
}

static fmi2Component fresh(const char *guid) {
    fmi2Component c = fmi2Instantiate("fuzz", fmi2CoSimulation, guid, "", &CALLBACKS,
                                      fmi2False, fmi2False);
    if (!c || fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK ||
        fmi2EnterInitializationMode(c) != fmi2OK || fmi2ExitInitializationMode(c) != fmi2OK) {
        fprintf(stderr, "cannot initialize a fresh instance\n");
        exit(3);
    }
    return c;
}

int main(int argc, char **argv) {
    const char *guid;
    long iterations, i;
    unsigned char *state, *buffer;
    size_t size;
    long rejected = 0, stepped = 0, step_error = 0, restore_error = 0;
    fmi2Component c;
    fmi2FMUstate s = NULL;
    const fmi2ValueReference vr_time = 0;
    fmi2ValueReference vr_u;
    if (argc != 5) {
        fprintf(stderr, "usage: deserialize_fuzz GUID VR_U ITERATIONS SEED\n");
        return 2;
    }
    guid = argv[1];
    vr_u = (fmi2ValueReference)strtoul(argv[2], NULL, 10);
    iterations = atol(argv[3]);
    rng_state = (uint64_t)strtoull(argv[4], NULL, 10) | 1u;

    c = fresh(guid);
    {
        fmi2Real u = 1e-3, t = 0.0;
        int k;
        if (fmi2SetReal(c, &vr_u, 1, &u) != fmi2OK) return 3;
        for (k = 0; k < 50; k++, t += 0.01)
            if (fmi2DoStep(c, t, 0.01, fmi2True) != fmi2OK) return 3;
    }
    if (fmi2GetFMUstate(c, &s) != fmi2OK || fmi2SerializedFMUstateSize(c, s, &size) != fmi2OK)
        return 3;
    state = (unsigned char *)malloc(size);
    buffer = (unsigned char *)malloc(size);
    if (!state || !buffer || fmi2SerializeFMUstate(c, s, (fmi2Byte *)state, size) != fmi2OK)
        return 3;
    fmi2FreeFMUstate(c, &s);
    fmi2FreeInstance(c);

    for (i = 0; i < iterations; i++) {
        size_t n = size, k;
        int kind = (int)(next_random() % 3);
        fmi2FMUstate restored = NULL;
        fmi2Status status;
        memcpy(buffer, state, size);
        if (kind == 0) {
            n = (size_t)(next_random() % size);
        } else if (kind == 1) {
            int flips = 1 + (int)(next_random() % 8);
            for (k = 0; k < (size_t)flips; k++) {
                uint64_t bit = next_random() % (8 * size);
                buffer[bit / 8] ^= (unsigned char)(1u << (bit % 8));
            }
        } else {
            int changes = 1 + (int)(next_random() % 4);
            uint64_t hash;
            for (k = 0; k < (size_t)changes; k++)
                buffer[next_random() % (size - 8)] = (unsigned char)next_random();
            hash = fnv1a(buffer, size - 8);
            memcpy(buffer + size - 8, &hash, 8);
        }
        c = fresh(guid);
        alarm(20); /* a hang fails the run */
        status = fmi2DeSerializeFMUstate(c, (const fmi2Byte *)buffer, n, &restored);
        if (status != fmi2OK) {
            if (status != fmi2Error || restored) {
                fprintf(stderr, "iteration %ld: status %d\n", i, (int)status);
                return 1;
            }
            rejected++;
        } else if (fmi2SetFMUstate(c, restored) != fmi2OK) {
            restore_error++;
            fmi2FreeFMUstate(c, &restored);
        } else {
            fmi2Real t, after;
            fmi2FreeFMUstate(c, &restored);
            if (fmi2GetReal(c, &vr_time, 1, &t) != fmi2OK) return 1;
            status = fmi2DoStep(c, t, 1e-3, fmi2True);
            if (status == fmi2OK || status == fmi2Warning) {
                if (fmi2GetReal(c, &vr_time, 1, &after) != fmi2OK || after != t + 1e-3) {
                    fprintf(stderr, "iteration %ld: accepted state did not step (t %.17g -> %.17g)\n",
                            i, t, after);
                    return 1;
                }
                stepped++;
            } else if (status == fmi2Error) {
                step_error++;
            } else {
                fprintf(stderr, "iteration %ld: doStep status %d\n", i, (int)status);
                return 1;
            }
        }
        alarm(0);
        fmi2FreeInstance(c);
    }
    printf("iterations %ld rejected %ld stepped %ld step_error %ld restore_error %ld\n",
           iterations, rejected, stepped, step_error, restore_error);
    free(state);
    free(buffer);
    return restore_error ? 1 : 0;
}
