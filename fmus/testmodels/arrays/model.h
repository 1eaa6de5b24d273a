/* arrays (FMI 3 only) -- the linear system dx = A x + B u, y = x, with array and matrix variables. */
#ifndef MODEL_H
#define MODEL_H

#define TM_MODEL_NAME "arrays"
#define TM_TOKEN "{5b0f3c1e-7a21-4d0e-9b61-0bba11000005}"
#define TM_NX 3
#define TM_NZ 0

enum { VR_TIME = 0, VR_X = 1, VR_DER_X = 2, VR_U = 3, VR_A = 4, VR_B = 5, VR_Y = 6, VR_M = 7 };

typedef struct {
    double x[3], der_x[3], u[2]; /* arrays are stored row-major, as FMI 3 serializes them */
    double A[3][3], B[3][2];
    double y[3], M[2][2];
} ModelData;

#endif
