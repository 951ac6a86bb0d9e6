/*
 * model.h -- the contract between the generic SoftArm FMI runtime and the
 * small, generated, model-specific code (model.c + CasADi functions).
 *
 * The runtime (fmi2Functions.c, fmi3Functions.c, solver.c, instance.c) is the
 * same for every FMU; only model.c and the CasADi-generated file differ.
 * model.c defines exactly one object:  const ModelInfo MODEL_INFO;
 *
 * Conventions
 * - All vectors are dense double arrays. Matrices are dense, column-major.
 * - Boolean and Integer variables are stored as doubles (0.0 / 1.0, or an
 *   integral value) in the same arrays; `type` says how FMI exposes them.
 * - The generated functions have no static mutable state (two instances at
 *   once are independent) and return 0 on success, non-zero on failure.
 * - Variables in MODEL_INFO.variables are sorted by value reference, and the
 *   value references are the ones written into modelDescription.xml.
 */
#ifndef SOFTARM_MODEL_H
#define SOFTARM_MODEL_H

#include "glibc_baseline.h" /* libm symbol versions of the glibc 2.17 baseline */

#ifdef __cplusplus
extern "C" {
#endif

/* Role of a variable; `index` points into the array named here. */
typedef enum {
    MODEL_TIME = 0,        /* the independent variable; index unused       */
    MODEL_PARAMETER = 1,   /* p[index], causality parameter, fixed         */
    MODEL_STATE = 2,       /* x[index], continuous state                   */
    MODEL_DERIVATIVE = 3,  /* xdot[index], der(x[index])                   */
    MODEL_INPUT = 4,       /* u[index], continuous input                   */
    MODEL_OUTPUT = 5,      /* y[index], continuous output                  */
    MODEL_SOLVER = 6       /* solver[index], a SolverSetting (CS only)     */
} ModelVarKind;

typedef enum {
    MODEL_REAL = 0,    /* fmi2Real / fmi3Float64 */
    MODEL_INTEGER = 1, /* fmi2Integer / fmi3Int32 */
    MODEL_BOOLEAN = 2  /* fmi2Boolean / fmi3Boolean */
} ModelVarType;

/* Settings of the embedded Co-Simulation integrator, exposed as parameters.
 * The exporter writes them into modelDescription.xml (names "solver.*")
 * and their defaults into MODEL_INFO.solver_start. Keep this enum in sync
 * with softarm.exporter (a test checks it). */
typedef enum {
    SOLVER_METHOD = 0,     /* Integer: 1 = Dormand-Prince 5(4) adaptive, 2 = RK4 fixed step */
    SOLVER_REL_TOL = 1,    /* Real: relative tolerance (DOPRI5)                   */
    SOLVER_ABS_TOL = 2,    /* Real: absolute tolerance (DOPRI5)                   */
    SOLVER_H_INIT = 3,     /* Real: initial step size, 0 = automatic [s]          */
    SOLVER_H_MIN = 4,      /* Real: step size below which DOPRI5 fails [s]        */
    SOLVER_H_MAX = 5,      /* Real: largest internal step, 0 = no limit [s]       */
    SOLVER_FIXED_STEP = 6, /* Real: RK4 internal step (<= communication step) [s] */
    SOLVER_MAX_STEPS = 7,  /* Integer: internal steps allowed per doStep          */
    SOLVER_NUM_SETTINGS = 8
} SolverSetting;

#define SOLVER_METHOD_DOPRI5 1
#define SOLVER_METHOD_RK4 2

/* Bounds of the settings (inclusive; the modelDescription's min/max, kept in
 * sync with softarm.exporter.solver_settings by a test; reasons in
 * docs/runtime.md). hInit, hMin and hMax must be >= 0. */
#define SOLVER_REL_TOL_MIN 1.0e-14  /* above Hairer's 10 * unit roundoff */
#define SOLVER_REL_TOL_MAX 0.1
#define SOLVER_ABS_TOL_MIN 1.0e-16
#define SOLVER_ABS_TOL_MAX 1.0
#define SOLVER_FIXED_STEP_MIN 1.0e-9
#define SOLVER_MAX_STEPS_MAX 1000000.0 /* bounds the time one doStep can take */

typedef struct {
    const char *name;   /* the modelDescription name, e.g. "q", "der(seg.q)", "solver.relTol" */
    unsigned int vr;    /* value reference */
    ModelVarKind kind;
    ModelVarType type;
    int index;          /* position in p, x, xdot, u, y or solver (see ModelVarKind) */
} ModelVariable;

typedef struct {
    const char *model_name;        /* Modelica class name, e.g. "SoftArm.Plant" */
    const char *model_identifier;  /* e.g. "SoftArm_Plant" (binary and function prefix) */
    const char *token;             /* FMI 2 guid / FMI 3 instantiationToken, "{...}" */

    int nx;  /* states */
    int nu;  /* inputs */
    int np;  /* parameters (Real, Integer and Boolean, in one array) */
    int ny;  /* outputs */

    int nvariables;
    const ModelVariable *variables;   /* sorted by vr */

    const double *p_start;       /* [np] parameter defaults */
    const double *u_start;       /* [nu] input start values */
    const double *solver_start;  /* [SOLVER_NUM_SETTINGS] solver defaults */

    /* Parameter checks from the Modelica asserts. checks(p, ok) sets
     * ok[i] = 1.0 when check i holds, 0.0 when it is violated; the runtime
     * logs check_messages[i] (which names the parameter) and fails
     * initialization for every violated one. */
    int nchecks;
    const char *const *check_messages;
    int (*checks)(const double *p, double *ok);

    /* x0 = initial_states(p) */
    int (*initial_states)(const double *p, double *x0);
    /* xdot = f(t, x, u, p) */
    int (*derivatives)(double t, const double *x, const double *u,
                       const double *p, double *xdot);
    /* y = g(t, x, u, p) */
    int (*outputs)(double t, const double *x, const double *u,
                   const double *p, double *y);
    /* Dense Jacobians at (t, x, u, p): A = df/dx [nx*nx], B = df/du [nx*nu],
     * C = dg/dx [ny*nx], D = dg/du [ny*nu], all column-major. */
    int (*jacobian)(double t, const double *x, const double *u,
                    const double *p, double *A, double *B, double *C,
                    double *D);
} ModelInfo;

extern const ModelInfo MODEL_INFO;

#ifdef __cplusplus
}
#endif

#endif /* SOFTARM_MODEL_H */
