/* typesdemo -- one input and one output of every variable type, a String parameter, one state. */
#ifndef MODEL_H
#define MODEL_H

#define TM_MODEL_NAME "typesdemo"
#define TM_TOKEN "{5b0f3c1e-7a21-4d0e-9b61-0bba11000004}"
#define TM_NX 1
#define TM_NZ 0

/* 14..19 exist in FMI 3 only (Float32, UInt8, Int64 are not FMI 2 types) */
enum {
    VR_TIME = 0, VR_REAL_IN, VR_REAL_DISCRETE_IN, VR_INT_IN, VR_BOOL_IN, VR_ENUM_IN, VR_REAL_OUT, VR_INT_OUT,
    VR_BOOL_OUT, VR_ENUM_OUT, VR_X, VR_DER_X, VR_LABEL, VR_LABEL_OUT, VR_F32_IN, VR_U8_IN, VR_I64_IN, VR_F32_OUT,
    VR_U8_OUT, VR_I64_OUT
};

typedef struct {
    double real_in, real_discrete_in, real_out, x, der_x;
    int32_t int_in, int_out;
    bool bool_in, bool_out;
    int64_t enum_in, enum_out; /* Mode: Off = 1, Slow = 2, Fast = 3 */
    char label[TM_STR_LEN], label_out[TM_STR_LEN];
    float f32_in, f32_out;
    uint8_t u8_in, u8_out;
    int64_t i64_in, i64_out;
} ModelData;

#endif
