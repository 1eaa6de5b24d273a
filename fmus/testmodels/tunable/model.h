/* tunable -- der(x) = -k x + b with a tunable rate k, y = x + offset. */
#ifndef MODEL_H
#define MODEL_H

#define TM_MODEL_NAME "tunable"
#define TM_TOKEN "{5b0f3c1e-7a21-4d0e-9b61-0bba11000006}"
#define TM_NX 1
#define TM_NZ 0

enum { VR_TIME = 0, VR_X = 1, VR_DER_X = 2, VR_K = 3, VR_B = 4, VR_OFFSET = 5, VR_Y = 6 };

typedef struct {
    double x, der_x, k, b, offset, y;
} ModelData;

#endif
