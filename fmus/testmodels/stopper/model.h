/* stopper -- x grows at rate 1 until t_stop, where the FMU asks to stop (CS: inside doStep; ME: a
 * time event at t_stop that sets terminateSimulation). */
#ifndef MODEL_H
#define MODEL_H

#define TM_MODEL_NAME "stopper"
#define TM_TOKEN "{5b0f3c1e-7a21-4d0e-9b61-0bba11000003}"
#define TM_NX 1
#define TM_NZ 0
#define TM_OWN_DO_STEP

enum { VR_TIME = 0, VR_X = 1, VR_T_STOP = 2, VR_DER_X = 3 };

typedef struct {
    double x, t_stop, der_x;
} ModelData;

#endif
