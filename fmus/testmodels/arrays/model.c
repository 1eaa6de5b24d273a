/* arrays: der(x) = A x + B u (x[3], u[2], A[3][3], B[3][2]), y = x, M = [[x1, x2], [x3, u1]]. */
#include <string.h>

#include "tm.h"

const TmVar TM_VARS[] = {
    TM_VAR(VR_X, TM_F64, x, 3, TM_SET_FIXED),     TM_VAR(VR_DER_X, TM_F64, der_x, 3, TM_READ_ONLY),
    TM_VAR(VR_U, TM_F64, u, 2, TM_SET_INPUT),     TM_VAR(VR_A, TM_F64, A, 9, TM_SET_FIXED),
    TM_VAR(VR_B, TM_F64, B, 6, TM_SET_FIXED),     TM_VAR(VR_Y, TM_F64, y, 3, TM_READ_ONLY),
    TM_VAR(VR_M, TM_F64, M, 4, TM_READ_ONLY),
};
const size_t TM_NVARS = sizeof TM_VARS / sizeof TM_VARS[0];

void tm_model_reset(TmInstance *c) {
    static const double A[3][3] = {{-1.0, 1.0, 0.0}, {0.0, -2.0, 1.0}, {0.0, 0.0, -3.0}};
    static const double B[3][2] = {{1.0, 0.0}, {0.0, 1.0}, {1.0, -1.0}};
    ModelData *m = &c->m;
    m->x[0] = 1.0;
    memcpy(m->A, A, sizeof A);
    memcpy(m->B, B, sizeof B);
    tm_model_calculate(c);
}

void tm_model_calculate(TmInstance *c) {
    ModelData *m = &c->m;
    int i, j;
    for (i = 0; i < 3; i++) {
        double s = 0.0;
        for (j = 0; j < 3; j++) s += m->A[i][j] * m->x[j];
        for (j = 0; j < 2; j++) s += m->B[i][j] * m->u[j];
        m->der_x[i] = s;
        m->y[i] = m->x[i];
    }
    m->M[0][0] = m->x[0];
    m->M[0][1] = m->x[1];
    m->M[1][0] = m->x[2];
    m->M[1][1] = m->u[0];
}

void tm_model_get_x(TmInstance *c, double x[]) { memcpy(x, c->m.x, sizeof c->m.x); }
void tm_model_set_x(TmInstance *c, const double x[]) { memcpy(c->m.x, x, sizeof c->m.x); }
void tm_model_get_dx(TmInstance *c, double dx[]) { memcpy(dx, c->m.der_x, sizeof c->m.der_x); }
void tm_model_get_z(TmInstance *c, double z[]) { (void)c; (void)z; }
void tm_model_event_update(TmInstance *c) { tm_model_calculate(c); }

bool tm_model_step_completed(TmInstance *c) {
    (void)c;
    return false;
}
