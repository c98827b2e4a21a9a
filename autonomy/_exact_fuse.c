/* autonomy._exact's whole-map fusion with one news value (the module is _exact.c; its
   header comment is there): autonomy.fusion's linear averaging rules, numpy's
   operations in numpy's order, then fuse()'s clip, in one pass over the map. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_buffers.h"
#include "_exact.h"

/* The rule codes of autonomy.fusion's _SCALAR_RULES. */
enum { WEIGHTED = 0, CONSENSUS = 1, CONFIDENCE_WEIGHTED = 2 };

/* weighted: b *= x (α); b += y ((1 − α) n). consensus: step = x (n) − b; step *= y (ε);
   b += step. confidence-weighted: b *= x (w_l); b += y (w_s n); b /= z (w_l + w_s).
   Each then clipped to [lo, hi]. */
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
static void fuse_cells(double *restrict b, Py_ssize_t n, int rule, double x, double y,
                       double z, double lo, double hi) {
    switch (rule) {
    case WEIGHTED:
        for (Py_ssize_t i = 0; i < n; i++) {
            b[i] = clip(b[i] * x + y, lo, hi);
        }
        break;
    case CONSENSUS:
        for (Py_ssize_t i = 0; i < n; i++) {
            double step = x - b[i];
            step *= y;
            b[i] = clip(b[i] + step, lo, hi);
        }
        break;
    default:
        for (Py_ssize_t i = 0; i < n; i++) {
            b[i] = clip((b[i] * x + y) / z, lo, hi);
        }
    }
}

PyObject *exact_fuse_scalar(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer b;
    int rule;
    double x, y, z, lo, hi;
    if (!PyArg_ParseTuple(args, "w*iddddd", &b, &rule, &x, &y, &z, &lo, &hi)) {
        return NULL;
    }
    PyObject *result = NULL;
    if (rule < WEIGHTED || rule > CONFIDENCE_WEIGHTED) {
        PyErr_Format(PyExc_ValueError, "fuse_scalar: no rule %d (0, 1 or 2)", rule);
        goto done;
    }
    if (b.len % (Py_ssize_t)sizeof(double) != 0) {
        PyErr_Format(PyExc_ValueError, "fuse_scalar: the map holds %zd bytes, not doubles",
                     b.len);
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS;
    fuse_cells(b.buf, b.len / (Py_ssize_t)sizeof(double), rule, x, y, z, lo, hi);
    Py_END_ALLOW_THREADS;
    result = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&b);
    return result;
}
