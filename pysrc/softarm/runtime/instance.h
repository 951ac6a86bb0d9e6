/*
 * instance.h -- one FMU instance, independent of the FMI version.
 *
 * fmi2Functions.c and fmi3Functions.c translate the FMI API onto these
 * functions; everything that does not depend on the FMI version (modes,
 * variables, initialization, stepping, Jacobians, logging) lives here.
 * Status codes have the numeric values of fmi2Status / fmi3Status.
 */
#ifndef SOFTARM_INSTANCE_H
#define SOFTARM_INSTANCE_H

#include <stddef.h>

#include "model.h"
#include "solver.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef enum { RT_OK = 0, RT_WARNING = 1, RT_DISCARD = 2, RT_ERROR = 3, RT_FATAL = 4 } RtStatus;

typedef enum { RT_MODEL_EXCHANGE = 0, RT_CO_SIMULATION = 1 } RtInterface;

/* Modes of the FMI state machines (bit flags, so that a function can name
 * the set of modes it may be called in). STEP is FMI 2 "stepComplete" and
 * FMI 3 "Step Mode". */
typedef enum {
    MODE_INSTANTIATED = 1 << 0,
    MODE_INITIALIZATION = 1 << 1,
    MODE_EVENT = 1 << 2,
    MODE_CONTINUOUS_TIME = 1 << 3,
    MODE_STEP = 1 << 4,
    MODE_TERMINATED = 1 << 5,
    MODE_ERROR = 1 << 6,
    MODE_FATAL = 1 << 7
} RtMode;

#define MODE_ANY_BUT_FATAL (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | \
                            MODE_CONTINUOUS_TIME | MODE_STEP | MODE_TERMINATED | MODE_ERROR)
/* Where values of variables may be read (both FMI versions). */
#define MODE_GET (MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP | \
                  MODE_TERMINATED | MODE_ERROR)
/* Where the FMI functions of both versions may be called. */
#define ALL_MODES MODE_ANY_BUT_FATAL
#define MODES_SET (MODE_INSTANTIATED | MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | \
                   MODE_STEP)
#define MODES_ME_GET (MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_TERMINATED | \
                      MODE_ERROR)
#define MODES_DERIVATIVES (MODE_INITIALIZATION | MODE_EVENT | MODE_CONTINUOUS_TIME | MODE_STEP | \
                           MODE_TERMINATED)

/* Log categories; the names are the FMI standard ones and are what
 * modelDescription.xml lists under LogCategories. */
typedef enum {
    LOG_EVENTS = 0,
    LOG_STATUS_WARNING,
    LOG_STATUS_DISCARD,
    LOG_STATUS_ERROR,
    LOG_STATUS_FATAL,
    LOG_ALL,
    LOG_NUM_CATEGORIES
} RtLogCategory;

extern const char *const RT_LOG_CATEGORY_NAMES[LOG_NUM_CATEGORIES];

/* Delivers one formatted message; env is the instance's copy of the
 * FMI-specific callback data. */
typedef void (*RtLogger)(const void *env, const char *instance_name, RtStatus status,
                         const char *category, const char *message);

typedef struct {
    void *(*calloc)(size_t count, size_t size);
    void (*free)(void *pointer);
} RtAllocator;

typedef struct Instance {
    const ModelInfo *model;
    RtAllocator alloc;
    RtLogger logger;
    void *logger_env;              /* copy of the FMI callback data */
    char *name;
    char *resource_location;
    RtInterface interface;
    int event_mode_used;           /* FMI 3 CS: exitInitializationMode -> event mode */
    int mode;                      /* one RtMode */
    int log_on[LOG_NUM_CATEGORIES];

    double time;
    double start_time;
    double stop_time;
    int stop_time_defined;

    double *x, *xdot, *u, *p, *y;  /* [nx], [nx], [nu], [np], [ny] */
    double settings[SOLVER_NUM_SETTINGS];
    int x_from_parameters;         /* before initialization ends, x = initial_states(p) */
    int xdot_valid;                /* xdot == f(time, x, u, p) */
    int y_valid;                   /* y == g(time, x, u, p) */

    int x_valid;                   /* x == initial_states(p) while x_from_parameters */
    double *jacobian;              /* A, B, C, D one after the other */
    double *check_ok;              /* [nchecks] */
    Solver solver;
    double *solver_work;
    char message[1024];
} Instance;

/* ---- life cycle ---- */

/* Checks the model description tables, copies name, resource location and
 * logger data, applies the start values. Returns NULL (after logging the
 * reasons through logger, when it is given) if the token does not match, an
 * argument is missing or memory runs out. */
Instance *rt_instantiate(const ModelInfo *model, const char *name, RtInterface interface,
                         const char *token, const char *resource_location,
                         RtAllocator alloc, RtLogger logger, const void *logger_env,
                         size_t logger_env_size, int logging_on);
void rt_free(Instance *inst);

/* Every problem of the model's tables, logged; returns the number found. */
int rt_check_model(Instance *inst, const ModelInfo *model);
/* Name of the variable of a kind and index (for messages), or "?". */
const char *rt_variable_name(const ModelInfo *model, ModelVarKind kind, int index);

/* ---- logging and modes ---- */

void rt_log(Instance *inst, RtStatus status, RtLogCategory category, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;
/* Logs an error, moves the instance to the error mode, returns RT_ERROR. */
RtStatus rt_error(Instance *inst, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 2, 3)))
#endif
    ;
/* Returns 1 if the instance is in one of `modes`; else logs and errors. */
int rt_allowed(Instance *inst, const char *function, int modes);
/* Returns 1 if the instance was instantiated for `wanted`; else logs and errors. */
int rt_interface_is(Instance *inst, const char *function, RtInterface wanted);
/* Returns 1 if n == 0 or both arrays are given; else logs and errors. */
int rt_arrays_given(Instance *inst, const char *function, size_t n, const void *a, const void *b);
const char *rt_mode_name(int mode);
RtStatus rt_set_debug_logging(Instance *inst, int logging_on, size_t n,
                              const char *const categories[]);
RtStatus rt_unsupported(Instance *inst, const char *function, const char *why);

/* ---- initialization and mode changes ---- */

RtStatus rt_setup_experiment(Instance *inst, int tolerance_defined, double tolerance,
                             double start_time, int stop_time_defined, double stop_time);
RtStatus rt_enter_initialization(Instance *inst);
/* Checks parameters and solver settings (logging every problem), then
 * x0 = initial_states(p); moves to `next_mode`. */
RtStatus rt_exit_initialization(Instance *inst, int next_mode);
/* Checks parameters (types, declared min/max, the model's asserts) and
 * solver settings as initialization does, logging every problem; returns
 * how many were found. Used for restored FMU states too. */
int rt_check_parameters(Instance *inst, const double *p, const double *settings);
RtStatus rt_terminate(Instance *inst);
RtStatus rt_reset(Instance *inst);

/* ---- variables ---- */

const ModelVariable *rt_find_variable(const ModelInfo *model, unsigned int vr);
/* Value of one variable as a double (Integer and Boolean too). */
RtStatus rt_get(Instance *inst, unsigned int vr, ModelVarType type, double *value);
RtStatus rt_set(Instance *inst, unsigned int vr, ModelVarType type, double value);
const char *rt_type_name(ModelVarType type);
/* Bring x (before initialization ends), xdot or y up to date. */
RtStatus rt_update_states(Instance *inst);
RtStatus rt_update_derivatives(Instance *inst);
RtStatus rt_update_outputs(Instance *inst);

/* ---- Model Exchange ---- */

RtStatus rt_set_time(Instance *inst, double time);
RtStatus rt_set_states(Instance *inst, const double *x, size_t nx);
RtStatus rt_get_states(Instance *inst, double *x, size_t nx);
RtStatus rt_get_derivatives(Instance *inst, double *xdot, size_t nx);
RtStatus rt_check_count(Instance *inst, const char *function, const char *what, size_t given,
                        size_t expected);

/* ---- Co-Simulation ---- */

RtStatus rt_do_step(Instance *inst, double current_time, double step_size);

/* ---- partial derivatives ---- */

/* sensitivity[i] = sum_j d unknown_i / d known_j * seed[j] (adjoint = 0), or
 * sensitivity[j] = sum_i seed[i] * d unknown_i / d known_j (adjoint = 1). */
RtStatus rt_partial_derivatives(Instance *inst, const char *function,
                                const unsigned int unknowns[], size_t n_unknowns,
                                const unsigned int knowns[], size_t n_knowns, const double seed[],
                                double sensitivity[], int adjoint);

#ifdef __cplusplus
}
#endif

#endif /* SOFTARM_INSTANCE_H */
