/*
 * solver.c -- Dormand-Prince 5(4) with Hairer's step-size control (PI
 * controller, automatic initial step) and classical RK4 with a fixed step.
 * Reference: Hairer, Norsett, Wanner, Solving ODEs I, section II.4 and the
 * DOPRI5 code described there.
 */
#include "solver.h"
#include "model.h"

#include <float.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

/* Step-size controller constants of Hairer's DOPRI5. */
#define SAFETY 0.9
#define FAC_MIN 0.2   /* largest shrink factor 1/5 */
#define FAC_MAX 10.0  /* largest growth factor */
#define BETA 0.04     /* PI stabilisation */
#define ERR_OLD_MIN 1.0e-4
/* A step this close to the end of the interval is stretched onto it instead
 * of leaving a tiny last step; its error is still controlled. */
#define STRETCH 1.01

enum { STAGES = 7 };

size_t solver_work_size(int n) { return (size_t)(STAGES + 2) * (size_t)(n > 0 ? n : 1); }

void solver_reset_memory(Solver *solver) {
    solver->memory.h = 0.0;
    solver->memory.err_old = ERR_OLD_MIN;
}

int solver_memory_valid(const SolverMemory *memory) {
    /* What solver_advance can leave behind: h = 0 (unknown) or a finite
     * positive proposal, err_old = max(accepted error, ERR_OLD_MIN) with
     * accepted errors <= 1. (An h below solver.hMin makes the next step fail
     * with a message, as it would have without the save and restore.) */
    int h_ok = memory->h == 0.0 || (isfinite(memory->h) && memory->h > 0.0);
    return h_ok && memory->err_old >= ERR_OLD_MIN && memory->err_old <= 1.0;
}

void solver_init(Solver *solver, int n, double *work) {
    solver->n = n;
    solver->work = work;
    solver->steps = solver->rejected = solver->rhs_calls = 0;
    solver->message[0] = '\0';
    solver_reset_memory(solver);
}

static int fail(Solver *solver, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;

static int fail(Solver *solver, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vsnprintf(solver->message, sizeof solver->message, format, args);
    va_end(args);
    return SOLVER_FAILED;
}

static int call_rhs(Solver *s, SolverRhs f, void *ctx, double t, const double *x, double *xdot) {
    int status;
    s->rhs_calls++;
    status = f(ctx, t, x, xdot);
    if (status != 0) {
        snprintf(s->message, sizeof s->message,
                 "the model's derivative function failed (status %d) at t = %.17g", status, t);
        return SOLVER_FAILED;
    }
    return SOLVER_OK;
}

/* Weighted RMS norm of v with weights atol + rtol * max(|a|, |b|). */
static double error_norm(int n, const double *v, const double *a, const double *b,
                         double rtol, double atol) {
    double sum = 0.0;
    int i;
    for (i = 0; i < n; i++) {
        double scale = atol + rtol * fmax(fabs(a[i]), fabs(b[i]));
        double r = v[i] / scale;
        sum += r * r;
    }
    return n > 0 ? sqrt(sum / n) : 0.0;
}

static int all_finite(int n, const double *v) {
    int i;
    for (i = 0; i < n; i++) {
        if (!isfinite(v[i])) return 0;
    }
    return 1;
}

/* Hairer's starting step size (DOPRI5 "hinit"), order 5. Uses k[1] and xs
 * as scratch. */
static int initial_step(Solver *s, const SolverOptions *o, SolverRhs f, void *ctx, double t,
                        const double *x, const double *f0, double *scratch_x,
                        double *scratch_f, double span, double *h_out) {
    int n = s->n, i;
    double d0, d1, d2, h0, h1, dmax;
    d0 = error_norm(n, x, x, x, o->rel_tol, o->abs_tol);
    d1 = error_norm(n, f0, x, x, o->rel_tol, o->abs_tol);
    h0 = (d0 < 1.0e-5 || d1 < 1.0e-5) ? 1.0e-6 : 0.01 * (d0 / d1);
    h0 = fmin(h0, span);
    if (o->h_max > 0.0) h0 = fmin(h0, o->h_max);
    for (i = 0; i < n; i++) scratch_x[i] = x[i] + h0 * f0[i];
    if (call_rhs(s, f, ctx, t + h0, scratch_x, scratch_f) != SOLVER_OK) return SOLVER_FAILED;
    for (i = 0; i < n; i++) scratch_x[i] = (scratch_f[i] - f0[i]);
    d2 = error_norm(n, scratch_x, x, x, o->rel_tol, o->abs_tol) / h0;
    dmax = fmax(d1, d2);
    h1 = dmax <= 1.0e-15 ? fmax(1.0e-6, h0 * 1.0e-3) : pow(0.01 / dmax, 0.2);
    *h_out = fmin(100.0 * h0, h1);
    if (!(*h_out > 0.0) || !isfinite(*h_out)) *h_out = h0;
    return SOLVER_OK;
}

/* Dormand-Prince 5(4) coefficients. */
static const double C2 = 1.0 / 5.0, C3 = 3.0 / 10.0, C4 = 4.0 / 5.0, C5 = 8.0 / 9.0;
static const double A21 = 1.0 / 5.0;
static const double A31 = 3.0 / 40.0, A32 = 9.0 / 40.0;
static const double A41 = 44.0 / 45.0, A42 = -56.0 / 15.0, A43 = 32.0 / 9.0;
static const double A51 = 19372.0 / 6561.0, A52 = -25360.0 / 2187.0, A53 = 64448.0 / 6561.0,
                    A54 = -212.0 / 729.0;
static const double A61 = 9017.0 / 3168.0, A62 = -355.0 / 33.0, A63 = 46732.0 / 5247.0,
                    A64 = 49.0 / 176.0, A65 = -5103.0 / 18656.0;
static const double A71 = 35.0 / 384.0, A73 = 500.0 / 1113.0, A74 = 125.0 / 192.0,
                    A75 = -2187.0 / 6784.0, A76 = 11.0 / 84.0;
static const double E1 = 71.0 / 57600.0, E3 = -71.0 / 16695.0, E4 = 71.0 / 1920.0,
                    E5 = -17253.0 / 339200.0, E6 = 22.0 / 525.0, E7 = -1.0 / 40.0;

/* One DOPRI5 step of size h from (t, x) with k[0] = f(t, x): writes the new
 * state to xnew, f(t_new, xnew) to k[6] and the weighted error norm. */
static int dopri5_step(Solver *s, const SolverOptions *o, SolverRhs f, void *ctx, double t,
                       double t_new, double h, const double *x, double **k, double *xs,
                       double *xnew, double *err) {
    int n = s->n, i;
    for (i = 0; i < n; i++) xs[i] = x[i] + h * A21 * k[0][i];
    if (call_rhs(s, f, ctx, t + C2 * h, xs, k[1])) return SOLVER_FAILED;
    for (i = 0; i < n; i++) xs[i] = x[i] + h * (A31 * k[0][i] + A32 * k[1][i]);
    if (call_rhs(s, f, ctx, t + C3 * h, xs, k[2])) return SOLVER_FAILED;
    for (i = 0; i < n; i++) xs[i] = x[i] + h * (A41 * k[0][i] + A42 * k[1][i] + A43 * k[2][i]);
    if (call_rhs(s, f, ctx, t + C4 * h, xs, k[3])) return SOLVER_FAILED;
    for (i = 0; i < n; i++)
        xs[i] = x[i] + h * (A51 * k[0][i] + A52 * k[1][i] + A53 * k[2][i] + A54 * k[3][i]);
    if (call_rhs(s, f, ctx, t + C5 * h, xs, k[4])) return SOLVER_FAILED;
    for (i = 0; i < n; i++)
        xs[i] = x[i] + h * (A61 * k[0][i] + A62 * k[1][i] + A63 * k[2][i] + A64 * k[3][i] +
                            A65 * k[4][i]);
    if (call_rhs(s, f, ctx, t + h, xs, k[5])) return SOLVER_FAILED;
    for (i = 0; i < n; i++)
        xnew[i] = x[i] + h * (A71 * k[0][i] + A73 * k[2][i] + A74 * k[3][i] + A75 * k[4][i] +
                              A76 * k[5][i]);
    /* Evaluated at t_new itself (not t + h) so that k[6] is bit for bit what
     * a fresh evaluation at the communication point would give. */
    if (call_rhs(s, f, ctx, t_new, xnew, k[6])) return SOLVER_FAILED;
    for (i = 0; i < n; i++)
        xs[i] = h * (E1 * k[0][i] + E3 * k[2][i] + E4 * k[3][i] + E5 * k[4][i] + E6 * k[5][i] +
                     E7 * k[6][i]);
    *err = error_norm(n, xs, x, xnew, o->rel_tol, o->abs_tol);
    return SOLVER_OK;
}

static int dopri5_advance(Solver *s, const SolverOptions *o, SolverRhs f, void *ctx, double *t_io,
                          double *x, double t_end, const double *xdot_start, double *xdot_end,
                          int *xdot_end_valid) {
    int n = s->n, i, last_rejected = 0, nonfinite = 0;
    double *k[STAGES], *xs, *xnew, *swap;
    double t = *t_io, h = s->memory.h, steps = 0.0;
    const double expo = 0.2 - BETA * 0.75;

    for (i = 0; i < STAGES; i++) k[i] = s->work + (size_t)i * n;
    xs = s->work + (size_t)STAGES * n;
    xnew = xs + n;

    if (xdot_start)
        memcpy(k[0], xdot_start, sizeof(double) * (size_t)n);
    else if (call_rhs(s, f, ctx, t, x, k[0]))
        return SOLVER_FAILED;
    if (!all_finite(n, k[0]))
        return fail(s, "the derivatives are not finite at t = %.17g", t);

    if (!(h > 0.0)) {
        if (o->h_init > 0.0)
            h = o->h_init;
        else if (initial_step(s, o, f, ctx, t, x, k[0], xs, k[1], t_end - t, &h))
            return SOLVER_FAILED;
    }
    if (o->h_max > 0.0) h = fmin(h, o->h_max);

    while (t < t_end) {
        double h_step = h, t_new, err, fac, fac11;
        int last = 0;
        *t_io = t;
        if (steps >= o->max_steps)
            return fail(s, "maximum number of internal steps reached at t = %.17g (solver.maxSteps = %.0f)",
                        t, o->max_steps);
        if (h < o->h_min || t + h == t)
            return fail(s, "step size underflow at t = %.17g (h = %g%s)", t, h,
                        nonfinite ? "; the derivatives are not finite along the step"
                                  : " below solver.hMin or the time resolution");
        if (t + STRETCH * h_step >= t_end) {
            h_step = t_end - t;
            last = 1;
        }
        t_new = last ? t_end : t + h_step;
        if (dopri5_step(s, o, f, ctx, t, t_new, h_step, x, k, xs, xnew, &err)) return SOLVER_FAILED;
        steps += 1.0;
        s->steps++;
        if (!isfinite(err) || !all_finite(n, xnew)) {
            /* The model is not defined along this step: back off hard. */
            nonfinite = 1;
            h = FAC_MIN * h_step;
            last_rejected = 1;
            s->rejected++;
            continue;
        }
        nonfinite = 0;
        fac11 = pow(err, expo);
        if (err <= 1.0) {
            double h_new;
            fac = fac11 / pow(s->memory.err_old, BETA);
            fac = fmax(1.0 / FAC_MAX, fmin(1.0 / FAC_MIN, fac / SAFETY));
            h_new = h_step / fac;
            if (last_rejected) h_new = fmin(h_new, h_step);
            s->memory.err_old = fmax(err, ERR_OLD_MIN);
            /* A step cut short to hit t_end says little about the step the
             * solution allows: keep the longer proposal for the next call. */
            h = (last && h_step < h) ? fmin(h, fmax(h_new, h_step)) : h_new;
            if (o->h_max > 0.0) h = fmin(h, o->h_max);
            memcpy(x, xnew, sizeof(double) * (size_t)n);
            swap = k[0];
            k[0] = k[6];
            k[6] = swap;
            t = t_new;
            last_rejected = 0;
        } else {
            h = h_step / fmin(1.0 / FAC_MIN, fac11 / SAFETY);
            last_rejected = 1;
            s->rejected++;
        }
    }
    s->memory.h = h;
    *t_io = t_end;
    memcpy(xdot_end, k[0], sizeof(double) * (size_t)n);
    *xdot_end_valid = 1;
    return SOLVER_OK;
}

static int rk4_advance(Solver *s, const SolverOptions *o, SolverRhs f, void *ctx, double *t_io,
                       double *x, double t_end, const double *xdot_start, int *xdot_end_valid) {
    int n = s->n, i, have_k1 = xdot_start != NULL;
    double *k1 = s->work, *k2 = k1 + n, *k3 = k2 + n, *k4 = k3 + n, *xs = k4 + n;
    double t0 = *t_io, span = t_end - t0, hf = o->fixed_step, needed;
    long step;

    /* Number of steps, the last one shortened onto t_end (a remainder below
     * 1e-9 fixed steps is merged into the previous step). */
    needed = ceil(span / hf - 1.0e-9);
    if (needed < 1.0) needed = 1.0;
    if (needed > o->max_steps)
        return fail(s, "RK4 needs more internal steps than solver.maxSteps from t = %.17g (%.0f steps)",
                    t0, needed);
    if (have_k1) memcpy(k1, xdot_start, sizeof(double) * (size_t)n);

    for (step = 0; step < (long)needed; step++) {
        double t = t0 + step * hf;
        double t_next = (step + 1 == (long)needed) ? t_end : t0 + (step + 1) * hf;
        double h = t_next - t;
        if (!have_k1 && call_rhs(s, f, ctx, t, x, k1)) goto failed;
        for (i = 0; i < n; i++) xs[i] = x[i] + 0.5 * h * k1[i];
        if (call_rhs(s, f, ctx, t + 0.5 * h, xs, k2)) goto failed;
        for (i = 0; i < n; i++) xs[i] = x[i] + 0.5 * h * k2[i];
        if (call_rhs(s, f, ctx, t + 0.5 * h, xs, k3)) goto failed;
        for (i = 0; i < n; i++) xs[i] = x[i] + h * k3[i];
        if (call_rhs(s, f, ctx, t_next, xs, k4)) goto failed;
        for (i = 0; i < n; i++) x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        s->steps++;
        have_k1 = 0;
        if (!all_finite(n, x)) {
            *t_io = t_next;
            return fail(s, "the state is not finite after the RK4 step to t = %.17g (h = %g)",
                        t_next, h);
        }
        continue;
    failed:
        *t_io = t;
        return SOLVER_FAILED;
    }
    *t_io = t_end;
    *xdot_end_valid = 0;
    return SOLVER_OK;
}

int solver_advance(Solver *solver, const SolverOptions *options, SolverRhs f, void *context,
                   double *t, double *x, double t_end, const double *xdot_start,
                   double *xdot_end, int *xdot_end_valid) {
    solver->message[0] = '\0';
    *xdot_end_valid = 0;
    if (!(t_end > *t))
        return fail(solver, "cannot integrate from t = %.17g to an earlier or equal time %.17g", *t,
                    t_end);
    if (options->method == SOLVER_METHOD_RK4)
        return rk4_advance(solver, options, f, context, t, x, t_end, xdot_start, xdot_end_valid);
    return dopri5_advance(solver, options, f, context, t, x, t_end, xdot_start, xdot_end,
                          xdot_end_valid);
}
