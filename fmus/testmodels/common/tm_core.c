/* tm_core.c -- what every test model shares: the instance, mode checks, get/set of variables by
 * type through the model's table TM_VARS, FMU state, and the generic Co-Simulation stepper. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "tm.h"

#ifndef TM_CS_MAX_STEP
#define TM_CS_MAX_STEP 1e-3 /* largest internal RK4 step of the generic CS stepper */
#endif

static const char *MODE_NAMES[] = {"Instantiated", "Initialization Mode", "Event Mode", "Continuous-Time Mode",
                                   "Step Mode", "Terminated"};

void tm_log(TmInstance *c, TmStatus status, const char *category, const char *fmt, ...) {
    char msg[512];
    va_list ap;
    if (!c || (!c->logging && status == TM_OK)) return;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    tm_emit(c, status, category, msg);
}

bool tm_in(TmInstance *c, const char *fn, unsigned allowed) {
    if (allowed & TM_M(c->mode)) return true;
    tm_log(c, TM_ERROR, "logStatusError", "%s must not be called in %s", fn, MODE_NAMES[c->mode]);
    return false;
}

static void clear_events(TmInstance *c) {
    c->values_changed = c->nominals_changed = c->terminate = c->next_event_defined = c->cs_terminated = false;
    c->next_event_time = 0.0;
    c->last_successful_time = c->time;
}

TmInstance *tm_new(const char *name, const char *token, TmKind kind, int fmi, bool logging, void *env,
                   void (*logger)(void)) {
    TmInstance *c = (TmInstance *)calloc(1, sizeof(TmInstance));
    if (!c) return NULL;
    snprintf(c->name, sizeof c->name, "%s", name ? name : "");
    c->kind = kind;
    c->fmi = fmi;
    c->logging = logging;
    c->env = env;
    c->logger = logger;
    if (!token || strcmp(token, TM_TOKEN) != 0) {
        tm_log(c, TM_ERROR, "logStatusError", "instantiation token %s does not match this FMU's %s (%s)",
               token ? token : "(null)", TM_TOKEN, TM_MODEL_NAME);
        free(c);
        return NULL;
    }
#ifdef TM_CS_ONLY
    if (kind == TM_ME) {
        tm_log(c, TM_ERROR, "logStatusError", "%s offers Co-Simulation only", TM_MODEL_NAME);
        free(c);
        return NULL;
    }
#endif
    tm_reset(c);
    return c;
}

void tm_free(TmInstance *c) { free(c); }

void tm_reset(TmInstance *c) {
    c->mode = TM_INSTANTIATED;
    c->time = c->start_time = 0.0;
    memset(&c->m, 0, sizeof c->m);
    tm_model_reset(c);
    clear_events(c);
}

TmStatus tm_enter_init(TmInstance *c, double start_time) {
    c->start_time = c->time = start_time;
    c->last_successful_time = start_time;
    c->mode = TM_INIT;
    return TM_OK;
}

TmStatus tm_exit_init(TmInstance *c) {
    tm_model_calculate(c);
    if (c->kind == TM_CS) {
        tm_model_event_update(c); /* no event is due at the start; this sets the first time event */
        c->mode = TM_STEP;
    } else {
        c->mode = TM_EVENT;
    }
    return TM_OK;
}

/* -- get / set through the table ----------------------------------------------------------------- */
static size_t type_size(TmType t) {
    switch (t) {
    case TM_F64: case TM_I64: case TM_U64: case TM_ENUM: return 8;
    case TM_F32: case TM_I32: case TM_U32: return 4;
    case TM_I16: case TM_U16: return 2;
    case TM_I8: case TM_U8: return 1;
    case TM_BOOL: return sizeof(bool);
    case TM_STR: return TM_STR_LEN;
    }
    return 0;
}

static const char *TYPE_NAMES[] = {"Float64/Real", "Float32", "Int8", "UInt8", "Int16", "UInt16", "Int32/Integer",
                                   "UInt32", "Int64", "UInt64", "Boolean", "String", "Enumeration"};

static const TmVar *find(unsigned vr) {
    size_t i;
    for (i = 0; i < TM_NVARS; i++)
        if (TM_VARS[i].vr == vr) return &TM_VARS[i];
    return NULL;
}

static bool compatible(TmType var, int api, int fmi) {
    if ((int)var == api) return true;
    if (var == TM_ENUM) return (fmi == 2 && api == TM_I32) || (fmi == 3 && api == TM_I64);
    return var == TM_BOOL && api == TM_API_BOOL_INT;
}

static const TmVar *lookup(TmInstance *c, unsigned vr, int api, const char *what) {
    const TmVar *v = find(vr);
    if (!v) {
        tm_log(c, TM_ERROR, "logStatusError", "%s: unknown value reference %u", what, vr);
        return NULL;
    }
    if (!compatible(v->type, api, c->fmi)) {
        tm_log(c, TM_ERROR, "logStatusError", "%s: value reference %u is a %s variable", what, vr, TYPE_NAMES[v->type]);
        return NULL;
    }
    return v;
}

TmStatus tm_get(TmInstance *c, const unsigned vr[], size_t nvr, TmType api, void *values, size_t nvalues) {
    size_t i, k, n = 0;
    tm_model_calculate(c);
    for (i = 0; i < nvr; i++) {
        const TmVar *v;
        const char *base;
        if (vr[i] == 0 && api == TM_F64) { /* the independent variable */
            if (n >= nvalues) goto too_few;
            ((double *)values)[n++] = c->time;
            continue;
        }
        v = lookup(c, vr[i], (int)api, "get");
        if (!v) return TM_ERROR;
        base = (const char *)&c->m + v->offset;
        for (k = 0; k < v->count; k++, n++) {
            const char *p = base + k * type_size(v->type);
            if (n >= nvalues) goto too_few;
            switch ((int)api) {
            case TM_F64: ((double *)values)[n] = *(const double *)p; break;
            case TM_F32: ((float *)values)[n] = *(const float *)p; break;
            case TM_I8: ((int8_t *)values)[n] = *(const int8_t *)p; break;
            case TM_U8: ((uint8_t *)values)[n] = *(const uint8_t *)p; break;
            case TM_I16: ((int16_t *)values)[n] = *(const int16_t *)p; break;
            case TM_U16: ((uint16_t *)values)[n] = *(const uint16_t *)p; break;
            case TM_I32:
                ((int32_t *)values)[n] = v->type == TM_ENUM ? (int32_t)*(const int64_t *)p : *(const int32_t *)p;
                break;
            case TM_U32: ((uint32_t *)values)[n] = *(const uint32_t *)p; break;
            case TM_I64: ((int64_t *)values)[n] = *(const int64_t *)p; break;
            case TM_U64: ((uint64_t *)values)[n] = *(const uint64_t *)p; break;
            case TM_BOOL: ((bool *)values)[n] = *(const bool *)p; break;
            case TM_API_BOOL_INT: ((int *)values)[n] = *(const bool *)p ? 1 : 0; break;
            case TM_STR: ((const char **)values)[n] = p; break;
            default: return TM_ERROR;
            }
        }
    }
    if (n != nvalues) {
        tm_log(c, TM_ERROR, "logStatusError", "get: %zu values requested but the value references hold %zu", nvalues, n);
        return TM_ERROR;
    }
    return TM_OK;
too_few:
    tm_log(c, TM_ERROR, "logStatusError", "get: the value references hold more than the %zu values given", nvalues);
    return TM_ERROR;
}

static bool may_set(TmInstance *c, const TmVar *v) {
    unsigned allowed = 0;
    switch (v->set) {
    case TM_READ_ONLY: break;
    case TM_SET_FIXED: allowed = TM_M(TM_INSTANTIATED) | TM_M(TM_INIT); break;
    case TM_SET_TUNABLE:
        allowed = TM_M(TM_INSTANTIATED) | TM_M(TM_INIT) | (c->kind == TM_ME ? TM_M(TM_EVENT) : TM_M(TM_STEP));
        break;
    case TM_SET_INPUT:
        allowed = TM_M(TM_INSTANTIATED) | TM_M(TM_INIT) | TM_M(TM_EVENT) | TM_M(TM_CONT) | TM_M(TM_STEP);
        break;
    }
    if (allowed & TM_M(c->mode)) return true;
    tm_log(c, TM_ERROR, "logStatusError", "set: value reference %u cannot be set in %s", v->vr, MODE_NAMES[c->mode]);
    return false;
}

TmStatus tm_set(TmInstance *c, const unsigned vr[], size_t nvr, TmType api, const void *values, size_t nvalues) {
    size_t i, k, n = 0;
    for (i = 0; i < nvr; i++) {
        const TmVar *v = lookup(c, vr[i], (int)api, "set");
        char *base;
        if (!v || !may_set(c, v)) return TM_ERROR;
        base = (char *)&c->m + v->offset;
        for (k = 0; k < v->count; k++, n++) {
            char *p = base + k * type_size(v->type);
            if (n >= nvalues) {
                tm_log(c, TM_ERROR, "logStatusError", "set: the value references hold more than the %zu values given", nvalues);
                return TM_ERROR;
            }
            switch ((int)api) {
            case TM_F64: *(double *)p = ((const double *)values)[n]; break;
            case TM_F32: *(float *)p = ((const float *)values)[n]; break;
            case TM_I8: *(int8_t *)p = ((const int8_t *)values)[n]; break;
            case TM_U8: *(uint8_t *)p = ((const uint8_t *)values)[n]; break;
            case TM_I16: *(int16_t *)p = ((const int16_t *)values)[n]; break;
            case TM_U16: *(uint16_t *)p = ((const uint16_t *)values)[n]; break;
            case TM_I32:
                if (v->type == TM_ENUM) *(int64_t *)p = ((const int32_t *)values)[n];
                else *(int32_t *)p = ((const int32_t *)values)[n];
                break;
            case TM_U32: *(uint32_t *)p = ((const uint32_t *)values)[n]; break;
            case TM_I64: *(int64_t *)p = ((const int64_t *)values)[n]; break;
            case TM_U64: *(uint64_t *)p = ((const uint64_t *)values)[n]; break;
            case TM_BOOL: *(bool *)p = ((const bool *)values)[n]; break;
            case TM_API_BOOL_INT: *(bool *)p = ((const int *)values)[n] != 0; break;
            case TM_STR: {
                const char *s = ((const char *const *)values)[n];
                if (!s || strlen(s) >= TM_STR_LEN) {
                    tm_log(c, TM_ERROR, "logStatusError", "set: value reference %u: strings hold at most %d characters",
                           v->vr, TM_STR_LEN - 1);
                    return TM_ERROR;
                }
                strcpy(p, s);
                break;
            }
            default: return TM_ERROR;
            }
        }
    }
    if (n != nvalues) {
        tm_log(c, TM_ERROR, "logStatusError", "set: %zu values given but the value references hold %zu", nvalues, n);
        return TM_ERROR;
    }
    return TM_OK;
}

/* -- Co-Simulation ------------------------------------------------------------------------------- */
#ifndef TM_OWN_DO_STEP
static void rk4(TmInstance *c, double dt) {
    double x[TM_NX + 1], x0[TM_NX + 1], k1[TM_NX + 1], k2[TM_NX + 1], k3[TM_NX + 1], k4[TM_NX + 1];
    double t0 = c->time;
    int i;
    if (TM_NX == 0) return;
    tm_model_get_x(c, x0);
    tm_model_calculate(c);
    tm_model_get_dx(c, k1);
    for (i = 0; i < TM_NX; i++) x[i] = x0[i] + 0.5 * dt * k1[i];
    c->time = t0 + 0.5 * dt;
    tm_model_set_x(c, x);
    tm_model_calculate(c);
    tm_model_get_dx(c, k2);
    for (i = 0; i < TM_NX; i++) x[i] = x0[i] + 0.5 * dt * k2[i];
    tm_model_set_x(c, x);
    tm_model_calculate(c);
    tm_model_get_dx(c, k3);
    for (i = 0; i < TM_NX; i++) x[i] = x0[i] + dt * k3[i];
    c->time = t0 + dt;
    tm_model_set_x(c, x);
    tm_model_calculate(c);
    tm_model_get_dx(c, k4);
    for (i = 0; i < TM_NX; i++) x[i] = x0[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
    tm_model_set_x(c, x);
    c->time = t0;
}

/* RK4 sub-steps of at most TM_CS_MAX_STEP; a sub-step ends on every time event, which is handled
 * there (event update), so time events are exact. State events (TM_NZ > 0) are handled at the end
 * of the sub-step in which an indicator changed sign (models needing exact ones define TM_OWN_DO_STEP). */
TmStatus tm_model_do_step(TmInstance *c, double t, double h) {
    const double t_end = t + h, eps = 1e-12 * fmax(1.0, fabs(t_end));
    double z0[TM_NZ + 1], z1[TM_NZ + 1];
    int i, stalls = 0;
    c->time = t;
    tm_model_calculate(c);
    tm_model_get_z(c, z0);
    while (c->time < t_end - eps) {
        double dt = t_end - c->time, next;
        bool at_event = false;
        if (dt > TM_CS_MAX_STEP) dt = TM_CS_MAX_STEP;
        if (c->next_event_defined && c->next_event_time <= c->time + dt + eps) {
            dt = c->next_event_time - c->time;
            at_event = true;
        }
        if (dt > 0) rk4(c, dt);
        next = at_event ? c->next_event_time : c->time + dt;
        c->time = (t_end - next <= eps) ? t_end : next;
        tm_model_calculate(c);
        tm_model_get_z(c, z1);
        for (i = 0; i < TM_NZ; i++)
            if ((z0[i] > 0) != (z1[i] > 0)) at_event = true;
        if (at_event) {
            tm_model_event_update(c);
            tm_model_calculate(c);
            tm_model_get_z(c, z1);
            if (dt <= 0 && ++stalls > 100) {
                tm_log(c, TM_ERROR, "logStatusError", "time events do not advance at t = %g", c->time);
                return TM_ERROR;
            }
        }
        for (i = 0; i < TM_NZ; i++) z0[i] = z1[i];
        if (c->terminate) {
            c->cs_terminated = true;
            c->last_successful_time = c->time;
            return TM_OK;
        }
    }
    c->time = t_end;
    c->last_successful_time = t_end;
    return TM_OK;
}
#endif

TmStatus tm_do_step(TmInstance *c, double t, double h) {
    if (h < 0) {
        tm_log(c, TM_ERROR, "logStatusError", "doStep: negative communication step %g", h);
        return TM_ERROR;
    }
    if (fabs(t - c->time) > 1e-9 * fmax(1.0, fabs(t))) {
        tm_log(c, TM_ERROR, "logStatusError", "doStep: communication point %.17g is not the FMU's time %.17g", t, c->time);
        return TM_ERROR;
    }
    if (c->cs_terminated) {
        tm_log(c, TM_ERROR, "logStatusError", "doStep: the FMU has already stopped at t = %g", c->last_successful_time);
        return TM_ERROR;
    }
    return tm_model_do_step(c, t, h);
}

/* -- FMU state ----------------------------------------------------------------------------------- */
size_t tm_state_size(void) { return sizeof(TmInstance); }

void *tm_state_get(TmInstance *c, void *reuse) {
    TmInstance *s = reuse ? (TmInstance *)reuse : (TmInstance *)malloc(sizeof(TmInstance));
    if (s) memcpy(s, c, sizeof(TmInstance));
    return s;
}

void tm_state_set(TmInstance *c, const void *state) {
    TmInstance keep = *c;
    memcpy(c, state, sizeof(TmInstance));
    memcpy(c->name, keep.name, sizeof c->name);
    c->kind = keep.kind;
    c->fmi = keep.fmi;
    c->logging = keep.logging;
    c->env = keep.env;
    c->logger = keep.logger;
    c->early_return_allowed = keep.early_return_allowed;
}
