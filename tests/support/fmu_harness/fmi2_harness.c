/*
 * fmi2_harness.c -- drive an FMI 2.0 plant binary directly, for valgrind
 * (Linux, dlopen) and wine (win64, LoadLibrary). Built by the tests.
 *
 * usage: fmi2_harness LIBRARY GUID RESOURCE_URI VR_U VR_Q VR_QD VR_Z VR_ALPHA CYCLES
 *
 * Each cycle runs the paths an importer uses: Co-Simulation (setup, init,
 * 100 steps of 1 ms with u = 1e-3 N.m, get/set/serialize/deserialize state),
 * Model Exchange (init, derivatives), and three error paths (alpha out of
 * range, NaN input, zero step) that must fail cleanly. Prints the final
 * q, qd, z and "harness ok"; exits non-zero on any unexpected status.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <math.h>

#include "fmi2Functions.h"

#ifdef _WIN32
#include <windows.h>
typedef HMODULE Library;
static Library open_library(const char *path) { return LoadLibraryA(path); }
static void *symbol(Library lib, const char *name) { return (void *)GetProcAddress(lib, name); }
static void close_library(Library lib) { FreeLibrary(lib); }
#else
#include <dlfcn.h>
typedef void *Library;
static Library open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *symbol(Library lib, const char *name) { return dlsym(lib, name); }
static void close_library(Library lib) { dlclose(lib); }
#endif

static int quiet = 1;

static void logger(fmi2ComponentEnvironment env, fmi2String instance, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list args;
    (void)env;
    if (quiet && status < fmi2Error) return;
    printf("[%s] %s %d: ", instance ? instance : "?", category ? category : "?", (int)status);
    va_start(args, message);
    vprintf(message, args);
    va_end(args);
    printf("\n");
}

#define LOAD(name)                                                          \
    name##TYPE *name = (name##TYPE *)symbol(lib, #name);                     \
    if (!name) {                                                             \
        fprintf(stderr, "missing symbol %s\n", #name);                       \
        return 2;                                                            \
    }

#define CHECK(call)                                                         \
    do {                                                                    \
        fmi2Status s_ = (call);                                              \
        if (s_ != fmi2OK) {                                                  \
            fprintf(stderr, "line %d: %s returned %d\n", __LINE__, #call, s_); \
            return 3;                                                        \
        }                                                                   \
    } while (0)

#define EXPECT_ERROR(call)                                                  \
    do {                                                                    \
        fmi2Status s_ = (call);                                              \
        if (s_ != fmi2Error && s_ != fmi2Fatal) {                            \
            fprintf(stderr, "line %d: %s returned %d, expected an error\n", __LINE__, #call, s_); \
            return 4;                                                        \
        }                                                                   \
    } while (0)

int main(int argc, char **argv) {
    const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vr_u, vr_out[3], vr_alpha;
    fmi2Real u = 1e-3, y[3] = {0, 0, 0}, y2[3], nan_value = NAN, bad_alpha = 1.5;
    int cycles, c, i;
    Library lib;
    if (argc != 10) {
        fprintf(stderr, "usage: %s LIBRARY GUID RESOURCE_URI VR_U VR_Q VR_QD VR_Z VR_ALPHA CYCLES\n",
                argv[0]);
        return 1;
    }
    vr_u = (fmi2ValueReference)strtoul(argv[4], NULL, 10);
    for (i = 0; i < 3; i++) vr_out[i] = (fmi2ValueReference)strtoul(argv[5 + i], NULL, 10);
    vr_alpha = (fmi2ValueReference)strtoul(argv[8], NULL, 10);
    cycles = atoi(argv[9]);
    lib = open_library(argv[1]);
    if (!lib) {
        fprintf(stderr, "cannot load %s\n", argv[1]);
        return 2;
    }
    {
        LOAD(fmi2Instantiate) LOAD(fmi2FreeInstance) LOAD(fmi2SetupExperiment)
        LOAD(fmi2EnterInitializationMode) LOAD(fmi2ExitInitializationMode) LOAD(fmi2Terminate)
        LOAD(fmi2SetReal) LOAD(fmi2GetReal) LOAD(fmi2DoStep) LOAD(fmi2GetFMUstate)
        LOAD(fmi2SetFMUstate) LOAD(fmi2FreeFMUstate) LOAD(fmi2SerializedFMUstateSize)
        LOAD(fmi2SerializeFMUstate) LOAD(fmi2DeSerializeFMUstate) LOAD(fmi2GetDerivatives)
        LOAD(fmi2EnterContinuousTimeMode) LOAD(fmi2GetVersion) LOAD(fmi2GetTypesPlatform)
        if (strcmp(fmi2GetVersion(), "2.0") != 0 || strcmp(fmi2GetTypesPlatform(), "default") != 0)
            return 5;
        for (c = 0; c < cycles; c++) {
            fmi2Component cs, me, bad;
            fmi2FMUstate state = NULL, restored = NULL;
            size_t size = 0;
            fmi2Byte *bytes;
            fmi2Real t = 0.0, t_saved, xdot[3];

            cs = fmi2Instantiate("cs", fmi2CoSimulation, argv[2], argv[3], &callbacks,
                                 fmi2False, fmi2False);
            if (!cs) return 6;
            CHECK(fmi2SetupExperiment(cs, fmi2False, 0.0, 0.0, fmi2False, 0.0));
            CHECK(fmi2EnterInitializationMode(cs));
            CHECK(fmi2ExitInitializationMode(cs));
            CHECK(fmi2SetReal(cs, &vr_u, 1, &u));
            for (i = 0; i < 50; i++, t += 1e-3) CHECK(fmi2DoStep(cs, t, 1e-3, fmi2True));
            CHECK(fmi2GetFMUstate(cs, &state));
            CHECK(fmi2SerializedFMUstateSize(cs, state, &size));
            bytes = (fmi2Byte *)malloc(size);
            if (!bytes) return 7;
            CHECK(fmi2SerializeFMUstate(cs, state, bytes, size));
            t_saved = t;
            for (i = 0; i < 50; i++, t += 1e-3) CHECK(fmi2DoStep(cs, t, 1e-3, fmi2True));
            CHECK(fmi2GetReal(cs, vr_out, 3, y));
            CHECK(fmi2DeSerializeFMUstate(cs, bytes, size, &restored));
            CHECK(fmi2SetFMUstate(cs, restored));
            t = t_saved;
            for (i = 0; i < 50; i++, t += 1e-3) CHECK(fmi2DoStep(cs, t, 1e-3, fmi2True));
            CHECK(fmi2GetReal(cs, vr_out, 3, y2));
            if (memcmp(y, y2, sizeof y) != 0) {
                fprintf(stderr, "restored state does not reproduce the trajectory\n");
                return 8;
            }
            free(bytes);
            CHECK(fmi2FreeFMUstate(cs, &state));
            CHECK(fmi2FreeFMUstate(cs, &restored));
            /* error paths: the instance must stay freeable */
            EXPECT_ERROR(fmi2DoStep(cs, t, 0.0, fmi2True));
            fmi2FreeInstance(cs);

            bad = fmi2Instantiate("bad", fmi2CoSimulation, argv[2], argv[3], &callbacks,
                                  fmi2False, fmi2False);
            if (!bad) return 6;
            CHECK(fmi2SetReal(bad, &vr_alpha, 1, &bad_alpha));
            CHECK(fmi2SetupExperiment(bad, fmi2False, 0.0, 0.0, fmi2False, 0.0));
            {
                fmi2Status s1 = fmi2EnterInitializationMode(bad);
                fmi2Status s2 = s1 == fmi2OK ? fmi2ExitInitializationMode(bad) : s1;
                if (s2 != fmi2Error && s2 != fmi2Fatal) return 9;
            }
            fmi2FreeInstance(bad);

            bad = fmi2Instantiate("nan", fmi2CoSimulation, argv[2], argv[3], &callbacks,
                                  fmi2False, fmi2False);
            if (!bad) return 6;
            CHECK(fmi2SetupExperiment(bad, fmi2False, 0.0, 0.0, fmi2False, 0.0));
            CHECK(fmi2EnterInitializationMode(bad));
            CHECK(fmi2ExitInitializationMode(bad));
            if (fmi2SetReal(bad, &vr_u, 1, &nan_value) == fmi2OK)
                EXPECT_ERROR(fmi2DoStep(bad, 0.0, 1e-3, fmi2True));
            fmi2FreeInstance(bad);

            me = fmi2Instantiate("me", fmi2ModelExchange, argv[2], argv[3], &callbacks,
                                 fmi2False, fmi2False);
            if (!me) return 6;
            CHECK(fmi2SetupExperiment(me, fmi2False, 0.0, 0.0, fmi2False, 0.0));
            CHECK(fmi2EnterInitializationMode(me));
            CHECK(fmi2ExitInitializationMode(me));
            CHECK(fmi2EnterContinuousTimeMode(me));
            CHECK(fmi2SetReal(me, &vr_u, 1, &u));
            CHECK(fmi2GetDerivatives(me, xdot, 3));
            CHECK(fmi2Terminate(me));
            fmi2FreeInstance(me);
        }
    }
    close_library(lib);
    printf("final q qd z: %.17g %.17g %.17g\nharness ok\n", y[0], y[1], y[2]);
    return 0;
}
