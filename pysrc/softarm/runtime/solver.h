/*
 * solver.h -- the embedded Co-Simulation integrators: adaptive
 * Dormand-Prince 5(4) and fixed-step classical Runge-Kutta 4.
 *
 * Independent of FMI and of the model: the right-hand side is a callback,
 * all memory is owned by the caller, and failures are reported as a message
 * in the Solver struct (no static mutable state).
 */
#ifndef SOFTARM_SOLVER_H
#define SOFTARM_SOLVER_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* xdot = f(t, x); returns 0 on success. */
typedef int (*SolverRhs)(void *context, double t, const double *x, double *xdot);

typedef struct {
    int method;        /* SOLVER_METHOD_DOPRI5 or SOLVER_METHOD_RK4 (model.h) */
    double rel_tol;
    double abs_tol;
    double h_init;     /* 0 = automatic */
    double h_min;
    double h_max;      /* 0 = no limit */
    double fixed_step;
    double max_steps;  /* internal steps allowed per call of solver_advance */
} SolverOptions;

/* What the integrator carries from one communication step to the next;
 * part of the FMU state so that a restored state continues bit for bit. */
typedef struct {
    double h;        /* DOPRI5 step size for the next step, 0 = not yet known */
    double err_old;  /* last accepted error norm (PI step-size controller) */
} SolverMemory;

typedef struct {
    int n;
    double *work;          /* solver_work_size(n) doubles, owned by the caller */
    SolverMemory memory;
    unsigned long steps;   /* statistics since solver_init */
    unsigned long rejected;
    unsigned long rhs_calls;
    char message[256];     /* reason of the last failure */
} Solver;

enum { SOLVER_OK = 0, SOLVER_FAILED = 1 };

/* Number of doubles of work space solver_init needs for n states. */
size_t solver_work_size(int n);

/* Attach work space (solver_work_size(n) doubles) and forget any memory. */
void solver_init(Solver *solver, int n, double *work);

/* 1 if `memory` is something solver_advance can have left (used to check a
 * restored FMU state): h = 0 or finite and > 0, err_old in [1e-4, 1]. */
int solver_memory_valid(const SolverMemory *memory);

/* Forget the step size carried between calls (after a reset). */
void solver_reset_memory(Solver *solver);

/*
 * Advance x from *t to t_end (> *t) with f, holding everything else constant.
 * xdot_start is f(*t, x) if the caller has it, else NULL.
 * On success *t == t_end exactly and x is the new state; when the method
 * has f(t_end, x) for free (DOPRI5, first same as last) it is written to
 * xdot_end [n] and *xdot_end_valid = 1, else *xdot_end_valid = 0.
 * On failure returns SOLVER_FAILED with a message naming the time; *t and x
 * are then the last accepted point.
 */
int solver_advance(Solver *solver, const SolverOptions *options, SolverRhs f,
                   void *context, double *t, double *x, double t_end,
                   const double *xdot_start, double *xdot_end, int *xdot_end_valid);

#ifdef __cplusplus
}
#endif

#endif /* SOFTARM_SOLVER_H */
