/*
 * instance.c -- life cycle, logging, modes, initialization and stepping of
 * one FMU instance (FMI-version independent; see instance.h).
 */
#include "instance.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

const char *const RT_LOG_CATEGORY_NAMES[LOG_NUM_CATEGORIES] = {
    "logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal",
    "logAll"};

/* ---- logging ---- */

static RtLogCategory category_of(RtStatus status) {
    switch (status) {
    case RT_WARNING: return LOG_STATUS_WARNING;
    case RT_DISCARD: return LOG_STATUS_DISCARD;
    case RT_ERROR: return LOG_STATUS_ERROR;
    case RT_FATAL: return LOG_STATUS_FATAL;
    default: return LOG_ALL;
    }
}

static void vlog(Instance *inst, RtStatus status, RtLogCategory category, const char *format,
                 va_list args) {
    if (!inst->logger || !inst->log_on[category]) return;
    vsnprintf(inst->message, sizeof inst->message, format, args);
    inst->logger(inst->logger_env, inst->name ? inst->name : "", status,
                 RT_LOG_CATEGORY_NAMES[category], inst->message);
}

void rt_log(Instance *inst, RtStatus status, RtLogCategory category, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vlog(inst, status, category, format, args);
    va_end(args);
}

RtStatus rt_error(Instance *inst, const char *format, ...) {
    va_list args;
    va_start(args, format);
    vlog(inst, RT_ERROR, category_of(RT_ERROR), format, args);
    va_end(args);
    inst->mode = MODE_ERROR;
    return RT_ERROR;
}

const char *rt_mode_name(int mode) {
    switch (mode) {
    case MODE_INSTANTIATED: return "instantiated";
    case MODE_INITIALIZATION: return "initialization";
    case MODE_EVENT: return "event";
    case MODE_CONTINUOUS_TIME: return "continuous-time";
    case MODE_STEP: return "step";
    case MODE_TERMINATED: return "terminated";
    case MODE_ERROR: return "error";
    case MODE_FATAL: return "fatal";
    default: return "unknown";
    }
}

int rt_allowed(Instance *inst, const char *function, int modes) {
    if (inst->mode & modes) return 1;
    rt_error(inst, "%s must not be called in %s mode", function, rt_mode_name(inst->mode));
    return 0;
}

int rt_interface_is(Instance *inst, const char *function, RtInterface wanted) {
    if (inst->interface == wanted) return 1;
    rt_error(inst, "%s is a %s function; this instance is %s", function,
             wanted == RT_MODEL_EXCHANGE ? "Model Exchange" : "Co-Simulation",
             inst->interface == RT_MODEL_EXCHANGE ? "Model Exchange" : "Co-Simulation");
    return 0;
}

int rt_arrays_given(Instance *inst, const char *function, size_t n, const void *a, const void *b) {
    if (n == 0 || (a && b)) return 1;
    rt_error(inst, "%s: NULL array for %lu values", function, (unsigned long)n);
    return 0;
}

RtStatus rt_unsupported(Instance *inst, const char *function, const char *why) {
    return rt_error(inst, "%s is not supported by this FMU: %s", function, why);
}

RtStatus rt_set_debug_logging(Instance *inst, int logging_on, size_t n,
                              const char *const categories[]) {
    size_t i;
    int c, ignored = 0;
    if (n == 0) {
        /* Status categories stay on: debug logging is events and trace. */
        inst->log_on[LOG_EVENTS] = inst->log_on[LOG_ALL] = logging_on != 0;
        if (logging_on)
            for (c = 0; c < LOG_NUM_CATEGORIES; c++) inst->log_on[c] = 1;
        return RT_OK;
    }
    /* A category the FMU does not know changes nothing and is reported as
     * a warning: the call is still valid for the ones it knows. */
    if (!categories) {
        rt_log(inst, RT_WARNING, LOG_STATUS_WARNING,
               "SetDebugLogging: categories is NULL but n = %lu; ignored", (unsigned long)n);
        return RT_WARNING;
    }
    for (i = 0; i < n; i++) {
        int found = 0;
        for (c = 0; c < LOG_NUM_CATEGORIES; c++) {
            if (categories[i] && strcmp(categories[i], RT_LOG_CATEGORY_NAMES[c]) == 0) found = 1;
        }
        /* "logAll" names every category, the others only themselves. */
        for (c = 0; found && c < LOG_NUM_CATEGORIES; c++) {
            if (strcmp(categories[i], "logAll") == 0 ||
                strcmp(categories[i], RT_LOG_CATEGORY_NAMES[c]) == 0)
                inst->log_on[c] = logging_on != 0;
        }
        if (!found) {
            ignored++;
            rt_log(inst, RT_WARNING, LOG_STATUS_WARNING,
                   "SetDebugLogging: unknown log category %s%s%s ignored (known: logEvents, "
                   "logStatusWarning, logStatusDiscard, logStatusError, logStatusFatal, logAll)",
                   categories[i] ? "\"" : "", categories[i] ? categories[i] : "NULL",
                   categories[i] ? "\"" : "");
        }
    }
    return ignored ? RT_WARNING : RT_OK;
}

/* ---- life cycle ---- */

static char *copy_string(RtAllocator alloc, const char *s) {
    size_t n = strlen(s) + 1;
    char *copy = (char *)alloc.calloc(n, 1);
    if (copy) memcpy(copy, s, n);
    return copy;
}

static double *alloc_doubles(RtAllocator alloc, size_t n) {
    return (double *)alloc.calloc(n > 0 ? n : 1, sizeof(double));
}

static void apply_start_values(Instance *inst) {
    const ModelInfo *m = inst->model;
    inst->time = inst->start_time = 0.0;
    inst->stop_time = 0.0;
    inst->stop_time_defined = 0;
    if (m->np > 0) memcpy(inst->p, m->p_start, sizeof(double) * (size_t)m->np);
    if (m->nu > 0) memcpy(inst->u, m->u_start, sizeof(double) * (size_t)m->nu);
    memcpy(inst->settings, m->solver_start, sizeof inst->settings);
    memset(inst->x, 0, sizeof(double) * (size_t)(m->nx > 0 ? m->nx : 1));
    inst->x_from_parameters = 1;
    inst->x_valid = inst->xdot_valid = inst->y_valid = 0;
    solver_reset_memory(&inst->solver);
    inst->mode = MODE_INSTANTIATED;
}

Instance *rt_instantiate(const ModelInfo *model, const char *name, RtInterface interface,
                         const char *token, const char *resource_location,
                         RtAllocator alloc, RtLogger logger, const void *logger_env,
                         size_t logger_env_size, int logging_on) {
    Instance *inst;
    int c, problems = 0;
    size_t njac;
    if (!model || !alloc.calloc || !alloc.free) return NULL;
    inst = (Instance *)alloc.calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->model = model;
    inst->alloc = alloc;
    inst->interface = interface;
    inst->logger = logger;
    for (c = 0; c < LOG_NUM_CATEGORIES; c++) inst->log_on[c] = 1;
    inst->log_on[LOG_EVENTS] = inst->log_on[LOG_ALL] = logging_on != 0;
    inst->name = copy_string(alloc, name ? name : "");
    inst->resource_location = copy_string(alloc, resource_location ? resource_location : "");
    if (logger_env && logger_env_size > 0) {
        inst->logger_env = alloc.calloc(1, logger_env_size);
        if (inst->logger_env) memcpy(inst->logger_env, logger_env, logger_env_size);
    }
    if (!inst->name || !inst->resource_location || (logger_env_size > 0 && !inst->logger_env)) {
        rt_free(inst);
        return NULL;
    }
    if (!name || !*name) {
        rt_log(inst, RT_ERROR, LOG_STATUS_ERROR, "instantiate: the instance name is empty");
        problems++;
    }
    if (!token || strcmp(token, model->token) != 0) {
        rt_log(inst, RT_ERROR, LOG_STATUS_ERROR,
               "instantiate: token %s does not match the model's %s (an FMU binary and "
               "modelDescription.xml from different builds?)",
               token ? token : "(null)", model->token);
        problems++;
    }
    problems += rt_check_model(inst, model);
    if (problems) {
        rt_free(inst);
        return NULL;
    }
    njac = (size_t)model->nx * (size_t)(model->nx + model->nu) +
           (size_t)model->ny * (size_t)(model->nx + model->nu);
    inst->x = alloc_doubles(alloc, (size_t)model->nx);
    inst->xdot = alloc_doubles(alloc, (size_t)model->nx);
    inst->u = alloc_doubles(alloc, (size_t)model->nu);
    inst->p = alloc_doubles(alloc, (size_t)model->np);
    inst->y = alloc_doubles(alloc, (size_t)model->ny);
    inst->jacobian = alloc_doubles(alloc, njac);
    inst->check_ok = alloc_doubles(alloc, (size_t)model->nchecks);
    inst->solver_work = alloc_doubles(alloc, solver_work_size(model->nx));
    if (!inst->x || !inst->xdot || !inst->u || !inst->p || !inst->y || !inst->jacobian ||
        !inst->check_ok || !inst->solver_work) {
        rt_log(inst, RT_ERROR, LOG_STATUS_ERROR, "instantiate: out of memory");
        rt_free(inst);
        return NULL;
    }
    solver_init(&inst->solver, model->nx, inst->solver_work);
    apply_start_values(inst);
    rt_log(inst, RT_OK, LOG_EVENTS, "instantiated %s (%s)", model->model_name,
           interface == RT_CO_SIMULATION ? "Co-Simulation" : "Model Exchange");
    return inst;
}

static void release(Instance *inst, void *pointer) {
    if (pointer) inst->alloc.free(pointer);
}

void rt_free(Instance *inst) {
    if (!inst) return;
    release(inst, inst->x);
    release(inst, inst->xdot);
    release(inst, inst->u);
    release(inst, inst->p);
    release(inst, inst->y);
    release(inst, inst->jacobian);
    release(inst, inst->check_ok);
    release(inst, inst->solver_work);
    release(inst, inst->name);
    release(inst, inst->resource_location);
    release(inst, inst->logger_env);
    inst->alloc.free(inst);
}

/* ---- initialization and mode changes ---- */

RtStatus rt_setup_experiment(Instance *inst, int tolerance_defined, double tolerance,
                             double start_time, int stop_time_defined, double stop_time) {
    if (!isfinite(start_time))
        return rt_error(inst, "the start time must be finite, not %g", start_time);
    if (stop_time_defined && !(isfinite(stop_time) && stop_time >= start_time))
        return rt_error(inst, "the stop time %g must be finite and not before the start time %g",
                        stop_time, start_time);
    if (tolerance_defined)
        /* The embedded solver's tolerances are its own parameters, so that a
         * default experiment tolerance never loosens them silently. */
        rt_log(inst, RT_OK, LOG_ALL,
               "tolerance %g from the importer is not used; the embedded solver uses "
               "solver.relTol and solver.absTol",
               tolerance);
    inst->time = inst->start_time = start_time;
    inst->stop_time_defined = stop_time_defined != 0;
    inst->stop_time = stop_time_defined ? stop_time : 0.0;
    inst->xdot_valid = inst->y_valid = 0;
    return RT_OK;
}

RtStatus rt_enter_initialization(Instance *inst) {
    inst->mode = MODE_INITIALIZATION;
    return RT_OK;
}

static int non_negative(double v) { return isfinite(v) && v >= 0.0; }
static int in_range(double v, double low, double high) {
    return isfinite(v) && v >= low && v <= high;
}

/* Logs every problem of the solver settings; returns how many. */
static int check_settings(Instance *inst, const double *s) {
    const ModelInfo *m = inst->model;
    int problems = 0;
#define SETTING_PROBLEM(i, cond, what)                                                    \
    if (!(cond)) {                                                                        \
        rt_log(inst, RT_ERROR, LOG_STATUS_ERROR, "%s = %g: %s",                           \
               rt_variable_name(m, MODEL_SOLVER, i), s[i], what);                         \
        problems++;                                                                       \
    }
    SETTING_PROBLEM(SOLVER_METHOD, s[SOLVER_METHOD] == SOLVER_METHOD_DOPRI5 ||
                                       s[SOLVER_METHOD] == SOLVER_METHOD_RK4,
                    "must be 1 (Dormand-Prince 5(4)) or 2 (RK4 fixed step)")
    SETTING_PROBLEM(SOLVER_REL_TOL, in_range(s[SOLVER_REL_TOL], SOLVER_REL_TOL_MIN,
                                             SOLVER_REL_TOL_MAX),
                    "must be in [1e-14, 0.1] (its declared min and max)")
    SETTING_PROBLEM(SOLVER_ABS_TOL, in_range(s[SOLVER_ABS_TOL], SOLVER_ABS_TOL_MIN,
                                             SOLVER_ABS_TOL_MAX),
                    "must be in [1e-16, 1] (its declared min and max)")
    SETTING_PROBLEM(SOLVER_H_INIT, non_negative(s[SOLVER_H_INIT]), "must be >= 0 (0 = automatic)")
    SETTING_PROBLEM(SOLVER_H_MIN, non_negative(s[SOLVER_H_MIN]), "must be >= 0")
    SETTING_PROBLEM(SOLVER_H_MAX, non_negative(s[SOLVER_H_MAX]), "must be >= 0 (0 = no limit)")
    SETTING_PROBLEM(SOLVER_H_MAX, s[SOLVER_H_MAX] == 0.0 || s[SOLVER_H_MAX] >= s[SOLVER_H_MIN],
                    "must not be below solver.hMin")
    SETTING_PROBLEM(SOLVER_FIXED_STEP, in_range(s[SOLVER_FIXED_STEP], SOLVER_FIXED_STEP_MIN,
                                                HUGE_VAL),
                    "must be >= 1e-9 (its declared min)")
    SETTING_PROBLEM(SOLVER_MAX_STEPS, in_range(s[SOLVER_MAX_STEPS], 1.0, SOLVER_MAX_STEPS_MAX) &&
                                          s[SOLVER_MAX_STEPS] == floor(s[SOLVER_MAX_STEPS]),
                    "must be an integer in [1, 1000000] (its declared min and max)")
#undef SETTING_PROBLEM
    return problems;
}

/* Values the FMI setters cannot produce (a restored state can): Integer
 * and Boolean parameters that are not integral or not 0/1. */
static int check_types(Instance *inst, const double *p) {
    const ModelInfo *m = inst->model;
    int problems = 0, i;
    for (i = 0; i < m->nvariables; i++) {
        const ModelVariable *v = &m->variables[i];
        double value;
        if (v->kind != MODEL_PARAMETER) continue;
        value = p[v->index];
        if (!isfinite(value) || (v->type == MODEL_INTEGER && value != floor(value)) ||
            (v->type == MODEL_BOOLEAN && value != 0.0 && value != 1.0)) {
            rt_log(inst, RT_ERROR, LOG_STATUS_ERROR, "%s = %g is not a valid %s value", v->name,
                   value, rt_type_name(v->type));
            problems++;
        }
    }
    return problems;
}

int rt_check_parameters(Instance *inst, const double *p, const double *settings) {
    const ModelInfo *m = inst->model;
    int problems = check_types(inst, p), i;
    if (problems == 0 && m->nchecks > 0) {
        if (m->checks(p, inst->check_ok) != 0) {
            rt_log(inst, RT_ERROR, LOG_STATUS_ERROR, "the parameter checks could not be evaluated");
            problems++;
        } else {
            for (i = 0; i < m->nchecks; i++) {
                if (inst->check_ok[i] == 0.0) {
                    rt_log(inst, RT_ERROR, LOG_STATUS_ERROR, "parameter check failed: %s",
                           m->check_messages[i]);
                    problems++;
                }
            }
        }
    }
    return problems + check_settings(inst, settings);
}

RtStatus rt_exit_initialization(Instance *inst, int next_mode) {
    const ModelInfo *m = inst->model;
    int problems = rt_check_parameters(inst, inst->p, inst->settings), i;
    if (problems == 0) {
        inst->x_valid = 0;
        if (rt_update_states(inst) != RT_OK) return RT_ERROR;
        for (i = 0; i < m->nx; i++) {
            if (!isfinite(inst->x[i])) {
                rt_log(inst, RT_ERROR, LOG_STATUS_ERROR, "the initial value of %s is %g",
                       rt_variable_name(m, MODEL_STATE, i), inst->x[i]);
                problems++;
            }
        }
    }
    if (problems)
        return rt_error(inst, "initialization failed: %d problem%s (see the messages above)",
                        problems, problems == 1 ? "" : "s");
    inst->x_from_parameters = 0;
    inst->xdot_valid = inst->y_valid = 0;
    solver_reset_memory(&inst->solver);
    inst->mode = next_mode;
    rt_log(inst, RT_OK, LOG_EVENTS, "initialized at t = %.17g", inst->time);
    return RT_OK;
}

RtStatus rt_terminate(Instance *inst) {
    inst->mode = MODE_TERMINATED;
    return RT_OK;
}

RtStatus rt_reset(Instance *inst) {
    apply_start_values(inst);
    return RT_OK;
}

/* ---- Model Exchange ---- */

RtStatus rt_check_count(Instance *inst, const char *function, const char *what, size_t given,
                        size_t expected) {
    if (given == expected) return RT_OK;
    return rt_error(inst, "%s: %lu %s given, the model has %lu", function, (unsigned long)given,
                    what, (unsigned long)expected);
}

RtStatus rt_set_time(Instance *inst, double time) {
    if (!isfinite(time)) return rt_error(inst, "SetTime: the time must be finite, not %g", time);
    if (time != inst->time) inst->xdot_valid = inst->y_valid = 0;
    inst->time = time;
    return RT_OK;
}

RtStatus rt_set_states(Instance *inst, const double *x, size_t nx) {
    const ModelInfo *m = inst->model;
    int i, bad = 0;
    if (rt_check_count(inst, "SetContinuousStates", "states", nx, (size_t)m->nx)) return RT_ERROR;
    for (i = 0; i < m->nx; i++) {
        if (!isfinite(x[i])) {
            rt_log(inst, RT_ERROR, LOG_STATUS_ERROR, "SetContinuousStates: %s = %g is not finite",
                   rt_variable_name(m, MODEL_STATE, i), x[i]);
            bad++;
        }
    }
    if (bad) return rt_error(inst, "SetContinuousStates: %d non-finite state%s rejected", bad,
                             bad == 1 ? "" : "s");
    if (m->nx > 0) memcpy(inst->x, x, sizeof(double) * (size_t)m->nx);
    inst->xdot_valid = inst->y_valid = 0;
    return RT_OK;
}

RtStatus rt_get_states(Instance *inst, double *x, size_t nx) {
    if (rt_check_count(inst, "GetContinuousStates", "states", nx, (size_t)inst->model->nx) ||
        rt_update_states(inst))
        return RT_ERROR;
    if (nx > 0) memcpy(x, inst->x, sizeof(double) * nx);
    return RT_OK;
}

RtStatus rt_get_derivatives(Instance *inst, double *xdot, size_t nx) {
    size_t i;
    if (rt_check_count(inst, "GetDerivatives", "derivatives", nx, (size_t)inst->model->nx) ||
        rt_update_derivatives(inst))
        return RT_ERROR;
    for (i = 0; i < nx; i++) {
        if (!isfinite(inst->xdot[i]))
            return rt_error(inst, "GetDerivatives: %s = %g is not finite at t = %.17g",
                            rt_variable_name(inst->model, MODEL_DERIVATIVE, (int)i),
                            inst->xdot[i], inst->time);
    }
    if (nx > 0) memcpy(xdot, inst->xdot, sizeof(double) * nx);
    return RT_OK;
}

/* ---- Co-Simulation ---- */

static int rhs(void *context, double t, const double *x, double *xdot) {
    const Instance *inst = (const Instance *)context;
    return inst->model->derivatives(t, x, inst->u, inst->p, xdot);
}

static void solver_options(const Instance *inst, SolverOptions *o) {
    const double *s = inst->settings;
    o->method = (int)s[SOLVER_METHOD];
    o->rel_tol = s[SOLVER_REL_TOL];
    o->abs_tol = s[SOLVER_ABS_TOL];
    o->h_init = s[SOLVER_H_INIT];
    o->h_min = s[SOLVER_H_MIN];
    o->h_max = s[SOLVER_H_MAX];
    o->fixed_step = s[SOLVER_FIXED_STEP];
    o->max_steps = s[SOLVER_MAX_STEPS];
}

RtStatus rt_do_step(Instance *inst, double current_time, double step_size) {
    const ModelInfo *m = inst->model;
    SolverOptions options;
    double t, t_end;
    int i, xdot_valid = 0;
    if (!(isfinite(step_size) && step_size > 0.0))
        return rt_error(inst, "DoStep: the communication step size must be positive and finite, "
                              "not %g (at t = %.17g)",
                        step_size, inst->time);
    if (!isfinite(current_time) ||
        fabs(current_time - inst->time) > 1.0e-9 * fmax(1.0, fabs(inst->time)))
        return rt_error(inst, "DoStep: the communication point %.17g is not the FMU's time %.17g",
                        current_time, inst->time);
    t_end = current_time + step_size;
    if (t_end == current_time) {
        /* The step is below the resolution of the time (e.g. 1e-17 at
         * t = 10): current_time + step_size is current_time, so doing nothing
         * is the exact result, and the instance stays usable. */
        rt_log(inst, RT_WARNING, LOG_STATUS_WARNING,
               "DoStep: the step size %g rounds to zero at t = %.17g (below the resolution of "
               "the time there); nothing was done",
               step_size, current_time);
        return RT_WARNING;
    }
    if (inst->stop_time_defined &&
        t_end > inst->stop_time + 1.0e-9 * fmax(1.0, fabs(inst->stop_time)))
        return rt_error(inst, "DoStep: t = %.17g is past the stop time %.17g", t_end,
                        inst->stop_time);
    solver_options(inst, &options);
    t = current_time;
    if (solver_advance(&inst->solver, &options, rhs, inst, &t, inst->x, t_end,
                       inst->xdot_valid ? inst->xdot : NULL, inst->xdot, &xdot_valid) !=
        SOLVER_OK) {
        inst->time = t;
        inst->xdot_valid = inst->y_valid = 0;
        return rt_error(inst, "DoStep from t = %.17g to %.17g failed: %s", current_time, t_end,
                        inst->solver.message);
    }
    inst->time = t_end;
    inst->xdot_valid = xdot_valid;
    inst->y_valid = 0;
    for (i = 0; i < m->nx; i++) {
        if (!isfinite(inst->x[i]))
            return rt_error(inst, "DoStep: %s = %g is not finite at t = %.17g",
                            rt_variable_name(m, MODEL_STATE, i), inst->x[i], t_end);
    }
    return RT_OK;
}
