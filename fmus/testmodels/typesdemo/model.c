/* typesdemo: real_out = real_in + real_discrete_in, int_out = 2 int_in, bool_out = !bool_in,
 * enum_out = enum_in, label_out = label, der(x) = real_in; FMI 3 also f32_out = 2 f32_in (in
 * float), u8_out = u8_in + 1 (mod 256), i64_out = i64_in - 1. No events. */
#include <string.h>

#include "tm.h"

const TmVar TM_VARS[] = {
    TM_VAR(VR_REAL_IN, TM_F64, real_in, 1, TM_SET_INPUT),
    TM_VAR(VR_REAL_DISCRETE_IN, TM_F64, real_discrete_in, 1, TM_SET_INPUT),
    TM_VAR(VR_INT_IN, TM_I32, int_in, 1, TM_SET_INPUT),
    TM_VAR(VR_BOOL_IN, TM_BOOL, bool_in, 1, TM_SET_INPUT),
    TM_VAR(VR_ENUM_IN, TM_ENUM, enum_in, 1, TM_SET_INPUT),
    TM_VAR(VR_REAL_OUT, TM_F64, real_out, 1, TM_READ_ONLY),
    TM_VAR(VR_INT_OUT, TM_I32, int_out, 1, TM_READ_ONLY),
    TM_VAR(VR_BOOL_OUT, TM_BOOL, bool_out, 1, TM_READ_ONLY),
    TM_VAR(VR_ENUM_OUT, TM_ENUM, enum_out, 1, TM_READ_ONLY),
    TM_VAR(VR_X, TM_F64, x, 1, TM_SET_FIXED),
    TM_VAR(VR_DER_X, TM_F64, der_x, 1, TM_READ_ONLY),
    TM_VAR(VR_LABEL, TM_STR, label, 1, TM_SET_FIXED),
    TM_VAR(VR_LABEL_OUT, TM_STR, label_out, 1, TM_READ_ONLY),
    TM_VAR(VR_F32_IN, TM_F32, f32_in, 1, TM_SET_INPUT),
    TM_VAR(VR_U8_IN, TM_U8, u8_in, 1, TM_SET_INPUT),
    TM_VAR(VR_I64_IN, TM_I64, i64_in, 1, TM_SET_INPUT),
    TM_VAR(VR_F32_OUT, TM_F32, f32_out, 1, TM_READ_ONLY),
    TM_VAR(VR_U8_OUT, TM_U8, u8_out, 1, TM_READ_ONLY),
    TM_VAR(VR_I64_OUT, TM_I64, i64_out, 1, TM_READ_ONLY),
};
const size_t TM_NVARS = sizeof TM_VARS / sizeof TM_VARS[0];

void tm_model_reset(TmInstance *c) {
    ModelData *m = &c->m;
    m->enum_in = 1;
    strcpy(m->label, "quadform");
    tm_model_calculate(c);
}

void tm_model_calculate(TmInstance *c) {
    ModelData *m = &c->m;
    m->real_out = m->real_in + m->real_discrete_in;
    m->int_out = 2 * m->int_in;
    m->bool_out = !m->bool_in;
    m->enum_out = m->enum_in;
    memcpy(m->label_out, m->label, TM_STR_LEN);
    m->der_x = m->real_in;
    m->f32_out = 2.0f * m->f32_in;
    m->u8_out = (uint8_t)(m->u8_in + 1u);
    m->i64_out = (int64_t)((uint64_t)m->i64_in - 1u); /* wraps like the unsigned arithmetic */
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
