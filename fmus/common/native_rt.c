/* native_rt.c -- what a numba-compiled kernel, linked into an exported FMU (quadform fmu export),
 * needs from outside its own object code, answered without Python.
 *
 * A numba cfunc's LLVM IR declares CPython and numba-runtime functions for its error paths
 * (PyErr_SetString, numba_gil_ensure, numba_do_raise, NRT_MemInfo_call_dtor, ...) and two numba
 * helpers for array work (numba_attempt_nocopy_reshape, numba_xxgemv for np.dot). Here the error
 * paths *record* that the kernel raised (qf_rt_error() returns the message; the generated model.c
 * turns it into an FMI error status), the helpers are implemented in C, and everything is hidden
 * (visibility "hidden"): the library exports nothing but the FMI functions and binds these
 * references to itself, never to a Python that happens to have loaded it.
 *
 * numba_attempt_nocopy_reshape is numba's (_helperlib.c, from NumPy's _attempt_nocopy_reshape;
 * BSD-2-Clause, Copyright (c) 2012 Anaconda, Inc.). numba_xxgemv calls a BLAS ?gemv in numba;
 * here it is the reference BLAS loop for kind 'd' (other kinds record an error).
 */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define QF_RT __attribute__((visibility("hidden")))
#define QF_MAXDIMS 32
typedef intptr_t qf_intp;

static _Thread_local const char *qf_error; /* the first error recorded since qf_rt_clear() */
static _Thread_local char qf_message[256];

static void record(const char *what) {
    if (qf_error) return;
    strncpy(qf_message, what ? what : "an exception", sizeof qf_message - 1);
    qf_message[sizeof qf_message - 1] = '\0';
    qf_error = qf_message;
}

QF_RT void qf_rt_clear(void) { qf_error = NULL; }
QF_RT const char *qf_rt_error(void) { return qf_error; }

/* -- CPython and numba error paths: record, never touch an interpreter ------------------------ */
QF_RT void numba_gil_ensure(void *state) { (void)state; }
QF_RT void numba_gil_release(void *state) { (void)state; }
QF_RT void *PyUnicode_FromString(const char *s) { (void)s; return NULL; }
QF_RT void *PyBytes_FromStringAndSize(const char *s, int64_t n) { (void)s; (void)n; return NULL; }
QF_RT void *numba_unpickle(const char *data, int n, const char *hash) { (void)data; (void)n; (void)hash; return NULL; }
QF_RT void *numba_runtime_build_excinfo_struct(void *a, void *b) { (void)a; (void)b; return NULL; }
QF_RT void PyErr_SetString(void *type, const char *msg) { (void)type; record(msg); }
QF_RT void PyErr_SetNone(void *type) { (void)type; record("an exception"); }
QF_RT void PyErr_WriteUnraisable(void *obj) { (void)obj; record("an exception"); }
QF_RT void PyErr_Clear(void) {}
QF_RT void Py_DecRef(void *obj) { (void)obj; }
QF_RT void Py_IncRef(void *obj) { (void)obj; }
QF_RT void numba_do_raise(void *excinfo) { (void)excinfo; record("an exception"); }
/* the exception types the error paths name (CPython's PyObject * globals) */
QF_RT void *PyExc_RuntimeError, *PyExc_StopIteration, *PyExc_SystemError, *PyExc_ValueError, *PyExc_TypeError,
    *PyExc_IndexError, *PyExc_KeyError, *PyExc_ZeroDivisionError, *PyExc_OverflowError, *PyExc_MemoryError,
    *PyExc_AssertionError, *PyExc_NotImplementedError, *PyExc_LookupError, *PyExc_ArithmeticError;
QF_RT void Py_FatalError(const char *msg) { (void)msg; abort(); } /* declared noreturn */

/* -- numba runtime (NRT): the arrays a kernel allocates (np.empty, ...) ---------------------------- */
typedef struct {
    size_t refct;
    void (*dtor)(void *data, size_t size, void *info);
    void *dtor_info;
    void *data;
    size_t size;
    void *external_allocator;
} QfMemInfo; /* the layout of numba's NRT_MemInfo (the kernel's code reads data at its offset) */

/* One block: the MemInfo, then the data aligned to `align`; NRT_decref (in the kernel's own code)
 * frees it through NRT_MemInfo_call_dtor when the last reference goes. NULL: the kernel raises
 * MemoryError, which its error path records. */
QF_RT void *NRT_MemInfo_alloc_aligned(size_t size, unsigned align) {
    size_t a = align ? align : 1;
    QfMemInfo *m = (QfMemInfo *)malloc(sizeof(QfMemInfo) + size + a);
    uintptr_t p;
    if (!m) return NULL;
    p = (uintptr_t)(m + 1);
    p = (p + a - 1) / a * a;
    m->refct = 1;
    m->dtor = NULL;
    m->dtor_info = NULL;
    m->data = (void *)p;
    m->size = size;
    m->external_allocator = NULL;
    return m;
}
QF_RT void *NRT_MemInfo_alloc_safe_aligned(size_t size, unsigned align) { return NRT_MemInfo_alloc_aligned(size, align); }
QF_RT void *NRT_Allocate(size_t size) { return malloc(size); }

QF_RT void NRT_Free(void *p) { free(p); }
QF_RT void NRT_MemInfo_call_dtor(void *mi) {
    QfMemInfo *m = (QfMemInfo *)mi;
    if (m && m->dtor) m->dtor(m->data, m->size, m->dtor_info);
    free(m);
}

/* -- numba helpers ---------------------------------------------------------------------------- */
QF_RT int numba_xxgemv(char kind, char trans, int64_t m, int64_t n, void *alpha, void *a, int64_t lda,
                       void *x, void *beta, void *y) {
    /* y = alpha op(A) x + beta y with A column-major m x n (numba passes C arrays transposed) */
    const double al = *(const double *)alpha, be = *(const double *)beta;
    const double *A = (const double *)a, *X = (const double *)x;
    double *Y = (double *)y;
    const int no_trans = trans == 'n' || trans == 'N';
    int64_t i, j, ny = no_trans ? m : n;
    if (kind != 'd') {
        record("numba_xxgemv: only float64 matrix-vector products are available in an exported FMU");
        return -1;
    }
    for (i = 0; i < ny; i++) Y[i] = be == 0.0 ? 0.0 : be * Y[i];
    if (no_trans) {
        for (j = 0; j < n; j++) {
            const double t = al * X[j];
            for (i = 0; i < m; i++) Y[i] += t * A[i + j * lda];
        }
    } else {
        for (j = 0; j < n; j++) {
            double t = 0.0;
            for (i = 0; i < m; i++) t += A[i + j * lda] * X[i];
            Y[j] += al * t;
        }
    }
    return 0;
}

static int
nocopy_empty_reshape(qf_intp nd, const qf_intp *dims, const qf_intp *strides,
                     qf_intp newnd, const qf_intp *newdims,
                     qf_intp *newstrides, qf_intp itemsize,
                     int is_f_order)
{
    int i;
    (void)nd; (void)dims; (void)strides; (void)newdims; (void)is_f_order;
    /* Just make the strides vaguely reasonable
     * (they can have any value in theory).
     */
    for (i = 0; i < newnd; i++)
        newstrides[i] = itemsize;
    return 1;  /* reshape successful */
}

/*
 * Straight from Numpy's _attempt_nocopy_reshape()
 * (np/core/src/multiarray/shape.c).
 * Attempt to reshape an array without copying data
 *
 * This function should correctly handle all reshapes, including
 * axes of length 1. Zero strides should work but are untested.
 *
 * If a copy is needed, returns 0
 * If no copy is needed, returns 1 and fills `qf_intp *newstrides`
 *     with appropriate strides
 */

QF_RT int
numba_attempt_nocopy_reshape(qf_intp nd, const qf_intp *dims, const qf_intp *strides,
                             qf_intp newnd, const qf_intp *newdims,
                             qf_intp *newstrides, qf_intp itemsize,
                             int is_f_order)
{
    int oldnd;
    qf_intp olddims[QF_MAXDIMS];
    qf_intp oldstrides[QF_MAXDIMS];
    qf_intp np, op, last_stride;
    int oi, oj, ok, ni, nj, nk;

    oldnd = 0;
    /*
     * Remove axes with dimension 1 from the old array. They have no effect
     * but would need special cases since their strides do not matter.
     */
    for (oi = 0; oi < nd; oi++) {
        if (dims[oi]!= 1) {
            olddims[oldnd] = dims[oi];
            oldstrides[oldnd] = strides[oi];
            oldnd++;
        }
    }

    np = 1;
    for (ni = 0; ni < newnd; ni++) {
        np *= newdims[ni];
    }
    op = 1;
    for (oi = 0; oi < oldnd; oi++) {
        op *= olddims[oi];
    }
    if (np != op) {
        /* different total sizes; no hope */
        return 0;
    }

    if (np == 0) {
        /* the Numpy code does not handle 0-sized arrays */
        return nocopy_empty_reshape(nd, dims, strides,
                                    newnd, newdims, newstrides,
                                    itemsize, is_f_order);
    }

    /* oi to oj and ni to nj give the axis ranges currently worked with */
    oi = 0;
    oj = 1;
    ni = 0;
    nj = 1;
    while (ni < newnd && oi < oldnd) {
        np = newdims[ni];
        op = olddims[oi];

        while (np != op) {
            if (np < op) {
                /* Misses trailing 1s, these are handled later */
                np *= newdims[nj++];
            } else {
                op *= olddims[oj++];
            }
        }

        /* Check whether the original axes can be combined */
        for (ok = oi; ok < oj - 1; ok++) {
            if (is_f_order) {
                if (oldstrides[ok+1] != olddims[ok]*oldstrides[ok]) {
                     /* not contiguous enough */
                    return 0;
                }
            }
            else {
                /* C order */
                if (oldstrides[ok] != olddims[ok+1]*oldstrides[ok+1]) {
                    /* not contiguous enough */
                    return 0;
                }
            }
        }

        /* Calculate new strides for all axes currently worked with */
        if (is_f_order) {
            newstrides[ni] = oldstrides[oi];
            for (nk = ni + 1; nk < nj; nk++) {
                newstrides[nk] = newstrides[nk - 1]*newdims[nk - 1];
            }
        }
        else {
            /* C order */
            newstrides[nj - 1] = oldstrides[oj - 1];
            for (nk = nj - 1; nk > ni; nk--) {
                newstrides[nk - 1] = newstrides[nk]*newdims[nk];
            }
        }
        ni = nj++;
        oi = oj++;
    }

    /*
     * Set strides corresponding to trailing 1s of the new shape.
     */
    if (ni >= 1) {
        last_stride = newstrides[ni - 1];
    }
    else {
        last_stride = itemsize;
    }
    if (is_f_order) {
        last_stride *= newdims[ni - 1];
    }
    for (nk = ni; nk < newnd; nk++) {
        newstrides[nk] = last_stride;
    }

    return 1;
}
