/*
 * C harness for the FMI 2.0 runtime, linked with the runtime and the fixture
 * model, meant to run under valgrind memcheck: every path that allocates or
 * frees (instantiate, initialization failure, stepping, solver failure,
 * FMU states, serialization, rejected bytes, reset, directional derivatives)
 * is taken at least once. Exits 0 when every check holds.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define TOKEN "{8c4e810f-3df3-4a00-8276-176fa3c9f000}"

static int failures = 0;
static int messages = 0;

#define CHECK(cond)                                                   \
    do {                                                              \
        if (!(cond)) {                                                \
            printf("%s:%d: check failed: %s\n", __FILE__, __LINE__, #cond); \
            failures++;                                               \
        }                                                             \
    } while (0)

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env;
    (void)name;
    (void)status;
    (void)category;
    (void)message;
    messages++;
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static fmi2Component make(fmi2Type type) {
    fmi2Component c = fmi2Instantiate("harness", type, TOKEN, "", &callbacks, fmi2False, fmi2False);
    CHECK(c != NULL);
    return c;
}

static void initialize(fmi2Component c) {
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    CHECK(fmi2EnterInitializationMode(c) == fmi2OK);
    CHECK(fmi2ExitInitializationMode(c) == fmi2OK);
}

static void co_simulation(void) {
    const fmi2ValueReference vr_f = 30, vr_s = 10, vr_ds[2] = {20, 21}, vr_x[2] = {10, 30};
    const fmi2Real force = 0.3, one = 1.0;
    fmi2Real s1, s2, dv[2];
    fmi2FMUstate state = NULL, copy = NULL;
    size_t size = 0;
    fmi2Byte *bytes;
    int i;
    fmi2Component c = make(fmi2CoSimulation);
    if (!c) return;
    initialize(c);
    CHECK(fmi2SetReal(c, &vr_f, 1, &force) == fmi2OK);
    for (i = 0; i < 100; i++) CHECK(fmi2DoStep(c, i * 0.01, 0.01, fmi2True) == fmi2OK);
    CHECK(fmi2GetFMUstate(c, &state) == fmi2OK);
    CHECK(fmi2SerializedFMUstateSize(c, state, &size) == fmi2OK);
    bytes = (fmi2Byte *)malloc(size);
    CHECK(fmi2SerializeFMUstate(c, state, bytes, size) == fmi2OK);
    CHECK(fmi2DoStep(c, 1.0, 0.5, fmi2True) == fmi2OK);
    CHECK(fmi2GetReal(c, &vr_s, 1, &s1) == fmi2OK);
    CHECK(fmi2DeSerializeFMUstate(c, bytes, size, &copy) == fmi2OK);
    CHECK(fmi2SetFMUstate(c, copy) == fmi2OK);
    CHECK(fmi2DoStep(c, 1.0, 0.5, fmi2True) == fmi2OK);
    CHECK(fmi2GetReal(c, &vr_s, 1, &s2) == fmi2OK);
    CHECK(s1 == s2);
    CHECK(fmi2GetDirectionalDerivative(c, vr_ds, 2, vr_x, 1, &one, dv) == fmi2OK);
    CHECK(dv[0] == 0.0 && dv[1] == -4.0);
    bytes[size / 2] ^= 1; /* corrupted bytes are rejected */
    CHECK(fmi2DeSerializeFMUstate(c, bytes, size, &copy) == fmi2Error);
    CHECK(fmi2SetFMUstate(c, state) == fmi2OK); /* recovers from the error */
    CHECK(fmi2FreeFMUstate(c, &state) == fmi2OK && state == NULL);
    CHECK(fmi2FreeFMUstate(c, &copy) == fmi2OK);
    free(bytes);
    CHECK(fmi2DoStep(c, 1.0, -1.0, fmi2True) == fmi2Error);
    CHECK(fmi2Reset(c) == fmi2OK);
    initialize(c);
    CHECK(fmi2DoStep(c, 0.0, 0.1, fmi2True) == fmi2OK);
    CHECK(fmi2Terminate(c) == fmi2OK);
    fmi2FreeInstance(c);
}

static void failures_free_cleanly(void) {
    const fmi2ValueReference vr_m = 1, vr_hmin = 54, vr_rtol = 51;
    const fmi2Real bad_m = -1.0, big = 0.5, tight = 1e-12, nan_value = NAN;
    fmi2Component c = make(fmi2CoSimulation);
    if (!c) return;
    CHECK(fmi2SetReal(c, &vr_m, 1, &nan_value) == fmi2Error);
    fmi2FreeInstance(c);

    c = make(fmi2CoSimulation);
    CHECK(fmi2SetReal(c, &vr_m, 1, &bad_m) == fmi2OK);
    CHECK(fmi2EnterInitializationMode(c) == fmi2OK);
    CHECK(fmi2ExitInitializationMode(c) == fmi2Error);
    fmi2FreeInstance(c);

    c = make(fmi2CoSimulation);
    CHECK(fmi2SetReal(c, &vr_hmin, 1, &big) == fmi2OK);
    CHECK(fmi2SetReal(c, &vr_rtol, 1, &tight) == fmi2OK);
    initialize(c);
    CHECK(fmi2DoStep(c, 0.0, 1.0, fmi2True) == fmi2Error);
    fmi2FreeInstance(c);

    CHECK(fmi2Instantiate("harness", fmi2CoSimulation, "{wrong}", "", &callbacks, 0, 0) == NULL);
}

static void model_exchange(void) {
    fmi2Real x[3] = {0.5, 0.0, 0.0}, dx[3];
    fmi2EventInfo info;
    fmi2Boolean enter, stop;
    fmi2Component c = make(fmi2ModelExchange);
    if (!c) return;
    initialize(c);
    CHECK(fmi2NewDiscreteStates(c, &info) == fmi2OK && !info.newDiscreteStatesNeeded);
    CHECK(fmi2EnterContinuousTimeMode(c) == fmi2OK);
    CHECK(fmi2SetTime(c, 1.0) == fmi2OK);
    CHECK(fmi2SetContinuousStates(c, x, 3) == fmi2OK);
    CHECK(fmi2GetDerivatives(c, dx, 3) == fmi2OK);
    CHECK(dx[1] == -2.0 && dx[2] == 1.0);
    CHECK(fmi2CompletedIntegratorStep(c, fmi2True, &enter, &stop) == fmi2OK);
    CHECK(fmi2GetEventIndicators(c, NULL, 0) == fmi2OK);
    fmi2FreeInstance(c);
}

int main(void) {
    int i;
    co_simulation();
    failures_free_cleanly();
    model_exchange();
    for (i = 0; i < 200; i++) fmi2FreeInstance(make(i % 2 ? fmi2CoSimulation : fmi2ModelExchange));
    CHECK(messages > 0);
    printf("fmi2 harness: %d failure(s), %d message(s)\n", failures, messages);
    return failures == 0 ? 0 : 1;
}
