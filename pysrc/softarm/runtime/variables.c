/*
 * variables.c -- the variable table: checking it, reading and writing
 * variables by value reference, and partial derivatives from the model's
 * Jacobian (FMI-version independent; see instance.h).
 */
#include "instance.h"

#include <math.h>
#include <string.h>

static const char *kind_name(ModelVarKind kind) {
    switch (kind) {
    case MODEL_TIME: return "the independent variable";
    case MODEL_PARAMETER: return "a parameter";
    case MODEL_STATE: return "a continuous state";
    case MODEL_DERIVATIVE: return "a state derivative";
    case MODEL_INPUT: return "an input";
    case MODEL_OUTPUT: return "an output";
    case MODEL_SOLVER: return "a solver setting";
    default: return "an unknown kind of variable";
    }
}

const char *rt_type_name(ModelVarType type) {
    switch (type) {
    case MODEL_REAL: return "Real";
    case MODEL_INTEGER: return "Integer";
    case MODEL_BOOLEAN: return "Boolean";
    default: return "unknown type";
    }
}

static int kind_size(const ModelInfo *m, ModelVarKind kind) {
    switch (kind) {
    case MODEL_TIME: return 1;
    case MODEL_PARAMETER: return m->np;
    case MODEL_STATE:
    case MODEL_DERIVATIVE: return m->nx;
    case MODEL_INPUT: return m->nu;
    case MODEL_OUTPUT: return m->ny;
    case MODEL_SOLVER: return SOLVER_NUM_SETTINGS;
    default: return -1;
    }
}

#define TABLE_PROBLEM(...)                                                      \
    do {                                                                        \
        rt_log(inst, RT_ERROR, LOG_STATUS_ERROR, "model table: " __VA_ARGS__); \
        problems++;                                                             \
    } while (0)

int rt_check_model(Instance *inst, const ModelInfo *m) {
    int problems = 0, i;
    if (m->nx < 0 || m->nu < 0 || m->np < 0 || m->ny < 0 || m->nvariables < 0 || m->nchecks < 0)
        TABLE_PROBLEM("negative size (nx %d, nu %d, np %d, ny %d, nvariables %d, nchecks %d)",
                      m->nx, m->nu, m->np, m->ny, m->nvariables, m->nchecks);
    if (!m->token || !m->model_name || !m->model_identifier)
        TABLE_PROBLEM("model_name, model_identifier and token must be set");
    if (!m->derivatives || !m->outputs || !m->initial_states)
        TABLE_PROBLEM("derivatives, outputs and initial_states must be set");
    if (m->nchecks > 0 && (!m->checks || !m->check_messages))
        TABLE_PROBLEM("%d checks but no checks function or messages", m->nchecks);
    if ((m->np > 0 && !m->p_start) || (m->nu > 0 && !m->u_start) || !m->solver_start)
        TABLE_PROBLEM("p_start, u_start or solver_start missing");
    if (m->nvariables > 0 && !m->variables) TABLE_PROBLEM("variables missing");
    if (problems) return problems;
    for (i = 0; i < m->nvariables; i++) {
        const ModelVariable *v = &m->variables[i];
        int size = kind_size(m, v->kind);
        const char *name = v->name ? v->name : "(unnamed)";
        if (!v->name) TABLE_PROBLEM("variable %d has no name", i);
        if (i > 0 && v->vr <= m->variables[i - 1].vr)
            TABLE_PROBLEM("%s: value reference %u is not above the previous one %u (the table "
                          "must be sorted by value reference)",
                          name, v->vr, m->variables[i - 1].vr);
        if (size < 0)
            TABLE_PROBLEM("%s: unknown kind %d", name, (int)v->kind);
        else if (v->kind != MODEL_TIME && (v->index < 0 || v->index >= size))
            TABLE_PROBLEM("%s: index %d outside 0..%d", name, v->index, size - 1);
        if (v->type != MODEL_REAL && v->type != MODEL_INTEGER && v->type != MODEL_BOOLEAN)
            TABLE_PROBLEM("%s: unknown type %d", name, (int)v->type);
        else if (v->type != MODEL_REAL &&
                 (v->kind == MODEL_TIME || v->kind == MODEL_STATE ||
                  v->kind == MODEL_DERIVATIVE))
            TABLE_PROBLEM("%s: %s must be Real", name, kind_name(v->kind));
    }
    return problems;
}

const char *rt_variable_name(const ModelInfo *model, ModelVarKind kind, int index) {
    int i;
    for (i = 0; i < model->nvariables; i++) {
        const ModelVariable *v = &model->variables[i];
        if (v->kind == kind && (kind == MODEL_TIME || v->index == index)) return v->name;
    }
    return "?";
}

const ModelVariable *rt_find_variable(const ModelInfo *model, unsigned int vr) {
    int lo = 0, hi = model->nvariables - 1;
    while (lo <= hi) {
        int mid = lo + (hi - lo) / 2;
        unsigned int here = model->variables[mid].vr;
        if (here == vr) return &model->variables[mid];
        if (here < vr)
            lo = mid + 1;
        else
            hi = mid - 1;
    }
    return NULL;
}

/* ---- keeping x, xdot and y consistent with (t, x, u, p) ---- */

RtStatus rt_update_states(Instance *inst) {
    const ModelInfo *m = inst->model;
    if (!inst->x_from_parameters || inst->x_valid) return RT_OK;
    if (m->initial_states(inst->p, inst->x) != 0)
        return rt_error(inst, "the model's initial_states function failed");
    inst->x_valid = 1;
    inst->xdot_valid = inst->y_valid = 0;
    return RT_OK;
}

RtStatus rt_update_derivatives(Instance *inst) {
    const ModelInfo *m = inst->model;
    if (rt_update_states(inst)) return RT_ERROR;
    if (inst->xdot_valid) return RT_OK;
    if (m->derivatives(inst->time, inst->x, inst->u, inst->p, inst->xdot) != 0)
        return rt_error(inst, "the model's derivative function failed at t = %.17g", inst->time);
    inst->xdot_valid = 1;
    return RT_OK;
}

RtStatus rt_update_outputs(Instance *inst) {
    const ModelInfo *m = inst->model;
    if (rt_update_states(inst)) return RT_ERROR;
    if (inst->y_valid) return RT_OK;
    if (m->outputs(inst->time, inst->x, inst->u, inst->p, inst->y) != 0)
        return rt_error(inst, "the model's output function failed at t = %.17g", inst->time);
    inst->y_valid = 1;
    return RT_OK;
}

/* ---- get and set ---- */

static const ModelVariable *lookup(Instance *inst, unsigned int vr, ModelVarType type) {
    const ModelVariable *v = rt_find_variable(inst->model, vr);
    if (!v) {
        rt_error(inst, "no variable has the value reference %u", vr);
        return NULL;
    }
    if (v->type != type) {
        rt_error(inst, "%s (value reference %u) is %s, not %s", v->name, vr,
                 rt_type_name(v->type), rt_type_name(type));
        return NULL;
    }
    return v;
}

RtStatus rt_get(Instance *inst, unsigned int vr, ModelVarType type, double *value) {
    const ModelVariable *v = lookup(inst, vr, type);
    if (!v) return RT_ERROR;
    switch (v->kind) {
    case MODEL_TIME: *value = inst->time; break;
    case MODEL_PARAMETER: *value = inst->p[v->index]; break;
    case MODEL_SOLVER: *value = inst->settings[v->index]; break;
    case MODEL_INPUT: *value = inst->u[v->index]; break;
    case MODEL_STATE:
        if (rt_update_states(inst)) return RT_ERROR;
        *value = inst->x[v->index];
        break;
    case MODEL_DERIVATIVE:
        if (rt_update_derivatives(inst)) return RT_ERROR;
        *value = inst->xdot[v->index];
        break;
    case MODEL_OUTPUT:
        if (rt_update_outputs(inst)) return RT_ERROR;
        *value = inst->y[v->index];
        break;
    default: return rt_error(inst, "%s has an unknown kind", v->name);
    }
    return RT_OK;
}

#define MODES_FIXED (MODE_INSTANTIATED | MODE_INITIALIZATION)
#define MODES_INPUT \
    (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP)

RtStatus rt_set(Instance *inst, unsigned int vr, ModelVarType type, double value) {
    const ModelVariable *v = lookup(inst, vr, type);
    double *target;
    if (!v) return RT_ERROR;
    switch (v->kind) {
    case MODEL_PARAMETER:
    case MODEL_SOLVER:
        if (!(inst->mode & MODES_FIXED))
            return rt_error(inst, "%s is a fixed parameter: it can only be set before "
                                  "initialization ends, not in %s mode",
                            v->name, rt_mode_name(inst->mode));
        target = v->kind == MODEL_PARAMETER ? &inst->p[v->index] : &inst->settings[v->index];
        break;
    case MODEL_INPUT:
        if (!(inst->mode & MODES_INPUT))
            return rt_error(inst, "the input %s cannot be set in %s mode", v->name,
                            rt_mode_name(inst->mode));
        target = &inst->u[v->index];
        break;
    default:
        return rt_error(inst, "%s is %s and cannot be set", v->name, kind_name(v->kind));
    }
    if (!isfinite(value))
        return rt_error(inst, "cannot set %s to %g: the value must be finite", v->name, value);
    if (type == MODEL_BOOLEAN) value = value != 0.0 ? 1.0 : 0.0;
    if (*target != value) {
        *target = value;
        inst->xdot_valid = inst->y_valid = 0;
        if (v->kind == MODEL_PARAMETER) inst->x_valid = 0;
    }
    return RT_OK;
}

/* ---- partial derivatives ---- */

/* Finds vr and checks it may be an unknown (derivative, output) or a known
 * (state, input); returns 1 after logging if not. */
static int check_role(Instance *inst, const char *function, unsigned int vr, int unknown,
                      const ModelVariable **out) {
    const ModelVariable *v = rt_find_variable(inst->model, vr);
    const char *role = unknown ? "unknown" : "known";
    if (!v) {
        rt_log(inst, RT_ERROR, LOG_STATUS_ERROR, "%s: no variable has the value reference %u",
               function, vr);
        return 1;
    }
    if (unknown ? (v->kind != MODEL_DERIVATIVE && v->kind != MODEL_OUTPUT)
                : (v->kind != MODEL_STATE && v->kind != MODEL_INPUT)) {
        rt_log(inst, RT_ERROR, LOG_STATUS_ERROR,
               "%s: %s is %s; %s variables must be %s", function, v->name, kind_name(v->kind),
               role, unknown ? "state derivatives or outputs" : "continuous states or inputs");
        return 1;
    }
    *out = v;
    return 0;
}

static double jacobian_entry(const Instance *inst, const ModelVariable *unknown,
                             const ModelVariable *known) {
    const ModelInfo *m = inst->model;
    size_t nx = (size_t)m->nx, nu = (size_t)m->nu, ny = (size_t)m->ny;
    const double *A = inst->jacobian, *B = A + nx * nx, *C = B + nx * nu, *D = C + ny * nx;
    size_t r = (size_t)unknown->index, c = (size_t)known->index;
    if (unknown->kind == MODEL_DERIVATIVE)
        return known->kind == MODEL_STATE ? A[r + c * nx] : B[r + c * nx];
    return known->kind == MODEL_STATE ? C[r + c * ny] : D[r + c * ny];
}

RtStatus rt_partial_derivatives(Instance *inst, const char *function,
                                const unsigned int unknowns[], size_t n_unknowns,
                                const unsigned int knowns[], size_t n_knowns, const double seed[],
                                double sensitivity[], int adjoint) {
    const ModelInfo *m = inst->model;
    size_t nx = (size_t)m->nx, nu = (size_t)m->nu, ny = (size_t)m->ny, i, j;
    const ModelVariable *u_var = NULL, *k_var = NULL;
    double *A = inst->jacobian, *B = A + nx * nx, *C = B + nx * nu, *D = C + ny * nx;
    int problems = 0;
    if (!m->jacobian) return rt_unsupported(inst, function, "the model has no Jacobian");
    for (i = 0; i < n_unknowns; i++) problems += check_role(inst, function, unknowns[i], 1, &u_var);
    for (j = 0; j < n_knowns; j++) problems += check_role(inst, function, knowns[j], 0, &k_var);
    if (problems)
        return rt_error(inst, "%s: %d invalid value reference%s", function, problems,
                        problems == 1 ? "" : "s");
    if (rt_update_states(inst)) return RT_ERROR;
    if (m->jacobian(inst->time, inst->x, inst->u, inst->p, A, B, C, D) != 0)
        return rt_error(inst, "%s: the model's Jacobian function failed at t = %.17g", function,
                        inst->time);
    if (adjoint)
        for (j = 0; j < n_knowns; j++) sensitivity[j] = 0.0;
    for (i = 0; i < n_unknowns; i++) {
        double sum = 0.0;
        check_role(inst, function, unknowns[i], 1, &u_var);
        for (j = 0; j < n_knowns; j++) {
            double entry;
            check_role(inst, function, knowns[j], 0, &k_var);
            entry = jacobian_entry(inst, u_var, k_var);
            if (adjoint)
                sensitivity[j] += seed[i] * entry;
            else
                sum += entry * seed[j];
        }
        if (!adjoint) sensitivity[i] = sum;
    }
    return RT_OK;
}
