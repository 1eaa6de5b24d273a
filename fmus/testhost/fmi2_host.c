/* fmi2_host.c -- a minimal, independent FMI 2 importer used by the tests to cross-check fmpy.
 *
 *   fmi2_host LIBRARY GUID me|cs STEP NSTEPS NX OUT_VRS [VR=VALUE | VR~A:B:W ...]
 *
 * Loads LIBRARY with dlopen, instantiates it (Model Exchange or Co-Simulation), sets VR=VALUE
 * before initialisation (parameters and constant inputs), and drives inputs VR~A:B:W as
 * A + B sin(W t). Co-Simulation: at t_k = k STEP the inputs are set, the outputs printed, then
 * fmi2DoStep(t_k, STEP). Model Exchange: classic RK4 with step STEP over fmi2SetTime /
 * fmi2SetContinuousStates / fmi2GetDerivatives, the inputs evaluated at each stage time, the
 * same arithmetic as quadform's engine. Prints "t y..." (%.17g) at t_0 ... t_NSTEPS.
 * Exit status: 0 ok, 1 FMU call failed, 2 bad usage.
 */
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MAXV 64

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%s %d %s] ", name, (int)status, category);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fputc('\n', stderr);
}

static void *lib;
static void *sym(const char *name) {
    void *p = dlsym(lib, name);
    if (!p) {
        fprintf(stderr, "missing symbol %s\n", name);
        exit(2);
    }
    return p;
}

#define CHECK(call)                                                   \
    do {                                                              \
        fmi2Status s_ = (call);                                       \
        if (s_ > fmi2Warning) {                                       \
            fprintf(stderr, "%s failed with status %d\n", #call, s_); \
            exit(1);                                                  \
        }                                                             \
    } while (0)

static fmi2ValueReference wave_vr[MAXV];
static double wave_a[MAXV], wave_b[MAXV], wave_w[MAXV];
static int n_wave;
static fmi2SetRealTYPE *setReal;

static void set_inputs(fmi2Component c, double t) {
    double u[MAXV];
    int i;
    for (i = 0; i < n_wave; i++) u[i] = wave_a[i] + wave_b[i] * sin(wave_w[i] * t);
    if (n_wave) CHECK(setReal(c, wave_vr, (size_t)n_wave, u));
}

int main(int argc, char **argv) {
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference out_vr[MAXV], par_vr[MAXV];
    double par_val[MAXV], y[MAXV], x[MAXV], xs[MAXV], k[4][MAXV];
    int n_out = 0, n_par = 0, cs, i, j;
    long n, s;
    double h, t;
    size_t nx;
    char *tok, *list;
    fmi2Component c;

    if (argc < 8) {
        fprintf(stderr, "usage: %s LIBRARY GUID me|cs STEP NSTEPS NX OUT_VRS [VR=VALUE | VR~A:B:W ...]\n", argv[0]);
        return 2;
    }
    cs = strcmp(argv[3], "cs") == 0;
    h = atof(argv[4]);
    n = atol(argv[5]);
    nx = (size_t)atol(argv[6]);
    list = argv[7];
    for (tok = strtok(list, ","); tok && n_out < MAXV; tok = strtok(NULL, ",")) out_vr[n_out++] = (fmi2ValueReference)atol(tok);
    for (i = 8; i < argc; i++) {
        char *eq = strchr(argv[i], '='), *wv = strchr(argv[i], '~');
        if (eq && n_par < MAXV) {
            par_vr[n_par] = (fmi2ValueReference)atol(argv[i]);
            par_val[n_par++] = atof(eq + 1);
        } else if (wv && n_wave < MAXV) {
            wave_vr[n_wave] = (fmi2ValueReference)atol(argv[i]);
            if (sscanf(wv + 1, "%lf:%lf:%lf", &wave_a[n_wave], &wave_b[n_wave], &wave_w[n_wave]) != 3) return 2;
            n_wave++;
        } else {
            return 2;
        }
    }
    if (nx > MAXV) return 2;
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (!lib) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 2;
    }
    setReal = (fmi2SetRealTYPE *)sym("fmi2SetReal");
    {
        fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)sym("fmi2Instantiate");
        fmi2GetRealTYPE *getReal = (fmi2GetRealTYPE *)sym("fmi2GetReal");
        c = instantiate("host", cs ? fmi2CoSimulation : fmi2ModelExchange, argv[2], "", &cb, fmi2False, fmi2False);
        if (!c) {
            fprintf(stderr, "fmi2Instantiate failed\n");
            return 1;
        }
        CHECK(((fmi2SetupExperimentTYPE *)sym("fmi2SetupExperiment"))(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        if (n_par) CHECK(setReal(c, par_vr, (size_t)n_par, par_val));
        set_inputs(c, 0.0);
        CHECK(((fmi2EnterInitializationModeTYPE *)sym("fmi2EnterInitializationMode"))(c));
        CHECK(((fmi2ExitInitializationModeTYPE *)sym("fmi2ExitInitializationMode"))(c));
        if (cs) {
            fmi2DoStepTYPE *doStep = (fmi2DoStepTYPE *)sym("fmi2DoStep");
            for (s = 0; s <= n; s++) {
                t = (double)s * h;
                set_inputs(c, t);
                CHECK(getReal(c, out_vr, (size_t)n_out, y));
                printf("%.17g", t);
                for (j = 0; j < n_out; j++) printf(" %.17g", y[j]);
                printf("\n");
                if (s < n) CHECK(doStep(c, t, h, fmi2True));
            }
        } else {
            fmi2EventInfo ev;
            fmi2SetTimeTYPE *setTime = (fmi2SetTimeTYPE *)sym("fmi2SetTime");
            fmi2SetContinuousStatesTYPE *setX = (fmi2SetContinuousStatesTYPE *)sym("fmi2SetContinuousStates");
            fmi2GetDerivativesTYPE *getDx = (fmi2GetDerivativesTYPE *)sym("fmi2GetDerivatives");
            memset(&ev, 0, sizeof ev);
            do {
                CHECK(((fmi2NewDiscreteStatesTYPE *)sym("fmi2NewDiscreteStates"))(c, &ev));
            } while (ev.newDiscreteStatesNeeded);
            CHECK(((fmi2EnterContinuousTimeModeTYPE *)sym("fmi2EnterContinuousTimeMode"))(c));
            CHECK(((fmi2GetContinuousStatesTYPE *)sym("fmi2GetContinuousStates"))(c, x, nx));
            for (s = 0; s <= n; s++) {
                const double stage_t[4] = {0.0, 0.5, 0.5, 1.0};
                t = (double)s * h;
                CHECK(setTime(c, t));
                CHECK(setX(c, x, nx));
                set_inputs(c, t);
                CHECK(getReal(c, out_vr, (size_t)n_out, y));
                printf("%.17g", t);
                for (j = 0; j < n_out; j++) printf(" %.17g", y[j]);
                printf("\n");
                if (s == n) break;
                for (i = 0; i < 4; i++) {
                    const double ts = i == 0 ? t : t + stage_t[i] * h;
                    for (j = 0; j < (int)nx; j++)
                        xs[j] = i == 0 ? x[j] : k[i - 1][j] * (i == 3 ? h : 0.5 * h) + x[j];
                    CHECK(setTime(c, ts));
                    CHECK(setX(c, xs, nx));
                    set_inputs(c, ts);
                    CHECK(getDx(c, k[i], nx));
                }
                for (j = 0; j < (int)nx; j++) x[j] += (h / 6.0) * (k[0][j] + 2.0 * (k[1][j] + k[2][j]) + k[3][j]);
            }
        }
        ((fmi2TerminateTYPE *)sym("fmi2Terminate"))(c);
        ((fmi2FreeInstanceTYPE *)sym("fmi2FreeInstance"))(c);
    }
    dlclose(lib);
    return 0;
}
