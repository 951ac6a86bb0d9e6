/*
 * C harness for the FMI 3.0 runtime, linked with the runtime and the fixture
 * model, meant to run under valgrind memcheck (see harness_fmi2.c).
 * Exits 0 when every check holds.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"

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

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                        fmi3String message) {
    (void)env;
    (void)status;
    (void)category;
    (void)message;
    messages++;
}

static fmi3Instance make_cs(fmi3Boolean event_mode) {
    fmi3Instance c = fmi3InstantiateCoSimulation("harness", TOKEN, "", fmi3False, fmi3False,
                                                 event_mode, fmi3False, NULL, 0, NULL,
                                                 log_message, NULL);
    CHECK(c != NULL);
    return c;
}

static void co_simulation(void) {
    const fmi3ValueReference vr_f = 30, vr_s = 10, vr_ds[2] = {20, 21}, vr_x = 10;
    const fmi3Float64 force = 0.3, one = 1.0;
    fmi3Float64 s1, s2, dv[2], row[1], last;
    fmi3Boolean event, stop, early;
    fmi3FMUState state = NULL, copy = NULL;
    size_t size = 0;
    fmi3Byte *bytes;
    int i;
    fmi3Instance c = make_cs(fmi3False);
    if (!c) return;
    CHECK(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK);
    CHECK(fmi3ExitInitializationMode(c) == fmi3OK);
    CHECK(fmi3SetFloat64(c, &vr_f, 1, &force, 1) == fmi3OK);
    for (i = 0; i < 100; i++)
        CHECK(fmi3DoStep(c, i * 0.01, 0.01, fmi3True, &event, &stop, &early, &last) == fmi3OK);
    CHECK(fmi3GetFMUState(c, &state) == fmi3OK);
    CHECK(fmi3SerializedFMUStateSize(c, state, &size) == fmi3OK);
    bytes = (fmi3Byte *)malloc(size);
    CHECK(fmi3SerializeFMUState(c, state, bytes, size) == fmi3OK);
    CHECK(fmi3DoStep(c, 1.0, 0.5, fmi3True, &event, &stop, &early, &last) == fmi3OK);
    CHECK(last == 1.5);
    CHECK(fmi3GetFloat64(c, &vr_s, 1, &s1, 1) == fmi3OK);
    CHECK(fmi3DeserializeFMUState(c, bytes, size, &copy) == fmi3OK);
    CHECK(fmi3SetFMUState(c, copy) == fmi3OK);
    CHECK(fmi3DoStep(c, 1.0, 0.5, fmi3True, &event, &stop, &early, &last) == fmi3OK);
    CHECK(fmi3GetFloat64(c, &vr_s, 1, &s2, 1) == fmi3OK);
    CHECK(s1 == s2);
    CHECK(fmi3GetDirectionalDerivative(c, vr_ds, 2, &vr_x, 1, &one, 1, dv, 2) == fmi3OK);
    CHECK(dv[0] == 0.0 && dv[1] == -4.0);
    CHECK(fmi3GetAdjointDerivative(c, &vr_ds[1], 1, &vr_x, 1, &one, 1, row, 1) == fmi3OK);
    CHECK(row[0] == -4.0);
    CHECK(fmi3DeserializeFMUState(c, bytes, size / 2, &copy) == fmi3Error);
    CHECK(fmi3SetFMUState(c, state) == fmi3OK);
    CHECK(fmi3FreeFMUState(c, &state) == fmi3OK && state == NULL);
    CHECK(fmi3FreeFMUState(c, &copy) == fmi3OK);
    free(bytes);
    CHECK(fmi3DoStep(c, 1.0, 0.0, fmi3True, &event, &stop, &early, &last) == fmi3Error);
    CHECK(fmi3Reset(c) == fmi3OK);
    CHECK(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK);
    CHECK(fmi3ExitInitializationMode(c) == fmi3OK);
    CHECK(fmi3Terminate(c) == fmi3OK);
    fmi3FreeInstance(c);
}

static void failures_free_cleanly(void) {
    const fmi3ValueReference vr_k = 2, vr_steps = 57;
    const fmi3Float64 bad_k = -1.0;
    const fmi3Int32 zero = 0;
    fmi3Instance c = make_cs(fmi3True);
    if (!c) return;
    CHECK(fmi3SetFloat64(c, &vr_k, 1, &bad_k, 1) == fmi3OK);
    CHECK(fmi3SetInt32(c, &vr_steps, 1, &zero, 1) == fmi3OK);
    CHECK(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK);
    CHECK(fmi3ExitInitializationMode(c) == fmi3Error);
    fmi3FreeInstance(c);
    CHECK(fmi3InstantiateModelExchange("harness", "{wrong}", "", 0, 0, NULL, log_message) == NULL);
    CHECK(fmi3InstantiateScheduledExecution("harness", TOKEN, "", 0, 0, NULL, log_message, NULL,
                                            NULL, NULL) == NULL);
}

static void model_exchange(void) {
    fmi3Float64 x[3] = {0.5, 0.0, 0.0}, dx[3];
    fmi3Boolean need, stop, nominals, values, defined, enter;
    fmi3Float64 next;
    size_t n = 0;
    fmi3Instance c = fmi3InstantiateModelExchange("harness", TOKEN, "", 0, 0, NULL, log_message);
    CHECK(c != NULL);
    if (!c) return;
    CHECK(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK);
    CHECK(fmi3ExitInitializationMode(c) == fmi3OK);
    CHECK(fmi3UpdateDiscreteStates(c, &need, &stop, &nominals, &values, &defined, &next) ==
          fmi3OK);
    CHECK(fmi3EnterContinuousTimeMode(c) == fmi3OK);
    CHECK(fmi3GetNumberOfContinuousStates(c, &n) == fmi3OK && n == 3);
    CHECK(fmi3SetTime(c, 1.0) == fmi3OK);
    CHECK(fmi3SetContinuousStates(c, x, 3) == fmi3OK);
    CHECK(fmi3GetContinuousStateDerivatives(c, dx, 3) == fmi3OK);
    CHECK(dx[1] == -2.0 && dx[2] == 1.0);
    CHECK(fmi3CompletedIntegratorStep(c, fmi3True, &enter, &stop) == fmi3OK);
    fmi3FreeInstance(c);
}

int main(void) {
    int i;
    co_simulation();
    failures_free_cleanly();
    model_exchange();
    for (i = 0; i < 200; i++) fmi3FreeInstance(make_cs(i % 2 == 0));
    CHECK(messages > 0);
    printf("fmi3 harness: %d failure(s), %d message(s)\n", failures, messages);
    return failures == 0 ? 0 : 1;
}
