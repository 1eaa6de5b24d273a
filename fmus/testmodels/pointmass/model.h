/* model.h -- "PointMassAirframe": a small third-party-style test model, exported the way a
 * Modelica tool would name things (structured names body.r_0[1], der(body.v_0[3]), thrust_in).
 *
 *   m r'' = thrust_in e_z + f_ext - c_d r' - m g e_z         (a point mass with linear drag)
 *
 * It exists to show that a port map makes a foreign FMU fit a quadform diagram, and to test
 * failure handling: after the parameter fail_at_time the model refuses to evaluate, so
 * GetDerivatives / DoStep return an error.
 */
#ifndef POINTMASS_MODEL_H
#define POINTMASS_MODEL_H

#include "model_api.h"

enum {
    PM_TIME = 0,
    PM_M, PM_CD, PM_G,
    PM_R_START,                /* body.r_start[1..3] */
    PM_V_START = PM_R_START + 3, /* body.v_start[1..3] */
    PM_FAIL_AT = PM_V_START + 3,
    PM_STEP,
    PM_THRUST,
    PM_FEXT,                   /* f_ext[1..3] */
    PM_R = PM_FEXT + 3,        /* body.r_0[1..3] */
    PM_V = PM_R + 3,           /* body.v_0[1..3] */
    PM_A = PM_V + 3,           /* body.a_0[1..3] (direct feedthrough from the inputs) */
    PM_DER = PM_A + 3,         /* der(body.r_0[1]) ... der(body.v_0[3]) */
    POINTMASS_NV = PM_DER + 6
};

#define POINTMASS_NX 6

#endif
