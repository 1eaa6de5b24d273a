/* model.c -- the quadrotor (1)-(3) (see model.h) and its variable table. The arithmetic follows
 * quadform_blocks.plant.QuadrotorPlant operation by operation, so that the Model Exchange FMU
 * integrated by the engine reproduces the native block to rounding. */
#include <math.h>

#include "model.h"

#define TOKEN "{5f1c2b8e-3a47-4d0e-9c61-7a3e0f0d0001}"

#define PAR(name, unit, start, desc) {name, "parameter", "fixed", unit, start, -1, NULL, desc}
#define IN(name, unit, desc) {name, "input", "continuous", unit, 0.0, -1, NULL, desc}
#define STATE(name, unit, desc) {name, "output", "continuous", unit, 0.0, -1, name, desc}
#define DER(name, unit, of) {"der(" name ")", "local", "continuous", unit, 0.0, of, NULL, "time derivative of " name}

static const ModelVariable VARS[QUADROTOR_NV] = {
    {"time", "independent", "continuous", "s", 0.0, -1, NULL, "simulation time"},
    PAR("m", "kg", 4.34, "total mass (1)"),
    PAR("Jx", "kg.m2", 0.082, "inertia about the body x axis (2)"),
    PAR("Jy", "kg.m2", 0.0845, "inertia about the body y axis (2)"),
    PAR("Jz", "kg.m2", 0.1377, "inertia about the body z axis (2)"),
    PAR("g", "m/s2", 9.8, "gravitational acceleration (1)"),
    PAR("F_min", "N", 20.0, "lower thrust bound F_m of (3)"),
    PAR("F_max", "N", 100.0, "upper thrust bound F_M of (3)"),
    PAR("x0", "m", 0.0, "initial position x"),
    PAR("y0", "m", 0.0, "initial position y"),
    PAR("z0", "m", 0.0, "initial position z"),
    PAR("vx0", "m/s", 0.0, "initial velocity x"),
    PAR("vy0", "m/s", 0.0, "initial velocity y"),
    PAR("vz0", "m/s", 0.0, "initial velocity z"),
    PAR("phi0", "rad", 0.0, "initial roll angle"),
    PAR("theta0", "rad", 0.0, "initial pitch angle"),
    PAR("psi0", "rad", 0.0, "initial yaw angle"),
    PAR("dphi0", "rad/s", 0.0, "initial roll rate"),
    PAR("dtheta0", "rad/s", 0.0, "initial pitch rate"),
    PAR("dpsi0", "rad/s", 0.0, "initial yaw rate"),
    PAR("cs_step", "s", 1e-3, "Co-Simulation: largest internal RK4 step (sub-steps cover each communication step)"),
    IN("F", "N", "commanded total thrust F, saturated by (3)"),
    IN("tau_1", "N.m", "control torque tau, roll"),
    IN("tau_2", "N.m", "control torque tau, pitch"),
    IN("tau_3", "N.m", "control torque tau, yaw"),
    IN("d_1", "N", "force disturbance d, x"),
    IN("d_2", "N", "force disturbance d, y"),
    IN("d_3", "N", "force disturbance d, z"),
    IN("tau_d_1", "N.m", "torque disturbance tau_d, roll"),
    IN("tau_d_2", "N.m", "torque disturbance tau_d, pitch"),
    IN("tau_d_3", "N.m", "torque disturbance tau_d, yaw"),
    STATE("x", "m", "position x of the centre of mass"),
    STATE("y", "m", "position y of the centre of mass"),
    STATE("z", "m", "position z of the centre of mass"),
    STATE("vx", "m/s", "velocity x"),
    STATE("vy", "m/s", "velocity y"),
    STATE("vz", "m/s", "velocity z"),
    STATE("phi", "rad", "roll angle"),
    STATE("theta", "rad", "pitch angle"),
    STATE("psi", "rad", "yaw angle"),
    STATE("dphi", "rad/s", "roll rate"),
    STATE("dtheta", "rad/s", "pitch rate"),
    STATE("dpsi", "rad/s", "yaw rate"),
    DER("x", "m/s", VR_STATE + 0),
    DER("y", "m/s", VR_STATE + 1),
    DER("z", "m/s", VR_STATE + 2),
    DER("vx", "m/s2", VR_STATE + 3),
    DER("vy", "m/s2", VR_STATE + 4),
    DER("vz", "m/s2", VR_STATE + 5),
    DER("phi", "rad/s", VR_STATE + 6),
    DER("theta", "rad/s", VR_STATE + 7),
    DER("psi", "rad/s", VR_STATE + 8),
    DER("dphi", "rad/s2", VR_STATE + 9),
    DER("dtheta", "rad/s2", VR_STATE + 10),
    DER("dpsi", "rad/s2", VR_STATE + 11),
};

static const unsigned STATES[QUADROTOR_NX] = {
    VR_STATE + 0, VR_STATE + 1, VR_STATE + 2, VR_STATE + 3, VR_STATE + 4, VR_STATE + 5,
    VR_STATE + 6, VR_STATE + 7, VR_STATE + 8, VR_STATE + 9, VR_STATE + 10, VR_STATE + 11};
static const unsigned DERIVATIVES[QUADROTOR_NX] = {
    VR_DER + 0, VR_DER + 1, VR_DER + 2, VR_DER + 3, VR_DER + 4, VR_DER + 5,
    VR_DER + 6, VR_DER + 7, VR_DER + 8, VR_DER + 9, VR_DER + 10, VR_DER + 11};

static const char *quadrotor_directional(const double *v, double t, const double *x, const double *x_seed,
                                         const double *v_seed, double *dx_dot);

static const ModelInfo INFO = {
    "quadrotor", TOKEN,
    "Quadrotor airframe (1)-(2) with thrust saturation (3); input F is the commanded thrust",
    "flat", QUADROTOR_NV, QUADROTOR_NX, VARS, STATES, DERIVATIVES, VR_CS_STEP, 0, NULL, NULL, quadrotor_directional};

const ModelInfo *qfModelInfo(void) { return &INFO; }

double quadrotor_saturate(double F, double F_min, double F_max) {
    return F < F_min ? F_min : (F > F_max ? F_max : F);
}

void quadrotor_rhs(double m, const double J[3], double g, double u, const double tau[3], const double d[3],
                   const double tau_d[3], const double x[12], double dx[12]) {
    const double sph = sin(x[6]), cph = cos(x[6]);
    const double sth = sin(x[7]), cth = cos(x[7]);
    const double sps = sin(x[8]), cps = cos(x[8]);
    const double dphi = x[9], dth = x[10], dpsi = x[11];
    /* R(q) of (1): the body z axis */
    const double r0 = sps * sph + cps * sth * cph;
    const double r1 = sps * sth * cph - cps * sph;
    const double r2 = cth * cph;
    const double um = u / m;
    /* C(q') of (2), physical form */
    const double c0 = (J[1] - J[2]) * dth * dpsi;
    const double c1 = (J[2] - J[0]) * dphi * dpsi;
    const double c2 = (J[0] - J[1]) * dphi * dth;
    dx[0] = x[3];
    dx[1] = x[4];
    dx[2] = x[5];
    dx[3] = r0 * um + d[0] / m;
    dx[4] = r1 * um + d[1] / m;
    dx[5] = r2 * um + d[2] / m;
    dx[5] -= g;
    dx[6] = dphi;
    dx[7] = dth;
    dx[8] = dpsi;
    dx[9] = (c0 + tau[0] + tau_d[0]) / J[0];
    dx[10] = (c1 + tau[1] + tau_d[1]) / J[1];
    dx[11] = (c2 + tau[2] + tau_d[2]) / J[2];
}

void model_initialize(double *v) {
    int i;
    for (i = 0; i < 12; i++) v[VR_STATE + i] = v[VR_X0 + i];
}

const char *model_derivatives(const double *v, double t, const double *x, double *dx) {
    const double J[3] = {v[VR_JX], v[VR_JY], v[VR_JZ]};
    (void)t;
    quadrotor_rhs(v[VR_M], J, v[VR_G], quadrotor_saturate(v[VR_F], v[VR_F_MIN], v[VR_F_MAX]),
                  &v[VR_TAU], &v[VR_D], &v[VR_TAU_D], x, dx);
    return NULL;
}

void model_outputs(double *v, double t, const double *x, const double *dx) {
    /* the outputs are the states themselves */
    (void)v; (void)t; (void)x; (void)dx;
}

/* Forward-mode derivative of quadrotor_rhs, written out by hand (ModelInfo.directional):
 * dx_dot = df/dx x_seed + df/dv v_seed for the inputs F, tau, d, tau_d. The saturation (3) passes
 * the seed of F where F_min <= F <= F_max (its slope there; at a bound the slope from inside)
 * and blocks it outside. Checked against central differences in tests/analysis. */
static const char *quadrotor_directional(const double *v, double t, const double *x, const double *x_seed,
                                         const double *v_seed, double *dx_dot) {
    const double m = v[VR_M], J0 = v[VR_JX], J1 = v[VR_JY], J2 = v[VR_JZ];
    const double F = v[VR_F], u = quadrotor_saturate(F, v[VR_F_MIN], v[VR_F_MAX]);
    const double du = (F >= v[VR_F_MIN] && F <= v[VR_F_MAX]) ? v_seed[VR_F] : 0.0;
    const double sph = sin(x[6]), cph = cos(x[6]);
    const double sth = sin(x[7]), cth = cos(x[7]);
    const double sps = sin(x[8]), cps = cos(x[8]);
    const double dphi = x[9], dth = x[10], dpsi = x[11];
    const double a = x_seed[6], b = x_seed[7], c = x_seed[8]; /* seeds of phi, theta, psi */
    const double r0 = sps * sph + cps * sth * cph;
    const double r1 = sps * sth * cph - cps * sph;
    const double r2 = cth * cph;
    const double dr0 = cps * sph * c + sps * cph * a - sps * sth * cph * c + cps * cth * cph * b - cps * sth * sph * a;
    const double dr1 = cps * sth * cph * c + sps * cth * cph * b - sps * sth * sph * a + sps * sph * c - cps * cph * a;
    const double dr2 = -sth * cph * b - cth * sph * a;
    int i;
    (void)t;
    for (i = 0; i < 3; i++) {
        dx_dot[i] = x_seed[3 + i];
        dx_dot[6 + i] = x_seed[9 + i];
    }
    dx_dot[3] = (dr0 * u + r0 * du + v_seed[VR_D + 0]) / m;
    dx_dot[4] = (dr1 * u + r1 * du + v_seed[VR_D + 1]) / m;
    dx_dot[5] = (dr2 * u + r2 * du + v_seed[VR_D + 2]) / m;
    dx_dot[9] = ((J1 - J2) * (x_seed[10] * dpsi + dth * x_seed[11]) + v_seed[VR_TAU + 0] + v_seed[VR_TAU_D + 0]) / J0;
    dx_dot[10] = ((J2 - J0) * (x_seed[9] * dpsi + dphi * x_seed[11]) + v_seed[VR_TAU + 1] + v_seed[VR_TAU_D + 1]) / J1;
    dx_dot[11] = ((J0 - J1) * (x_seed[9] * dth + dphi * x_seed[10]) + v_seed[VR_TAU + 2] + v_seed[VR_TAU_D + 2]) / J2;
    return NULL;
}
