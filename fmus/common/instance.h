/* instance.h -- FMI-version-independent instance logic shared by fmi2.c and fmi3.c:
 * the variable store, the mode machine, Model Exchange evaluation, the fixed-step RK4 of
 * Co-Simulation and FMU-state copies. Status codes are numbered as in FMI 2 and FMI 3. */
#ifndef QF_INSTANCE_H
#define QF_INSTANCE_H

#include <stddef.h>
#include "model_api.h"

enum { QF_SET_INPUT = 1, QF_SET_PARAMETER = 2 };
enum { QF_OK = 0, QF_WARNING = 1, QF_DISCARD = 2, QF_ERROR = 3, QF_FATAL = 4 };

typedef enum {
    QF_INSTANTIATED, QF_INIT, QF_EVENT, QF_CONTINUOUS, QF_STEP, QF_TERMINATED, QF_FAILED
} QfMode;

/* Forwards one formatted message to the importer (the wrapper adapts it to its callback). */
typedef void (*QfLogFn)(void *wrapper_env, const char *instance_name, int status,
                        const char *category, const char *message);

typedef struct {
    const ModelInfo *info;
    char *name;
    int is_cs;
    int logging_on;
    QfMode mode;
    QfLogFn log;
    void *log_env;
    void *wrapper_env;      /* for the wrapper's own use (FMI 2 callbacks, FMI 3 environment) */
    double *v;              /* v[vr], v[0] = time */
    double *x, *dx, *k, *xs; /* scratch: states, derivatives, RK4 stages (4 nx), stage state */
    unsigned char *derived; /* derived[vr]: computed by the model (non-state outputs, locals) */
    unsigned char *settable; /* settable[vr]: QF_SET_INPUT, QF_SET_PARAMETER or 0 (from the causality) */
    int init_pending;       /* states must be recomputed from the parameters */
    int dirty;              /* derivatives and outputs are stale */
} QfInstance;

QfInstance *qf_new(const char *name, const char *token, int is_cs, int logging_on,
                   QfLogFn log, void *log_env);
void qf_free(QfInstance *c);
void qf_log(QfInstance *c, int status, const char *category, const char *fmt, ...);
int qf_check_mode(QfInstance *c, const char *fn, unsigned allowed);
#define QF_M(mode) (1u << (mode))

int qf_reset(QfInstance *c);
int qf_enter_init(QfInstance *c, double t0);
int qf_exit_init(QfInstance *c);
int qf_terminate(QfInstance *c);

int qf_get(QfInstance *c, const unsigned vr[], size_t n, double out[]);
int qf_set(QfInstance *c, const unsigned vr[], size_t n, const double val[]);

int qf_set_time(QfInstance *c, double t);
int qf_set_states(QfInstance *c, const double x[], size_t n);
int qf_get_states(QfInstance *c, double x[], size_t n);
int qf_get_derivatives(QfInstance *c, double dx[], size_t n);
int qf_get_nominals(QfInstance *c, double x[], size_t n);

int qf_do_step(QfInstance *c, double t, double h);

/* d(unknown)/d(known) . seed for unknowns = derivatives or states, knowns = states or inputs
 * (ModelInfo.directional; the caller checks that the model provides it). */
int qf_directional(QfInstance *c, const unsigned unknown[], size_t n_unknown, const unsigned known[],
                   size_t n_known, const double seed[], double out[]);

void *qf_state_get(QfInstance *c);
int qf_state_set(QfInstance *c, const void *s);
void qf_state_free(void *s);
size_t qf_state_size(QfInstance *c);
int qf_state_serialize(QfInstance *c, const void *s, char *buf, size_t size);
void *qf_state_deserialize(QfInstance *c, const char *buf, size_t size);

#endif
