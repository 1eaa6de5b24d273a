/* tm.h -- the small framework of the third-party-style test FMUs in fmus/testmodels/.
 *
 * A model is a folder with model.h (its ModelData struct, value references and sizes), model.c
 * (a variable table TM_VARS plus the tm_model_* functions below) and hand-written
 * fmi2/modelDescription.xml and/or fmi3/modelDescription.xml, as a real exporter ships them.
 * tm_core.c holds what every model shares (instance, modes, get/set by type through the table,
 * FMU state, a generic Co-Simulation stepper with time events); tm_fmi2.c / tm_fmi3.c are the FMI
 * wrappers. The build compiles model.c + tm_core.c + tm_fmi<N>.c into one library. */
#ifndef TM_H
#define TM_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define TM_STR_LEN 128 /* strings live in fixed buffers so that an FMU state is a plain copy */

typedef enum { TM_OK = 0, TM_WARNING = 1, TM_DISCARD = 2, TM_ERROR = 3 } TmStatus;
typedef enum { TM_ME = 0, TM_CS = 1 } TmKind;
typedef enum { TM_INSTANTIATED, TM_INIT, TM_EVENT, TM_CONT, TM_STEP, TM_TERMINATED } TmMode;

/* storage types of the table entries (TM_ENUM is an int64_t; FMI 2 reads it as Integer) */
typedef enum { TM_F64, TM_F32, TM_I8, TM_U8, TM_I16, TM_U16, TM_I32, TM_U32, TM_I64, TM_U64, TM_BOOL, TM_STR, TM_ENUM } TmType;

/* who may set a variable: nobody, before the end of initialization (fixed parameters and
 * initial="exact" states), also in event mode (ME) / step mode (CS) (tunable parameters), always (inputs) */
typedef enum { TM_READ_ONLY, TM_SET_FIXED, TM_SET_TUNABLE, TM_SET_INPUT } TmSet;

typedef struct {
    unsigned vr;
    TmType type;
    size_t offset; /* offsetof(ModelData, field) */
    size_t count;  /* 1 for a scalar, the number of elements for an array */
    TmSet set;
} TmVar;

#define TM_VAR(vr, type, field, count, set) {vr, type, offsetof(ModelData, field), count, set}

#include "model.h" /* ModelData, TM_MODEL_NAME, TM_TOKEN, TM_NX, TM_NZ */

typedef struct TmInstance {
    /* kept across FMU-state restores */
    char name[TM_STR_LEN];
    TmKind kind;
    int fmi;
    bool logging;
    void *env;             /* the importer's environment and logger, as the wrapper needs them */
    void (*logger)(void);
    bool early_return_allowed;
    /* the state proper (copied by get/set FMU state) */
    TmMode mode;
    double time;
    double start_time;
    bool values_changed;      /* continuous states changed at the last event update */
    bool nominals_changed;
    bool terminate;           /* the model asks to end the simulation */
    bool next_event_defined;
    double next_event_time;
    bool cs_terminated;       /* CS: the model stopped (FMI 2 fmi2Terminated) */
    double last_successful_time;
    ModelData m;
} TmInstance;

/* -- implemented by each model.c ----------------------------------------------------------------- */
extern const TmVar TM_VARS[];
extern const size_t TM_NVARS;
void tm_model_reset(TmInstance *c);                 /* all variables to their start values */
void tm_model_calculate(TmInstance *c);             /* outputs and derivatives from states, inputs, parameters */
void tm_model_get_x(TmInstance *c, double x[]);     /* TM_NX continuous states */
void tm_model_set_x(TmInstance *c, const double x[]);
void tm_model_get_dx(TmInstance *c, double dx[]);   /* their derivatives (after tm_model_calculate) */
void tm_model_get_z(TmInstance *c, double z[]);     /* TM_NZ event indicators */
void tm_model_event_update(TmInstance *c);          /* handle whatever event is due (idempotent if none is) */
bool tm_model_step_completed(TmInstance *c);        /* ME completedIntegratorStep: true = enter event mode */
/* CS: a model defining TM_OWN_DO_STEP in model.h integrates a communication step itself (and sets
 * c->time, c->terminate, c->last_successful_time); otherwise tm_core.c's RK4 stepper does it with
 * sub-steps of at most TM_CS_MAX_STEP that stop at time events. */
TmStatus tm_model_do_step(TmInstance *c, double t, double h);

/* -- provided by tm_core.c ------------------------------------------------------------------------- */
TmInstance *tm_new(const char *name, const char *token, TmKind kind, int fmi, bool logging, void *env,
                   void (*logger)(void));
void tm_free(TmInstance *c);
void tm_log(TmInstance *c, TmStatus status, const char *category, const char *fmt, ...);
bool tm_in(TmInstance *c, const char *fn, unsigned allowed_modes); /* mode check (logs) */
#define TM_M(mode) (1u << (mode))
TmStatus tm_get(TmInstance *c, const unsigned vr[], size_t nvr, TmType api, void *values, size_t nvalues);
TmStatus tm_set(TmInstance *c, const unsigned vr[], size_t nvr, TmType api, const void *values, size_t nvalues);
TmStatus tm_enter_init(TmInstance *c, double start_time);
TmStatus tm_exit_init(TmInstance *c);
TmStatus tm_do_step(TmInstance *c, double t, double h);
void tm_reset(TmInstance *c);
/* -- provided by the wrapper (tm_fmi2.c or tm_fmi3.c): hands a message to the importer's logger */
void tm_emit(TmInstance *c, TmStatus status, const char *category, const char *message);

/* FMU state: a heap copy of the instance */
void *tm_state_get(TmInstance *c, void *reuse);
void tm_state_set(TmInstance *c, const void *s);
size_t tm_state_size(void);

#define TM_API_BOOL_INT 100 /* api type of fmi2Boolean (an int) in tm_get/tm_set */

#endif
