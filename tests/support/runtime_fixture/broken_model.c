/*
 * A deliberately inconsistent model table (for the runtime's table check):
 * value references out of order, an index outside its array and an Integer
 * state. Instantiation must fail and report all three problems.
 */
#include <stddef.h>

#include "model.h"

static const ModelVariable variables[] = {
    {"time", 0, MODEL_TIME, MODEL_REAL, 0},
    {"b", 5, MODEL_PARAMETER, MODEL_REAL, 0},
    {"a", 3, MODEL_PARAMETER, MODEL_REAL, 1},
    {"x", 10, MODEL_STATE, MODEL_INTEGER, 0},
    {"y", 20, MODEL_OUTPUT, MODEL_REAL, 4},
};

static const double p_start[2] = {1.0, 2.0};
static const double solver_start[SOLVER_NUM_SETTINGS] = {1, 1e-6, 1e-9, 0, 0, 0, 1e-3, 1000};

static int initial_states(const double *p, double *x0) {
    x0[0] = p[0];
    return 0;
}

static int derivatives(double t, const double *x, const double *u, const double *p,
                       double *xdot) {
    (void)t;
    (void)u;
    xdot[0] = -p[1] * x[0];
    return 0;
}

static int outputs(double t, const double *x, const double *u, const double *p, double *y) {
    (void)t;
    (void)u;
    (void)p;
    y[0] = x[0];
    return 0;
}

const ModelInfo MODEL_INFO = {
    "RuntimeFixture.Broken", "RuntimeFixture", "{8c4e810f-3df3-4a00-8276-176fa3c9f000}",
    1, 0, 2, 1,
    (int)(sizeof variables / sizeof variables[0]), variables,
    p_start, NULL, solver_start,
    0, NULL, NULL,
    initial_states, derivatives, outputs, NULL,
};
