/* model.c -- the point-mass test model (see model.h) and its variable table. */
#include "model.h"

#define TOKEN "{0b7d3c52-6e1f-4a8a-b2c4-9d5e6f708192}"

#define PAR(name, unit, start, desc) {name, "parameter", "fixed", unit, start, -1, NULL, desc}
#define IN(name, unit, desc) {name, "input", "continuous", unit, 0.0, -1, NULL, desc}
#define STATE(name, unit, desc) {name, "output", "continuous", unit, 0.0, -1, name, desc}
#define ACC(name, desc) {name, "output", "continuous", "m/s2", 0.0, -1, \
                         "thrust_in f_ext[1] f_ext[2] f_ext[3] body.v_0[1] body.v_0[2] body.v_0[3]", desc}
#define DER(name, unit, of) {"der(" name ")", "local", "continuous", unit, 0.0, of, NULL, NULL}

static const ModelVariable VARS[POINTMASS_NV] = {
    {"time", "independent", "continuous", "s", 0.0, -1, NULL, NULL},
    PAR("body.m", "kg", 1.5, "mass of the body"),
    PAR("body.c_d", "N.s/m", 0.2, "linear drag coefficient"),
    PAR("world.g", "m/s2", 9.81, "gravity"),
    PAR("body.r_start[1]", "m", 0.0, "initial position"),
    PAR("body.r_start[2]", "m", 0.0, "initial position"),
    PAR("body.r_start[3]", "m", 0.0, "initial position"),
    PAR("body.v_start[1]", "m/s", 0.0, "initial velocity"),
    PAR("body.v_start[2]", "m/s", 0.0, "initial velocity"),
    PAR("body.v_start[3]", "m/s", 0.0, "initial velocity"),
    PAR("fail_at_time", "s", 1e300, "testing aid: after this time the model fails to evaluate"),
    PAR("solver.fixedStep", "s", 1e-3, "Co-Simulation: largest internal RK4 step"),
    IN("thrust_in", "N", "vertical thrust"),
    IN("f_ext[1]", "N", "external force"),
    IN("f_ext[2]", "N", "external force"),
    IN("f_ext[3]", "N", "external force"),
    STATE("body.r_0[1]", "m", "position of the body"),
    STATE("body.r_0[2]", "m", "position of the body"),
    STATE("body.r_0[3]", "m", "position of the body"),
    STATE("body.v_0[1]", "m/s", "velocity of the body"),
    STATE("body.v_0[2]", "m/s", "velocity of the body"),
    STATE("body.v_0[3]", "m/s", "velocity of the body"),
    ACC("body.a_0[1]", "acceleration of the body"),
    ACC("body.a_0[2]", "acceleration of the body"),
    ACC("body.a_0[3]", "acceleration of the body"),
    DER("body.r_0[1]", "m/s", PM_R + 0),
    DER("body.r_0[2]", "m/s", PM_R + 1),
    DER("body.r_0[3]", "m/s", PM_R + 2),
    DER("body.v_0[1]", "m/s2", PM_V + 0),
    DER("body.v_0[2]", "m/s2", PM_V + 1),
    DER("body.v_0[3]", "m/s2", PM_V + 2),
};

static const unsigned STATES[POINTMASS_NX] = {PM_R, PM_R + 1, PM_R + 2, PM_V, PM_V + 1, PM_V + 2};
static const unsigned DERIVATIVES[POINTMASS_NX] = {PM_DER, PM_DER + 1, PM_DER + 2, PM_DER + 3, PM_DER + 4, PM_DER + 5};

static const ModelInfo INFO = {
    "PointMassAirframe", TOKEN, "Point mass with linear drag (a third-party-style test FMU)",
    "structured", POINTMASS_NV, POINTMASS_NX, VARS, STATES, DERIVATIVES, PM_STEP};

const ModelInfo *qfModelInfo(void) { return &INFO; }

void model_initialize(double *v) {
    int i;
    for (i = 0; i < 3; i++) {
        v[PM_R + i] = v[PM_R_START + i];
        v[PM_V + i] = v[PM_V_START + i];
    }
}

const char *model_derivatives(const double *v, double t, const double *x, double *dx) {
    const double m = v[PM_M], cd = v[PM_CD];
    int i;
    if (t > v[PM_FAIL_AT]) return "fail_at_time exceeded: the model refuses to evaluate";
    for (i = 0; i < 3; i++) {
        dx[i] = x[3 + i];
        dx[3 + i] = (v[PM_FEXT + i] - cd * x[3 + i]) / m;
    }
    dx[5] += v[PM_THRUST] / m - v[PM_G];
    return NULL;
}

void model_outputs(double *v, double t, const double *x, const double *dx) {
    int i;
    (void)t; (void)x;
    for (i = 0; i < 3; i++) v[PM_A + i] = dx[3 + i];
}
