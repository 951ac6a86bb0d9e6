/*
 * fmi3_harness.c -- drive an FMI 3.0 plant binary directly (dlopen), for
 * valgrind. Built by the tests. Same paths as fmi2_harness.c.
 *
 * usage: fmi3_harness LIBRARY TOKEN RESOURCE_PATH VR_U VR_Q VR_QD VR_Z VR_ALPHA CYCLES
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>
#include <dlfcn.h>

#include "fmi3Functions.h"

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                   fmi3String message) {
    (void)env;
    if (status >= fmi3Error) printf("%s %d: %s\n", category ? category : "?", (int)status, message);
}

#define LOAD(name)                                                          \
    name##TYPE *name = (name##TYPE *)dlsym(lib, #name);                      \
    if (!name) {                                                             \
        fprintf(stderr, "missing symbol %s\n", #name);                       \
        return 2;                                                            \
    }

#define CHECK(call)                                                         \
    do {                                                                    \
        fmi3Status s_ = (call);                                              \
        if (s_ != fmi3OK) {                                                  \
            fprintf(stderr, "line %d: %s returned %d\n", __LINE__, #call, s_); \
            return 3;                                                        \
        }                                                                   \
    } while (0)

#define IS_ERROR(s) ((s) == fmi3Error || (s) == fmi3Fatal)

int main(int argc, char **argv) {
    fmi3ValueReference vr_u, vr_out[3], vr_alpha;
    fmi3Float64 u = 1e-3, y[3] = {0, 0, 0}, y2[3], nan_value = NAN, bad_alpha = 1.5;
    fmi3Boolean event, terminate, early;
    fmi3Float64 last;
    int cycles, c, i;
    void *lib;
    if (argc != 10) {
        fprintf(stderr, "usage: %s LIBRARY TOKEN RESOURCE_PATH VR_U VR_Q VR_QD VR_Z VR_ALPHA CYCLES\n",
                argv[0]);
        return 1;
    }
    vr_u = (fmi3ValueReference)strtoul(argv[4], NULL, 10);
    for (i = 0; i < 3; i++) vr_out[i] = (fmi3ValueReference)strtoul(argv[5 + i], NULL, 10);
    vr_alpha = (fmi3ValueReference)strtoul(argv[8], NULL, 10);
    cycles = atoi(argv[9]);
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "cannot load %s: %s\n", argv[1], dlerror());
        return 2;
    }
    {
        LOAD(fmi3InstantiateCoSimulation) LOAD(fmi3InstantiateModelExchange)
        LOAD(fmi3FreeInstance) LOAD(fmi3EnterInitializationMode) LOAD(fmi3ExitInitializationMode)
        LOAD(fmi3Terminate) LOAD(fmi3SetFloat64) LOAD(fmi3GetFloat64) LOAD(fmi3DoStep)
        LOAD(fmi3GetFMUState) LOAD(fmi3SetFMUState) LOAD(fmi3FreeFMUState)
        LOAD(fmi3SerializedFMUStateSize) LOAD(fmi3SerializeFMUState)
        LOAD(fmi3DeserializeFMUState) LOAD(fmi3GetContinuousStateDerivatives)
        LOAD(fmi3EnterContinuousTimeMode) LOAD(fmi3GetVersion)
        if (strncmp(fmi3GetVersion(), "3.", 2) != 0) return 5;
        for (c = 0; c < cycles; c++) {
            fmi3Instance cs, me, bad;
            fmi3FMUState state = NULL, restored = NULL;
            size_t size = 0;
            fmi3Byte *bytes;
            fmi3Float64 t = 0.0, t_saved, xdot[3];

            cs = fmi3InstantiateCoSimulation("cs", argv[2], argv[3], fmi3False, fmi3False,
                                             fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
            if (!cs) return 6;
            CHECK(fmi3EnterInitializationMode(cs, fmi3False, 0.0, 0.0, fmi3False, 0.0));
            CHECK(fmi3ExitInitializationMode(cs));
            CHECK(fmi3SetFloat64(cs, &vr_u, 1, &u, 1));
            for (i = 0; i < 50; i++, t += 1e-3)
                CHECK(fmi3DoStep(cs, t, 1e-3, fmi3True, &event, &terminate, &early, &last));
            CHECK(fmi3GetFMUState(cs, &state));
            CHECK(fmi3SerializedFMUStateSize(cs, state, &size));
            bytes = (fmi3Byte *)malloc(size);
            if (!bytes) return 7;
            CHECK(fmi3SerializeFMUState(cs, state, bytes, size));
            t_saved = t;
            for (i = 0; i < 50; i++, t += 1e-3)
                CHECK(fmi3DoStep(cs, t, 1e-3, fmi3True, &event, &terminate, &early, &last));
            CHECK(fmi3GetFloat64(cs, vr_out, 3, y, 3));
            CHECK(fmi3DeserializeFMUState(cs, bytes, size, &restored));
            CHECK(fmi3SetFMUState(cs, restored));
            t = t_saved;
            for (i = 0; i < 50; i++, t += 1e-3)
                CHECK(fmi3DoStep(cs, t, 1e-3, fmi3False, &event, &terminate, &early, &last));
            CHECK(fmi3GetFloat64(cs, vr_out, 3, y2, 3));
            if (memcmp(y, y2, sizeof y) != 0) {
                fprintf(stderr, "restored state does not reproduce the trajectory\n");
                return 8;
            }
            free(bytes);
            CHECK(fmi3FreeFMUState(cs, &state));
            CHECK(fmi3FreeFMUState(cs, &restored));
            if (!IS_ERROR(fmi3DoStep(cs, t, 0.0, fmi3True, &event, &terminate, &early, &last)))
                return 4;
            fmi3FreeInstance(cs);

            bad = fmi3InstantiateCoSimulation("bad", argv[2], argv[3], fmi3False, fmi3False,
                                              fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
            if (!bad) return 6;
            CHECK(fmi3SetFloat64(bad, &vr_alpha, 1, &bad_alpha, 1));
            {
                fmi3Status s1 = fmi3EnterInitializationMode(bad, fmi3False, 0.0, 0.0, fmi3False, 0.0);
                fmi3Status s2 = s1 == fmi3OK ? fmi3ExitInitializationMode(bad) : s1;
                if (!IS_ERROR(s2)) return 9;
            }
            fmi3FreeInstance(bad);

            bad = fmi3InstantiateCoSimulation("nan", argv[2], argv[3], fmi3False, fmi3False,
                                              fmi3False, fmi3False, NULL, 0, NULL, logger, NULL);
            if (!bad) return 6;
            CHECK(fmi3EnterInitializationMode(bad, fmi3False, 0.0, 0.0, fmi3False, 0.0));
            CHECK(fmi3ExitInitializationMode(bad));
            if (fmi3SetFloat64(bad, &vr_u, 1, &nan_value, 1) == fmi3OK &&
                !IS_ERROR(fmi3DoStep(bad, 0.0, 1e-3, fmi3True, &event, &terminate, &early, &last)))
                return 4;
            fmi3FreeInstance(bad);

            me = fmi3InstantiateModelExchange("me", argv[2], argv[3], fmi3False, fmi3False, NULL,
                                              logger);
            if (!me) return 6;
            CHECK(fmi3EnterInitializationMode(me, fmi3False, 0.0, 0.0, fmi3False, 0.0));
            CHECK(fmi3ExitInitializationMode(me));
            CHECK(fmi3EnterContinuousTimeMode(me));
            CHECK(fmi3SetFloat64(me, &vr_u, 1, &u, 1));
            CHECK(fmi3GetContinuousStateDerivatives(me, xdot, 3));
            CHECK(fmi3Terminate(me));
            fmi3FreeInstance(me);
        }
    }
    dlclose(lib);
    printf("final q qd z: %.17g %.17g %.17g\nharness ok\n", y[0], y[1], y[2]);
    return 0;
}
