/* instance.c -- see instance.h. No global state: several instances may share one library. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instance.h"

static const char *MODE_NAMES[] = {
    "instantiated", "initialization mode", "event mode", "continuous-time mode", "step mode",
    "terminated", "error state"};

void qf_log(QfInstance *c, int status, const char *category, const char *fmt, ...) {
    char msg[512];
    va_list ap;
    if (!c || !c->log) return;
    if (status == QF_OK && !c->logging_on) return; /* debug messages only when asked for */
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    c->log(c->log_env, c->name, status, category, msg);
}

static int fail(QfInstance *c, const char *fmt, const char *a, double t) {
    qf_log(c, QF_ERROR, "logStatusError", fmt, a, t);
    return QF_ERROR;
}

static void set_start_values(QfInstance *c) {
    const ModelInfo *m = c->info;
    unsigned i;
    for (i = 0; i < m->nv; i++) c->v[i] = m->vars[i].start;
    c->init_pending = 1;
    c->dirty = 1;
}

QfInstance *qf_new(const char *name, const char *token, int is_cs, int logging_on,
                   QfLogFn log, void *log_env) {
    const ModelInfo *m = qfModelInfo();
    QfInstance *c = (QfInstance *)calloc(1, sizeof(QfInstance));
    size_t nx = m->nx ? m->nx : 1;
    unsigned i;
    if (!c) return NULL;
    c->info = m;
    c->is_cs = is_cs;
    c->logging_on = logging_on;
    c->log = log;
    c->log_env = log_env;
    c->name = (char *)malloc(strlen(name ? name : "") + 1);
    c->v = (double *)calloc(m->nv, sizeof(double));
    c->x = (double *)calloc(nx, sizeof(double));
    c->dx = (double *)calloc(nx, sizeof(double));
    c->k = (double *)calloc(4 * nx, sizeof(double));
    c->xs = (double *)calloc(nx, sizeof(double));
    c->derived = (unsigned char *)calloc(m->nv, 1);
    c->settable = (unsigned char *)calloc(m->nv, 1);
    if (!c->name || !c->v || !c->x || !c->dx || !c->k || !c->xs || !c->derived || !c->settable) {
        qf_free(c);
        return NULL;
    }
    strcpy(c->name, name ? name : "");
    for (i = 0; i < m->nv; i++) {
        const char *caus = m->vars[i].causality;
        c->derived[i] = strcmp(caus, "output") == 0 || strcmp(caus, "local") == 0;
        c->settable[i] = strcmp(caus, "input") == 0 ? QF_SET_INPUT : (strcmp(caus, "parameter") == 0 ? QF_SET_PARAMETER : 0);
    }
    for (i = 0; i < m->nx; i++) c->derived[m->states[i]] = 0; /* states are stored, not computed */
    if (!token || strcmp(token, m->token) != 0) {
        qf_log(c, QF_ERROR, "logStatusError", "wrong GUID/instantiation token %s, expected %s",
               token ? token : "(null)", m->token);
        qf_free(c);
        return NULL;
    }
    set_start_values(c);
    c->mode = QF_INSTANTIATED;
    return c;
}

void qf_free(QfInstance *c) {
    if (!c) return;
    free(c->name);
    free(c->v);
    free(c->x);
    free(c->dx);
    free(c->k);
    free(c->xs);
    free(c->derived);
    free(c->settable);
    free(c);
}

int qf_check_mode(QfInstance *c, const char *fn, unsigned allowed) {
    if (!c) return QF_FATAL;
    if (allowed & QF_M(c->mode)) return QF_OK;
    qf_log(c, QF_ERROR, "logStatusError", "%s must not be called in %s", fn, MODE_NAMES[c->mode]);
    return QF_ERROR;
}

int qf_reset(QfInstance *c) {
    set_start_values(c);
    c->mode = QF_INSTANTIATED;
    return QF_OK;
}

static void initialize_if_pending(QfInstance *c) {
    if (!c->init_pending) return;
    model_initialize(c->v);
    c->init_pending = 0;
    c->dirty = 1;
}

/* Recompute what is stale: initial states (from parameters), then derivatives and outputs. */
static int refresh(QfInstance *c) {
    const ModelInfo *m = c->info;
    const char *err;
    unsigned i;
    initialize_if_pending(c);
    if (!c->dirty) return QF_OK;
    for (i = 0; i < m->nx; i++) c->x[i] = c->v[m->states[i]];
    err = model_derivatives(c->v, c->v[0], c->x, c->dx);
    if (err) return fail(c, "%s (t = %.17g)", err, c->v[0]);
    for (i = 0; i < m->nx; i++) c->v[m->derivatives[i]] = c->dx[i];
    model_outputs(c->v, c->v[0], c->x, c->dx);
    c->dirty = 0;
    return QF_OK;
}

int qf_enter_init(QfInstance *c, double t0) {
    c->v[0] = t0;
    c->mode = QF_INIT;
    c->init_pending = 1;
    c->dirty = 1;
    return QF_OK;
}

int qf_exit_init(QfInstance *c) {
    double h = c->v[c->info->cs_step_vr];
    int status;
    if (!(h > 0.0) || !isfinite(h)) {
        c->mode = QF_FAILED;
        return fail(c, "parameter %s must be > 0 (t = %.17g)", c->info->vars[c->info->cs_step_vr].name, c->v[0]);
    }
    status = refresh(c);
    if (status > QF_WARNING) {
        c->mode = QF_FAILED;
        return status;
    }
    c->mode = c->is_cs ? QF_STEP : QF_EVENT;
    return QF_OK;
}

int qf_terminate(QfInstance *c) {
    c->mode = QF_TERMINATED;
    return QF_OK;
}

int qf_get(QfInstance *c, const unsigned vr[], size_t n, double out[]) {
    size_t i;
    int status, needs_model = 0;
    for (i = 0; i < n; i++) {
        if (vr[i] >= c->info->nv) {
            qf_log(c, QF_ERROR, "logStatusError", "get: unknown value reference %u", vr[i]);
            return QF_ERROR;
        }
        needs_model |= c->derived[vr[i]];
    }
    initialize_if_pending(c);
    if (needs_model) { /* states, parameters and inputs are stored; the rest is computed */
        status = refresh(c);
        if (status > QF_WARNING) return status;
    }
    for (i = 0; i < n; i++) out[i] = c->v[vr[i]];
    return QF_OK;
}

int qf_set(QfInstance *c, const unsigned vr[], size_t n, const double val[]) {
    size_t i;
    for (i = 0; i < n; i++) {
        const ModelVariable *mv;
        if (vr[i] >= c->info->nv) {
            qf_log(c, QF_ERROR, "logStatusError", "set: unknown value reference %u", vr[i]);
            return QF_ERROR;
        }
        mv = &c->info->vars[vr[i]];
        if (c->settable[vr[i]] == QF_SET_INPUT) {
            /* inputs can be set in every mode but terminated */
        } else if (c->settable[vr[i]] == QF_SET_PARAMETER) {
            if (c->mode != QF_INSTANTIATED && c->mode != QF_INIT) {
                qf_log(c, QF_ERROR, "logStatusError", "set: parameter %s (fixed) cannot be changed in %s",
                       mv->name, MODE_NAMES[c->mode]);
                return QF_ERROR;
            }
            c->init_pending = 1;
        } else {
            qf_log(c, QF_ERROR, "logStatusError", "set: %s (%s) cannot be set", mv->name, mv->causality);
            return QF_ERROR;
        }
        c->v[vr[i]] = val[i];
    }
    c->dirty = 1;
    return QF_OK;
}

int qf_set_time(QfInstance *c, double t) {
    c->v[0] = t;
    c->dirty = 1;
    return QF_OK;
}

static int check_nx(QfInstance *c, const char *fn, size_t n) {
    if (n == c->info->nx) return QF_OK;
    qf_log(c, QF_ERROR, "logStatusError", "%s: %u continuous states, not %u", fn, c->info->nx, (unsigned)n);
    return QF_ERROR;
}

int qf_set_states(QfInstance *c, const double x[], size_t n) {
    unsigned i;
    if (check_nx(c, "setContinuousStates", n)) return QF_ERROR;
    for (i = 0; i < c->info->nx; i++) c->v[c->info->states[i]] = x[i];
    c->dirty = 1;
    return QF_OK;
}

int qf_get_states(QfInstance *c, double x[], size_t n) {
    unsigned i;
    if (check_nx(c, "getContinuousStates", n)) return QF_ERROR;
    initialize_if_pending(c);
    for (i = 0; i < c->info->nx; i++) x[i] = c->v[c->info->states[i]];
    return QF_OK;
}

int qf_get_derivatives(QfInstance *c, double dx[], size_t n) {
    unsigned i;
    int status;
    if (check_nx(c, "getDerivatives", n)) return QF_ERROR;
    status = refresh(c);
    if (status > QF_WARNING) return status;
    for (i = 0; i < c->info->nx; i++) dx[i] = c->dx[i];
    return QF_OK;
}

int qf_get_nominals(QfInstance *c, double x[], size_t n) {
    unsigned i;
    if (check_nx(c, "getNominalsOfContinuousStates", n)) return QF_ERROR;
    for (i = 0; i < c->info->nx; i++) x[i] = 1.0;
    return QF_OK;
}

/* Co-Simulation: advance from t to t + H with classic RK4, the inputs held over the step (ZOH),
 * in n = ceil(H / cs_step) equal sub-steps of H / n <= cs_step, so that H is covered exactly. */
int qf_do_step(QfInstance *c, double t, double H) {
    const ModelInfo *m = c->info;
    unsigned nx = m->nx, i, j;
    double cs_step = c->v[m->cs_step_vr], h, ts;
    double *k1 = c->k, *k2 = c->k + nx, *k3 = c->k + 2 * nx, *k4 = c->k + 3 * nx;
    const char *err = NULL;
    size_t n, s;
    if (fabs(t - c->v[0]) > 1e-9 * fmax(1.0, fabs(t))) {
        qf_log(c, QF_ERROR, "logStatusError",
               "doStep: communication point %.17g differs from the FMU's time %.17g", t, c->v[0]);
        return QF_ERROR;
    }
    if (!(H > 0.0)) {
        qf_log(c, QF_ERROR, "logStatusError", "doStep: step size must be > 0, got %g", H);
        return QF_ERROR;
    }
    n = (size_t)ceil(H / cs_step - 1e-9);
    if (n < 1) n = 1;
    h = H / (double)n;
    for (i = 0; i < nx; i++) c->x[i] = c->v[m->states[i]];
    for (s = 0; s < n && !err; s++) {
        ts = t + (double)s * h;
        if ((err = model_derivatives(c->v, ts, c->x, k1))) break;
        for (j = 0; j < nx; j++) c->xs[j] = c->x[j] + 0.5 * h * k1[j];
        ts = t + (double)s * h + 0.5 * h;
        if ((err = model_derivatives(c->v, ts, c->xs, k2))) break;
        for (j = 0; j < nx; j++) c->xs[j] = c->x[j] + 0.5 * h * k2[j];
        if ((err = model_derivatives(c->v, ts, c->xs, k3))) break;
        for (j = 0; j < nx; j++) c->xs[j] = c->x[j] + h * k3[j];
        ts = t + (double)s * h + h;
        if ((err = model_derivatives(c->v, ts, c->xs, k4))) break;
        for (j = 0; j < nx; j++) c->x[j] += (h / 6.0) * (k1[j] + 2.0 * (k2[j] + k3[j]) + k4[j]);
    }
    if (err) {
        c->mode = QF_FAILED;
        qf_log(c, QF_ERROR, "logStatusError", "doStep from t = %.17g: %s (RK4 stage at t = %.17g)", t, err, ts);
        return QF_ERROR;
    }
    for (i = 0; i < nx; i++) c->v[m->states[i]] = c->x[i];
    c->v[0] = t + H;
    c->dirty = 1;
    return QF_OK;
}

/* FMU state: the mode, the pending flag and a copy of every variable. */
typedef struct {
    unsigned nv;
    int mode;
    int init_pending;
    double v[1];
} QfState;

size_t qf_state_size(QfInstance *c) {
    return sizeof(QfState) + (c->info->nv - 1) * sizeof(double);
}

void *qf_state_get(QfInstance *c) {
    QfState *s = (QfState *)malloc(qf_state_size(c));
    if (!s) return NULL;
    s->nv = c->info->nv;
    s->mode = (int)c->mode;
    s->init_pending = c->init_pending;
    memcpy(s->v, c->v, c->info->nv * sizeof(double));
    return s;
}

int qf_state_set(QfInstance *c, const void *p) {
    const QfState *s = (const QfState *)p;
    if (!s || s->nv != c->info->nv) {
        qf_log(c, QF_ERROR, "logStatusError", "setFMUState: state does not belong to this model");
        return QF_ERROR;
    }
    c->mode = (QfMode)s->mode;
    c->init_pending = s->init_pending;
    memcpy(c->v, s->v, c->info->nv * sizeof(double));
    c->dirty = 1;
    return QF_OK;
}

void qf_state_free(void *s) { free(s); }

int qf_state_serialize(QfInstance *c, const void *s, char *buf, size_t size) {
    if (size != qf_state_size(c)) {
        qf_log(c, QF_ERROR, "logStatusError", "serializeFMUState: buffer of %u bytes, need %u",
               (unsigned)size, (unsigned)qf_state_size(c));
        return QF_ERROR;
    }
    memcpy(buf, s, size);
    return QF_OK;
}

void *qf_state_deserialize(QfInstance *c, const char *buf, size_t size) {
    QfState *s;
    if (size != qf_state_size(c)) {
        qf_log(c, QF_ERROR, "logStatusError", "deserializeFMUState: %u bytes, expected %u",
               (unsigned)size, (unsigned)qf_state_size(c));
        return NULL;
    }
    s = (QfState *)malloc(size);
    if (s) memcpy(s, buf, size);
    if (s && s->nv != c->info->nv) {
        free(s);
        return NULL;
    }
    return s;
}

/* Directional derivative (ModelInfo.directional): seeds of states go into x_seed, of inputs into
 * v_seed; an unknown is a derivative (from the model's forward mode) or a state (its own seed). */
static int state_index(const ModelInfo *m, const unsigned *table, unsigned vr) {
    unsigned i;
    for (i = 0; i < m->nx; i++)
        if (table[i] == vr) return (int)i;
    return -1;
}

int qf_directional(QfInstance *c, const unsigned unknown[], size_t n_unknown, const unsigned known[],
                   size_t n_known, const double seed[], double out[]) {
    const ModelInfo *m = c->info;
    size_t nx = m->nx ? m->nx : 1, i;
    double *x_seed = (double *)calloc(nx, sizeof(double));
    double *dx_dot = (double *)calloc(nx, sizeof(double));
    double *v_seed = (double *)calloc(m->nv, sizeof(double));
    const char *err = NULL;
    int status = QF_OK, k;
    if (!x_seed || !dx_dot || !v_seed) {
        qf_log(c, QF_ERROR, "logStatusError", "getDirectionalDerivative: out of memory");
        status = QF_ERROR;
        goto done;
    }
    for (i = 0; i < n_known; i++) {
        if (known[i] < m->nv && (k = state_index(m, m->states, known[i])) >= 0) x_seed[k] += seed[i];
        else if (known[i] < m->nv && c->settable[known[i]] == QF_SET_INPUT) v_seed[known[i]] += seed[i];
        else {
            qf_log(c, QF_ERROR, "logStatusError", "getDirectionalDerivative: known value reference %u is not a "
                   "continuous state or an input", known[i]);
            status = QF_ERROR;
            goto done;
        }
    }
    for (i = 0; i < n_unknown; i++) {
        if (unknown[i] >= m->nv || (state_index(m, m->derivatives, unknown[i]) < 0 && state_index(m, m->states, unknown[i]) < 0)) {
            qf_log(c, QF_ERROR, "logStatusError", "getDirectionalDerivative: unknown value reference %u is not a "
                   "state derivative or a state output", unknown[i]);
            status = QF_ERROR;
            goto done;
        }
    }
    initialize_if_pending(c);
    for (i = 0; i < m->nx; i++) c->x[i] = c->v[m->states[i]];
    err = m->directional(c->v, c->v[0], c->x, x_seed, v_seed, dx_dot);
    if (err) {
        status = fail(c, "%s (t = %.17g)", err, c->v[0]);
        goto done;
    }
    for (i = 0; i < n_unknown; i++) {
        k = state_index(m, m->derivatives, unknown[i]);
        out[i] = k >= 0 ? dx_dot[k] : x_seed[state_index(m, m->states, unknown[i])];
    }
done:
    free(x_seed);
    free(dx_dot);
    free(v_seed);
    return status;
}
