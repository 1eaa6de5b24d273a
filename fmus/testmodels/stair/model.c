/* stair: counter = 1 at the start, += 1 at each time event t = 1, 2, 3, ... (the next one is
 * announced through nextEventTime). ME: steps counts fmi*CompletedIntegratorStep calls; if
 * event_every > 0, every event_every-th call returns enterEventMode = true and the event that
 * follows adds one to step_events. */
#include <math.h>

#include "tm.h"

const TmVar TM_VARS[] = {
    TM_VAR(VR_COUNTER, TM_I32, counter, 1, TM_SET_FIXED),
    TM_VAR(VR_STEPS, TM_I32, steps, 1, TM_SET_FIXED),
    TM_VAR(VR_EVENT_EVERY, TM_I32, event_every, 1, TM_SET_FIXED),
    TM_VAR(VR_STEP_EVENTS, TM_I32, step_events, 1, TM_SET_FIXED),
};
const size_t TM_NVARS = sizeof TM_VARS / sizeof TM_VARS[0];

void tm_model_reset(TmInstance *c) {
    c->m.counter = 1;
    c->m.steps = 0;
    c->m.event_every = 0;
    c->m.step_events = 0;
    c->m.ticks_set = false;
    c->m.step_event_pending = false;
}

void tm_model_calculate(TmInstance *c) { (void)c; }
void tm_model_get_x(TmInstance *c, double x[]) { (void)c; (void)x; }
void tm_model_set_x(TmInstance *c, const double x[]) { (void)c; (void)x; }
void tm_model_get_dx(TmInstance *c, double dx[]) { (void)c; (void)dx; }
void tm_model_get_z(TmInstance *c, double z[]) { (void)c; (void)z; }

void tm_model_event_update(TmInstance *c) {
    ModelData *m = &c->m;
    if (!m->ticks_set) { /* the first call (start of the simulation): ticks at the integers after it */
        m->next_tick = floor(c->time) + 1.0;
        m->ticks_set = true;
    }
    while (c->time >= m->next_tick - 1e-12 * fmax(1.0, m->next_tick)) {
        m->counter += 1;
        m->next_tick += 1.0;
        tm_log(c, TM_OK, "logEvents", "t = %.17g: counter = %d", c->time, (int)m->counter);
    }
    if (m->step_event_pending) {
        m->step_events += 1;
        m->step_event_pending = false;
    }
    c->next_event_defined = true;
    c->next_event_time = m->next_tick;
}

bool tm_model_step_completed(TmInstance *c) {
    ModelData *m = &c->m;
    m->steps += 1;
    if (m->event_every > 0 && m->steps % m->event_every == 0) m->step_event_pending = true;
    return m->step_event_pending;
}

