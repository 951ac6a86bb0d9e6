/*
 * Cost of fmi2DoStep in C, without any importer overhead: link it with the
 * runtime and any model.c (the fixture, or the sources/ of an exported FMU):
 *
 *   gcc -std=c99 -O2 -I<runtime> -I<fmi headers> <runtime>/{instance,variables,solver,
 *       snapshot,fmi2Functions}.c model.c [model_casadi.c] bench_dostep.c -lm -o bench
 *   ./bench <input vr> <input value> <steps> <step size>
 *
 * Prints the mean time per doStep (best of 5 runs) and the model's
 * derivative evaluations per doStep. The default tolerances of the model
 * are used.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "fmi2Functions.h"
#include "instance.h"

static void quiet(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                  fmi2String category, fmi2String message, ...) {
    (void)env;
    (void)name;
    (void)status;
    (void)category;
    printf("%s\n", message);
}

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv) {
    const fmi2CallbackFunctions callbacks = {quiet, calloc, free, NULL, NULL};
    fmi2ValueReference vr = argc > 1 ? (fmi2ValueReference)atoi(argv[1]) : 30u;
    fmi2Real value = argc > 2 ? atof(argv[2]) : 0.3;
    long steps = argc > 3 ? atol(argv[3]) : 20000, i;
    double h = argc > 4 ? atof(argv[4]) : 1e-3, best = 1e30;
    unsigned long rhs = 0;
    int run;
    for (run = 0; run < 5; run++) {
        fmi2Component c = fmi2Instantiate("bench", fmi2CoSimulation, MODEL_INFO.token, "",
                                          &callbacks, fmi2False, fmi2False);
        double t0, elapsed;
        if (!c || fmi2SetupExperiment(c, fmi2False, 0, 0, fmi2False, 0) != fmi2OK ||
            fmi2EnterInitializationMode(c) != fmi2OK || fmi2SetReal(c, &vr, 1, &value) ||
            fmi2ExitInitializationMode(c) != fmi2OK)
            return 1;
        t0 = now();
        for (i = 0; i < steps; i++)
            if (fmi2DoStep(c, i * h, h, fmi2True) != fmi2OK) return 2;
        elapsed = now() - t0;
        if (elapsed < best) best = elapsed;
        rhs = ((Instance *)c)->solver.rhs_calls;
        fmi2FreeInstance(c);
    }
    printf("%s: %.3f us per doStep of %g s (best of 5, %ld steps), %.2f derivative "
           "evaluations per doStep\n",
           MODEL_INFO.model_name, 1e6 * best / steps, h, steps, (double)rhs / steps);
    return 0;
}
