/*
 * snapshot.c -- FMU state get/set/free and (de)serialization; see snapshot.h.
 */
#include "snapshot.h"

#include <math.h>
#include <stdint.h>
#include <string.h>

static const char MAGIC[16] = "SoftArmFMUState";
#define BYTE_ORDER_MARK 0x01020304u
#define VALID_MODES (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | \
                     MODE_CONTINUOUS_TIME | MODE_STEP | MODE_TERMINATED)

/* Tags a live Snapshot so that a pointer that is not one is rejected. */
#define SNAPSHOT_TAG 0x534e4150u

struct Snapshot {
    uint32_t tag;
    const char *token;
    int32_t interface, mode, x_from_parameters, stop_time_defined;
    double time, start_time, stop_time;
    SolverMemory memory;
    size_t n_values; /* nx + nu + np + SOLVER_NUM_SETTINGS */
    double values[]; /* x, u, p, settings */
};

static size_t value_count(const ModelInfo *m) {
    return (size_t)m->nx + (size_t)m->nu + (size_t)m->np + SOLVER_NUM_SETTINGS;
}

static int is_snapshot_of(const Instance *inst, const Snapshot *s) {
    return s && s->tag == SNAPSHOT_TAG && s->n_values == value_count(inst->model) &&
           strcmp(s->token, inst->model->token) == 0;
}

static Snapshot *allocate(Instance *inst) {
    size_t n = value_count(inst->model);
    Snapshot *s = (Snapshot *)inst->alloc.calloc(1, sizeof(Snapshot) + n * sizeof(double));
    if (s) {
        s->tag = SNAPSHOT_TAG;
        s->token = inst->model->token;
        s->n_values = n;
    }
    return s;
}

RtStatus snapshot_get(Instance *inst, Snapshot **snapshot) {
    const ModelInfo *m = inst->model;
    Snapshot *s;
    double *v;
    if (!snapshot) return rt_error(inst, "GetFMUState: the FMU state pointer is NULL");
    s = *snapshot;
    if (s && !is_snapshot_of(inst, s))
        return rt_error(inst, "GetFMUState: the given FMU state was not made by this model");
    if (!s) s = allocate(inst);
    if (!s) return rt_error(inst, "GetFMUState: out of memory");
    s->interface = (int32_t)inst->interface;
    s->mode = (int32_t)inst->mode;
    s->x_from_parameters = (int32_t)inst->x_from_parameters;
    s->stop_time_defined = (int32_t)inst->stop_time_defined;
    s->time = inst->time;
    s->start_time = inst->start_time;
    s->stop_time = inst->stop_time;
    s->memory = inst->solver.memory;
    v = s->values;
    memcpy(v, inst->x, sizeof(double) * (size_t)m->nx);
    memcpy(v + m->nx, inst->u, sizeof(double) * (size_t)m->nu);
    memcpy(v + m->nx + m->nu, inst->p, sizeof(double) * (size_t)m->np);
    memcpy(v + m->nx + m->nu + m->np, inst->settings, sizeof inst->settings);
    *snapshot = s;
    return RT_OK;
}

RtStatus snapshot_set(Instance *inst, const Snapshot *s) {
    const ModelInfo *m = inst->model;
    const double *v;
    if (!is_snapshot_of(inst, s))
        return rt_error(inst, "SetFMUState: the given FMU state was not made by this model");
    if (s->interface != (int32_t)inst->interface)
        return rt_error(inst, "SetFMUState: the FMU state is from a %s instance, this is %s",
                        s->interface == RT_CO_SIMULATION ? "Co-Simulation" : "Model Exchange",
                        inst->interface == RT_CO_SIMULATION ? "Co-Simulation" : "Model Exchange");
    v = s->values;
    memcpy(inst->x, v, sizeof(double) * (size_t)m->nx);
    memcpy(inst->u, v + m->nx, sizeof(double) * (size_t)m->nu);
    memcpy(inst->p, v + m->nx + m->nu, sizeof(double) * (size_t)m->np);
    memcpy(inst->settings, v + m->nx + m->nu + m->np, sizeof inst->settings);
    inst->mode = s->mode;
    inst->x_from_parameters = s->x_from_parameters;
    inst->stop_time_defined = s->stop_time_defined;
    inst->time = s->time;
    inst->start_time = s->start_time;
    inst->stop_time = s->stop_time;
    inst->solver.memory = s->memory;
    /* Caches are recomputed: the model functions are deterministic, so the
     * trajectory continues bit for bit. */
    inst->x_valid = inst->xdot_valid = inst->y_valid = 0;
    return RT_OK;
}

RtStatus snapshot_free(Instance *inst, Snapshot **snapshot) {
    if (!snapshot || !*snapshot) return RT_OK;
    if ((*snapshot)->tag != SNAPSHOT_TAG)
        return rt_error(inst, "FreeFMUState: the given pointer is not an FMU state of this FMU");
    (*snapshot)->tag = 0;
    inst->alloc.free(*snapshot);
    *snapshot = NULL;
    return RT_OK;
}

/* ---- serialization ---- */

#define SCALARS 5     /* time, start_time, stop_time, h, err_old */

size_t snapshot_serialized_size(const ModelInfo *m) {
    return sizeof MAGIC + 3 * sizeof(uint32_t) + strlen(m->token) + 4 * sizeof(uint32_t) +
           4 * sizeof(int32_t) + (SCALARS + value_count(m)) * sizeof(double) + sizeof(uint64_t);
}

static uint64_t fnv1a(const unsigned char *bytes, size_t n) {
    uint64_t h = 14695981039346656037ull;
    size_t i;
    for (i = 0; i < n; i++) {
        h ^= bytes[i];
        h *= 1099511628211ull;
    }
    return h;
}

typedef struct {
    unsigned char *p;
} Writer;

static void put(Writer *w, const void *data, size_t n) {
    memcpy(w->p, data, n);
    w->p += n;
}
static void put_u32(Writer *w, uint32_t v) { put(w, &v, sizeof v); }
static void put_i32(Writer *w, int32_t v) { put(w, &v, sizeof v); }
static void put_f64(Writer *w, double v) { put(w, &v, sizeof v); }

RtStatus snapshot_serialize(Instance *inst, const Snapshot *s, unsigned char *bytes,
                            size_t size) {
    const ModelInfo *m = inst->model;
    size_t need = snapshot_serialized_size(m), token_length = strlen(m->token);
    Writer w;
    uint64_t hash;
    if (!is_snapshot_of(inst, s))
        return rt_error(inst, "SerializeFMUState: the given FMU state was not made by this model");
    if (!bytes || size != need)
        return rt_error(inst, "SerializeFMUState: the buffer has %lu bytes, %lu are needed",
                        (unsigned long)size, (unsigned long)need);
    w.p = bytes;
    put(&w, MAGIC, sizeof MAGIC);
    put_u32(&w, SNAPSHOT_FORMAT_VERSION);
    put_u32(&w, BYTE_ORDER_MARK);
    put_u32(&w, (uint32_t)token_length);
    put(&w, m->token, token_length);
    put_u32(&w, (uint32_t)m->nx);
    put_u32(&w, (uint32_t)m->nu);
    put_u32(&w, (uint32_t)m->np);
    put_u32(&w, (uint32_t)SOLVER_NUM_SETTINGS);
    put_i32(&w, s->interface);
    put_i32(&w, s->mode);
    put_i32(&w, s->x_from_parameters);
    put_i32(&w, s->stop_time_defined);
    put_f64(&w, s->time);
    put_f64(&w, s->start_time);
    put_f64(&w, s->stop_time);
    put_f64(&w, s->memory.h);
    put_f64(&w, s->memory.err_old);
    put(&w, s->values, sizeof(double) * s->n_values);
    hash = fnv1a(bytes, (size_t)(w.p - bytes));
    put(&w, &hash, sizeof hash);
    return RT_OK;
}

typedef struct {
    const unsigned char *p, *end;
} Reader;

static int take(Reader *r, void *out, size_t n) {
    if ((size_t)(r->end - r->p) < n) return 0;
    memcpy(out, r->p, n);
    r->p += n;
    return 1;
}

#define BAD(...)                                                                          \
    do {                                                                                  \
        rt_log(inst, RT_ERROR, LOG_STATUS_ERROR, "DeserializeFMUState: " __VA_ARGS__);   \
        problems++;                                                                       \
    } while (0)

/* The modes an instance of `interface` can be saved in, and whether its
 * states still follow the parameters there (before initialization ends). */
static int mode_fits(int32_t interface, int32_t mode, int32_t x_from_parameters) {
    int early = mode == MODE_INSTANTIATED || mode == MODE_INITIALIZATION;
    int allowed = interface == RT_CO_SIMULATION
                      ? (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_STEP |
                         MODE_TERMINATED)
                      : (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT |
                         MODE_CONTINUOUS_TIME | MODE_TERMINATED);
    return (mode & allowed) != 0 && x_from_parameters == early;
}

/* Every restored value passes the checks its setter and initialization
 * apply; logs each problem and returns how many. */
static int check_values(Instance *inst, int32_t stop_time_defined, const double *scalars,
                        const double *values) {
    const ModelInfo *m = inst->model;
    const double *x = values, *u = x + m->nx, *p = u + m->nu, *settings = p + m->np;
    SolverMemory memory;
    int problems = 0, i;
    if (!isfinite(scalars[0])) BAD("the time %g is not finite", scalars[0]);
    if (!isfinite(scalars[1])) BAD("the start time %g is not finite", scalars[1]);
    if (!isfinite(scalars[2]) || (stop_time_defined && !(scalars[2] >= scalars[1])))
        BAD("the stop time %g is not finite, or (when defined) before the start time %g",
            scalars[2], scalars[1]);
    memory.h = scalars[3];
    memory.err_old = scalars[4];
    if (!solver_memory_valid(&memory))
        BAD("the integrator's step size %g and error norm %g are not ones it can have left",
            scalars[3], scalars[4]);
    for (i = 0; i < m->nx; i++)
        if (!isfinite(x[i]))
            BAD("the state %s = %g is not finite", rt_variable_name(m, MODEL_STATE, i), x[i]);
    for (i = 0; i < m->nu; i++)
        if (!isfinite(u[i]))
            BAD("the input %s = %g is not finite", rt_variable_name(m, MODEL_INPUT, i), u[i]);
    /* Parameters and settings: the checks of initialization. */
    problems += rt_check_parameters(inst, p, settings);
    return problems;
}

RtStatus snapshot_deserialize(Instance *inst, const unsigned char *bytes, size_t size,
                              Snapshot **snapshot) {
    const ModelInfo *m = inst->model;
    size_t need = snapshot_serialized_size(m), token_length = strlen(m->token);
    char magic[sizeof MAGIC];
    uint32_t version = 0, mark = 0, length = 0, counts[4] = {0, 0, 0, 0};
    int32_t ints[4] = {0, 0, 0, 0};
    double scalars[SCALARS];
    uint64_t hash;
    Reader r;
    Snapshot *s;
    int problems = 0;
    size_t n_values = value_count(m);
    double *values = NULL;
    if (!snapshot) return rt_error(inst, "DeserializeFMUState: the FMU state pointer is NULL");
    if (!bytes || size < sizeof MAGIC + 3 * sizeof(uint32_t))
        return rt_error(inst, "DeserializeFMUState: %lu bytes are too few for an FMU state",
                        (unsigned long)size);
    r.p = bytes;
    r.end = bytes + size;
    take(&r, magic, sizeof magic);
    take(&r, &version, sizeof version);
    take(&r, &mark, sizeof mark);
    take(&r, &length, sizeof length);
    if (memcmp(magic, MAGIC, sizeof MAGIC) != 0)
        return rt_error(inst, "DeserializeFMUState: the bytes are not a serialized SoftArm FMU state");
    if (version != SNAPSHOT_FORMAT_VERSION)
        BAD("format version %u, this FMU reads version %u", (unsigned)version,
            SNAPSHOT_FORMAT_VERSION);
    if (mark != BYTE_ORDER_MARK) BAD("the state was written on a machine of another byte order");
    if (length != token_length || (size_t)(r.end - r.p) < length ||
        memcmp(r.p, m->token, token_length) != 0)
        BAD("the state belongs to another model (its token is not %s)", m->token);
    if (problems) goto failed;
    r.p += length;
    if (size != need) {
        BAD("%lu bytes given, a state of this model has %lu", (unsigned long)size,
            (unsigned long)need);
        goto failed;
    }
    values = (double *)inst->alloc.calloc(n_values, sizeof(double));
    if (!values) return rt_error(inst, "DeserializeFMUState: out of memory");
    take(&r, counts, sizeof counts);
    if (counts[0] != (uint32_t)m->nx || counts[1] != (uint32_t)m->nu ||
        counts[2] != (uint32_t)m->np || counts[3] != (uint32_t)SOLVER_NUM_SETTINGS)
        BAD("sizes nx %u, nu %u, np %u, settings %u do not match the model (%d, %d, %d, %d)",
            (unsigned)counts[0], (unsigned)counts[1], (unsigned)counts[2], (unsigned)counts[3],
            m->nx, m->nu, m->np, (int)SOLVER_NUM_SETTINGS);
    memcpy(&hash, bytes + size - sizeof hash, sizeof hash);
    if (hash != fnv1a(bytes, size - sizeof hash)) BAD("the checksum does not match (corrupted bytes)");
    take(&r, ints, sizeof ints);
    if (ints[0] != (int32_t)inst->interface)
        BAD("the state is from a %s instance", ints[0] == RT_CO_SIMULATION ? "Co-Simulation"
                                                                           : "Model Exchange");
    if (ints[1] <= 0 || (ints[1] & ~VALID_MODES) || (ints[1] & (ints[1] - 1)))
        BAD("invalid mode %d", (int)ints[1]);
    if (ints[2] != 0 && ints[2] != 1) BAD("invalid x_from_parameters flag %d", (int)ints[2]);
    if (ints[3] != 0 && ints[3] != 1) BAD("invalid stop_time_defined flag %d", (int)ints[3]);
    if (problems) goto failed;
    if (!mode_fits(ints[0], ints[1], ints[2]))
        BAD("mode %s with x_from_parameters = %d is not a state of a %s instance",
            rt_mode_name(ints[1]), (int)ints[2],
            ints[0] == RT_CO_SIMULATION ? "Co-Simulation" : "Model Exchange");
    take(&r, scalars, sizeof scalars);
    take(&r, values, sizeof(double) * n_values);
    problems += check_values(inst, ints[3], scalars, values);
    if (problems) goto failed;
    s = *snapshot;
    if (s && !is_snapshot_of(inst, s)) {
        BAD("the given FMU state to overwrite was not made by this model");
        goto failed;
    }
    if (!s) s = allocate(inst);
    if (!s) {
        inst->alloc.free(values);
        return rt_error(inst, "DeserializeFMUState: out of memory");
    }
    s->interface = ints[0];
    s->mode = ints[1];
    s->x_from_parameters = ints[2];
    s->stop_time_defined = ints[3];
    s->time = scalars[0];
    s->start_time = scalars[1];
    s->stop_time = scalars[2];
    s->memory.h = scalars[3];
    s->memory.err_old = scalars[4];
    memcpy(s->values, values, sizeof(double) * s->n_values);
    *snapshot = s;
    inst->alloc.free(values);
    return RT_OK;
failed:
    if (values) inst->alloc.free(values);
    return rt_error(inst, "DeserializeFMUState: %d problem%s, state rejected", problems,
                    problems == 1 ? "" : "s");
}
