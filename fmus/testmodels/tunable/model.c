/* tunable: der(x) = -k x + b, y = x + offset. k is tunable: it may be set between Co-Simulation
 * steps and in Model Exchange event mode (and before/in initialization); b and offset are fixed. */
#include "tm.h"

const TmVar TM_VARS[] = {
    TM_VAR(VR_X, TM_F64, x, 1, TM_SET_FIXED),       TM_VAR(VR_DER_X, TM_F64, der_x, 1, TM_READ_ONLY),
    TM_VAR(VR_K, TM_F64, k, 1, TM_SET_TUNABLE),     TM_VAR(VR_B, TM_F64, b, 1, TM_SET_FIXED),
    TM_VAR(VR_OFFSET, TM_F64, offset, 1, TM_SET_FIXED), TM_VAR(VR_Y, TM_F64, y, 1, TM_READ_ONLY),
};
const size_t TM_NVARS = sizeof TM_VARS / sizeof TM_VARS[0];

void tm_model_reset(TmInstance *c) {
    c->m.x = 1.0;
    c->m.k = 1.0;
    tm_model_calculate(c);
}

void tm_model_calculate(TmInstance *c) {
    ModelData *m = &c->m;
    m->der_x = -m->k * m->x + m->b;
    m->y = m->x + m->offset;
}

void tm_model_get_x(TmInstance *c, double x[]) { x[0] = c->m.x; }
void tm_model_set_x(TmInstance *c, const double x[]) { c->m.x = x[0]; }
void tm_model_get_dx(TmInstance *c, double dx[]) { dx[0] = c->m.der_x; }
void tm_model_get_z(TmInstance *c, double z[]) { (void)c; (void)z; }
void tm_model_event_update(TmInstance *c) { tm_model_calculate(c); }

bool tm_model_step_completed(TmInstance *c) {
    (void)c;
    return false;
}
