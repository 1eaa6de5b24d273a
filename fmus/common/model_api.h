/* model_api.h -- the interface between one model (model.c) and the FMI wrappers.
 *
 * A model is a table of Float64 variables (value reference = index in the table, vr 0 is the
 * independent variable "time") and three pure functions. The wrappers (fmi2.c, fmi3.c) and the
 * shared instance logic (instance.c) know nothing else about the model; quadform's build step
 * reads the same table (through qfModelInfo) to write modelDescription.xml, so the C table is
 * the single source of truth for names, units, causalities and start values.
 */
#ifndef QF_MODEL_API_H
#define QF_MODEL_API_H

#include <stddef.h>

#if defined(_WIN32)
#define QF_EXPORT __declspec(dllexport)
#else
#define QF_EXPORT __attribute__((visibility("default")))
#endif

typedef struct {
    const char *name;
    const char *causality;   /* "independent" | "parameter" | "input" | "output" | "local" */
    const char *variability; /* "fixed" | "tunable" | "continuous" */
    const char *unit;        /* a unit of <UnitDefinitions>, "" for none */
    double start;            /* start value of parameters and inputs (ignored otherwise) */
    int derivative_of;       /* vr of the state this variable is the derivative of, or -1 */
    const char *depends;     /* outputs: space-separated names of the inputs/states it depends
                                on ("" = none); NULL = depends on everything */
    const char *description;
} ModelVariable;

typedef struct {
    const char *model_name;  /* modelName and modelIdentifier */
    const char *token;       /* FMI 2 guid / FMI 3 instantiationToken */
    const char *description;
    const char *naming;      /* variableNamingConvention: "flat" or "structured" */
    unsigned nv;             /* number of variables */
    unsigned nx;             /* number of continuous states */
    const ModelVariable *vars;
    const unsigned *states;      /* vr of continuous state i */
    const unsigned *derivatives; /* vr of the derivative of state i */
    unsigned cs_step_vr;     /* vr of the parameter giving the internal RK4 step of Co-Simulation */
    /* Optional (zero in a table that leaves them out: every FMI 3 variable is one table entry).
     * FMI 3 arrays: FMI 3 value reference r names the fmi3_count[r] table entries from fmi3_first[r]
     * on (row-major); FMI 2 ignores these fields. Used by the FMUs of quadform fmu export. */
    unsigned n_fmi3;            /* number of FMI 3 variables */
    const unsigned *fmi3_first; /* table index of the first element of FMI 3 variable r */
    const unsigned *fmi3_count; /* its number of elements */
    /* Optional (NULL: not provided): the directional derivative of dx = f(t, x, v) in forward mode,
     * dx_dot = df/dx x_seed + df/dv v_seed (v_seed indexed by vr, nonzero for inputs only).
     * Given, the FMU provides fmi2/fmi3GetDirectionalDerivative for derivatives and state
     * outputs with respect to states and inputs. Returns NULL or a message, as model_derivatives. */
    const char *(*directional)(const double *v, double t, const double *x, const double *x_seed,
                               const double *v_seed, double *dx_dot);
} ModelInfo;

/* The model's table (also read by quadform.fmu.build through ctypes). */
QF_EXPORT const ModelInfo *qfModelInfo(void);

/* Initial values of the states from the parameters (v[states[i]] = ...). */
void model_initialize(double *v);

/* dx = f(t, x, v) with x the state vector and v all variables (parameters, inputs).
 * Returns NULL, or a message if the model cannot be evaluated (the call then fails). */
const char *model_derivatives(const double *v, double t, const double *x, double *dx);

/* Outputs and locals that are not states, from (t, x, dx) and v. */
void model_outputs(double *v, double t, const double *x, const double *dx);

#endif
