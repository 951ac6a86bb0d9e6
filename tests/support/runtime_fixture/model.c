/*
 * A hand-written model implementing model.h, to test the FMI runtime alone.
 *
 * Damped oscillator driven through an input, plus a clock state:
 *   der(s) = v
 *   der(v) = (G F - c v - k s) / m,   G = gain * (enableInput ? 1 : 0)
 *   der(w) = t                        (checks that the time reaches f)
 * outputs y_s = s, y_v = v + d G F (direct feedthrough, so D != 0).
 * Checks: m > 0 and k >= 0.
 */
#include "model.h"

enum { P_M, P_K, P_C, P_S0, P_V0, P_D, P_ENABLE, P_GAIN, NP };

static const ModelVariable variables[] = {
    {"time", 0, MODEL_TIME, MODEL_REAL, 0},
    {"m", 1, MODEL_PARAMETER, MODEL_REAL, P_M},
    {"k", 2, MODEL_PARAMETER, MODEL_REAL, P_K},
    {"c", 3, MODEL_PARAMETER, MODEL_REAL, P_C},
    {"s0", 4, MODEL_PARAMETER, MODEL_REAL, P_S0},
    {"v0", 5, MODEL_PARAMETER, MODEL_REAL, P_V0},
    {"d", 6, MODEL_PARAMETER, MODEL_REAL, P_D},
    {"enableInput", 7, MODEL_PARAMETER, MODEL_BOOLEAN, P_ENABLE},
    {"gain", 8, MODEL_PARAMETER, MODEL_INTEGER, P_GAIN},
    {"s", 10, MODEL_STATE, MODEL_REAL, 0},
    {"v", 11, MODEL_STATE, MODEL_REAL, 1},
    {"w", 12, MODEL_STATE, MODEL_REAL, 2},
    {"der(s)", 20, MODEL_DERIVATIVE, MODEL_REAL, 0},
    {"der(v)", 21, MODEL_DERIVATIVE, MODEL_REAL, 1},
    {"der(w)", 22, MODEL_DERIVATIVE, MODEL_REAL, 2},
    {"F", 30, MODEL_INPUT, MODEL_REAL, 0},
    {"y_s", 40, MODEL_OUTPUT, MODEL_REAL, 0},
    {"y_v", 41, MODEL_OUTPUT, MODEL_REAL, 1},
    {"solver.method", 50, MODEL_SOLVER, MODEL_INTEGER, SOLVER_METHOD},
    {"solver.relTol", 51, MODEL_SOLVER, MODEL_REAL, SOLVER_REL_TOL},
    {"solver.absTol", 52, MODEL_SOLVER, MODEL_REAL, SOLVER_ABS_TOL},
    {"solver.hInit", 53, MODEL_SOLVER, MODEL_REAL, SOLVER_H_INIT},
    {"solver.hMin", 54, MODEL_SOLVER, MODEL_REAL, SOLVER_H_MIN},
    {"solver.hMax", 55, MODEL_SOLVER, MODEL_REAL, SOLVER_H_MAX},
    {"solver.fixedStep", 56, MODEL_SOLVER, MODEL_REAL, SOLVER_FIXED_STEP},
    {"solver.maxSteps", 57, MODEL_SOLVER, MODEL_INTEGER, SOLVER_MAX_STEPS},
};

static const double p_start[NP] = {1.0, 4.0, 0.4, 1.0, 0.0, 0.5, 1.0, 2.0};
static const double u_start[1] = {0.0};
static const double solver_start[SOLVER_NUM_SETTINGS] = {
    SOLVER_METHOD_DOPRI5, 1e-6, 1e-9, 0.0, 0.0, 0.0, 1e-3, 100000.0};

static const char *const check_messages[] = {
    "m must be > 0 (parameter m, the mass)",
    "k must be >= 0 (parameter k, the stiffness)",
};

static int checks(const double *p, double *ok) {
    ok[0] = p[P_M] > 0.0;
    ok[1] = p[P_K] >= 0.0;
    return 0;
}

static double input_gain(const double *p) { return p[P_GAIN] * (p[P_ENABLE] != 0.0 ? 1.0 : 0.0); }

static int initial_states(const double *p, double *x0) {
    x0[0] = p[P_S0];
    x0[1] = p[P_V0];
    x0[2] = 0.0;
    return 0;
}

static int derivatives(double t, const double *x, const double *u, const double *p,
                       double *xdot) {
    xdot[0] = x[1];
    xdot[1] = (input_gain(p) * u[0] - p[P_C] * x[1] - p[P_K] * x[0]) / p[P_M];
    xdot[2] = t;
    return 0;
}

static int outputs(double t, const double *x, const double *u, const double *p, double *y) {
    (void)t;
    y[0] = x[0];
    y[1] = x[1] + p[P_D] * input_gain(p) * u[0];
    return 0;
}

static int jacobian(double t, const double *x, const double *u, const double *p, double *A,
                    double *B, double *C, double *D) {
    int i;
    (void)t;
    (void)x;
    (void)u;
    for (i = 0; i < 9; i++) A[i] = 0.0;
    /* column-major: A[row + 3 * column] */
    A[0 + 3 * 1] = 1.0;
    A[1 + 3 * 0] = -p[P_K] / p[P_M];
    A[1 + 3 * 1] = -p[P_C] / p[P_M];
    B[0] = 0.0;
    B[1] = input_gain(p) / p[P_M];
    B[2] = 0.0;
    for (i = 0; i < 6; i++) C[i] = 0.0;
    C[0 + 2 * 0] = 1.0;
    C[1 + 2 * 1] = 1.0;
    D[0] = 0.0;
    D[1] = p[P_D] * input_gain(p);
    return 0;
}

const ModelInfo MODEL_INFO = {
    "RuntimeFixture.Oscillator",
    "RuntimeFixture",
    "{8c4e810f-3df3-4a00-8276-176fa3c9f000}",
    3, /* nx */
    1, /* nu */
    NP,
    2, /* ny */
    (int)(sizeof variables / sizeof variables[0]),
    variables,
    p_start,
    u_start,
    solver_start,
    2,
    check_messages,
    checks,
    initial_states,
    derivatives,
    outputs,
    jacobian,
};
