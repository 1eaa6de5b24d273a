/* stopper: x' = 1 (exact in doStep: x += step). A doStep that would pass t_stop integrates to t_stop
 * and stops there: FMI 2 returns fmi2Discard with fmi2Terminated = true and fmi2LastSuccessfulTime =
 * t_stop; FMI 3 returns fmi3OK with terminateSimulation = true, lastSuccessfulTime = t_stop and
 * earlyReturn = true (when the importer allowed early return; see tm_fmi3.c). ME: x is a state with
 * der(x) = 1 and t_stop a time event whose event update sets terminateSimulation. */
#include <math.h>

#include "tm.h"

const TmVar TM_VARS[] = {
    TM_VAR(VR_X, TM_F64, x, 1, TM_SET_FIXED),
    TM_VAR(VR_T_STOP, TM_F64, t_stop, 1, TM_SET_FIXED),
    TM_VAR(VR_DER_X, TM_F64, der_x, 1, TM_READ_ONLY),
};
const size_t TM_NVARS = sizeof TM_VARS / sizeof TM_VARS[0];

void tm_model_reset(TmInstance *c) {
    c->m.x = 0.0;
    c->m.t_stop = 1.5;
    c->m.der_x = 1.0;
}

void tm_model_calculate(TmInstance *c) { c->m.der_x = 1.0; }
void tm_model_get_x(TmInstance *c, double x[]) { x[0] = c->m.x; }
void tm_model_set_x(TmInstance *c, const double x[]) { c->m.x = x[0]; }
void tm_model_get_dx(TmInstance *c, double dx[]) { dx[0] = c->m.der_x; }
void tm_model_get_z(TmInstance *c, double z[]) { (void)c; (void)z; }

void tm_model_event_update(TmInstance *c) { /* ME: the time event at t_stop ends the simulation */
    if (c->time >= c->m.t_stop - 1e-12 * fmax(1.0, fabs(c->m.t_stop))) {
        c->terminate = true;
        c->next_event_defined = false;
        tm_log(c, TM_OK, "logEvents", "t_stop = %g reached: terminateSimulation", c->m.t_stop);
    } else {
        c->next_event_defined = true;
        c->next_event_time = c->m.t_stop;
    }
}

bool tm_model_step_completed(TmInstance *c) {
    (void)c;
    return false;
}

TmStatus tm_model_do_step(TmInstance *c, double t, double h) {
    const double t_end = t + h, t_stop = c->m.t_stop;
    if (t_end > t_stop + 1e-12 * fmax(1.0, fabs(t_stop))) {
        c->m.x += t_stop - t;
        c->time = c->last_successful_time = t_stop;
        c->cs_terminated = c->terminate = true;
        tm_log(c, TM_OK, "logEvents", "stopping at t_stop = %g inside the step [%g, %g]", t_stop, t, t_end);
        return TM_OK;
    }
    c->m.x += h;
    c->time = c->last_successful_time = t_end;
    return TM_OK;
}
