/* model.h -- the quadrotor airframe of the paper, (1)-(3), written once in C.
 *
 *   (1)  m p''  = R(q) u(F) + d - m G,         R(q): body z axis in the inertial frame (ZYX)
 *   (2)  J q''  = C(q') + tau + tau_d,         C(q') = [(Jy-Jz) th' psi', (Jz-Jx) phi' psi',
 *                                                        (Jx-Jy) phi' th']   ("physical", ERRATA 6)
 *   (3)  u(F)   = min(max(F, F_min), F_max)
 *
 * State x = [p, p', q, q'] = [x y z vx vy vz phi theta psi dphi dtheta dpsi] (SI units).
 * The FMU input is the commanded thrust F; the saturation (3) is applied inside.
 */
#ifndef QUADROTOR_MODEL_H
#define QUADROTOR_MODEL_H

#include "model_api.h"

/* value references (= index into the variable table) */
enum {
    VR_TIME = 0,
    VR_M, VR_JX, VR_JY, VR_JZ, VR_G, VR_F_MIN, VR_F_MAX,
    VR_X0, /* x0 y0 z0 vx0 vy0 vz0 phi0 theta0 psi0 dphi0 dtheta0 dpsi0 */
    VR_CS_STEP = VR_X0 + 12,
    VR_F,
    VR_TAU,   /* tau_1..3 */
    VR_D = VR_TAU + 3,      /* d_1..3 */
    VR_TAU_D = VR_D + 3,    /* tau_d_1..3 */
    VR_STATE = VR_TAU_D + 3, /* x y z vx vy vz phi theta psi dphi dtheta dpsi (outputs) */
    VR_DER = VR_STATE + 12,  /* der(x) ... der(dpsi) */
    QUADROTOR_NV = VR_DER + 12
};

#define QUADROTOR_NX 12

/* u(F) of (3). */
double quadrotor_saturate(double F, double F_min, double F_max);

/* dx/dt of (1)-(2) for the already saturated thrust u; J = {Jx, Jy, Jz}; d, tau, tau_d of size 3. */
void quadrotor_rhs(double m, const double J[3], double g, double u, const double tau[3], const double d[3],
                   const double tau_d[3], const double x[12], double dx[12]);

#endif
