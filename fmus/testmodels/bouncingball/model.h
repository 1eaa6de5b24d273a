/* bouncingball -- a ball dropped from h = 1 m that bounces with restitution e until it rests. */
#ifndef MODEL_H
#define MODEL_H

#define TM_MODEL_NAME "bouncingball"
#define TM_TOKEN "{5b0f3c1e-7a21-4d0e-9b61-0bba11000001}"
#define TM_NX 2
#define TM_NZ 1
#define TM_OWN_DO_STEP /* CS integrates the piecewise-quadratic motion in closed form */

enum { VR_TIME = 0, VR_H = 1, VR_DER_H = 2, VR_V = 3, VR_DER_V = 4, VR_G = 5, VR_E = 6, VR_V_MIN = 7 };

typedef struct {
    double h, der_h, v, der_v; /* states and derivatives */
    double g, e, v_min;        /* parameters */
    bool resting;              /* |v| fell below v_min at a bounce: no more motion, no more events */
} ModelData;

#endif
