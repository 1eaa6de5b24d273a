/* bouncingball: der(h) = v, der(v) = -g; event indicator z = h. At the event (h <= 0 while falling)
 * v := -e*v and h := 0; if then |v| < v_min the ball rests (h = v = 0, derivatives 0, no events). */
#include <math.h>

#include "tm.h"

const TmVar TM_VARS[] = {
    TM_VAR(VR_H, TM_F64, h, 1, TM_SET_FIXED),          TM_VAR(VR_DER_H, TM_F64, der_h, 1, TM_READ_ONLY),
    TM_VAR(VR_V, TM_F64, v, 1, TM_SET_FIXED),          TM_VAR(VR_DER_V, TM_F64, der_v, 1, TM_READ_ONLY),
    TM_VAR(VR_G, TM_F64, g, 1, TM_SET_FIXED),          TM_VAR(VR_E, TM_F64, e, 1, TM_SET_TUNABLE),
    TM_VAR(VR_V_MIN, TM_F64, v_min, 1, TM_SET_FIXED),
};
const size_t TM_NVARS = sizeof TM_VARS / sizeof TM_VARS[0];

void tm_model_reset(TmInstance *c) {
    ModelData *m = &c->m;
    m->h = 1.0;
    m->v = 0.0;
    m->g = 9.81;
    m->e = 0.7;
    m->v_min = 0.1;
    m->resting = false;
}

void tm_model_calculate(TmInstance *c) {
    ModelData *m = &c->m;
    m->der_h = m->resting ? 0.0 : m->v;
    m->der_v = m->resting ? 0.0 : -m->g;
}

void tm_model_get_x(TmInstance *c, double x[]) {
    x[0] = c->m.h;
    x[1] = c->m.v;
}

void tm_model_set_x(TmInstance *c, const double x[]) {
    c->m.h = x[0];
    c->m.v = x[1];
}

void tm_model_get_dx(TmInstance *c, double dx[]) {
    dx[0] = c->m.der_h;
    dx[1] = c->m.der_v;
}

void tm_model_get_z(TmInstance *c, double z[]) { z[0] = c->m.h; }

static void bounce(TmInstance *c) {
    ModelData *m = &c->m;
    m->h = 0.0;
    m->v = -m->e * m->v;
    if (fabs(m->v) < m->v_min) {
        m->v = 0.0;
        m->resting = true;
    }
    tm_log(c, TM_OK, "logEvents", "bounce at t = %.17g, v = %g%s", c->time, m->v, m->resting ? " (rests)" : "");
}

void tm_model_event_update(TmInstance *c) {
    if (!c->m.resting && c->m.h <= 0.0 && c->m.v < 0.0) {
        bounce(c);
        c->values_changed = true;
    }
    c->next_event_defined = false;
    tm_model_calculate(c);
}

bool tm_model_step_completed(TmInstance *c) {
    (void)c;
    return false;
}

/* Co-Simulation, exact: between bounces the motion is h(s) = h + v s - g s^2 / 2, v(s) = v - g s, so
 * the time to the next impact is the positive root s = (v + sqrt(v^2 + 2 g h)) / g (g > 0). The step
 * advances to each impact inside it, bounces there (same rule as the ME event), and advances the rest
 * of the way in closed form: no integration error, bounce times exact up to rounding. */
TmStatus tm_model_do_step(TmInstance *c, double t, double step) {
    ModelData *m = &c->m;
    double now = t;
    const double t_end = t + step;
    while (!m->resting) {
        double rest = t_end - now, s;
        if (m->h <= 0.0 && m->v < 0.0) s = 0.0;
        else if (m->g > 0.0) s = (m->v + sqrt(m->v * m->v + 2.0 * m->g * fmax(m->h, 0.0))) / m->g;
        else s = INFINITY;
        if (s > rest) {
            m->h += m->v * rest - 0.5 * m->g * rest * rest;
            m->v -= m->g * rest;
            break;
        }
        m->v -= m->g * s;
        now += s;
        c->time = now;
        bounce(c);
    }
    c->time = t_end;
    c->last_successful_time = t_end;
    tm_model_calculate(c);
    return TM_OK;
}
