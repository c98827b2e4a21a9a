/* autonomy._refresh: the metric refresh of autonomy.belief.RunningMetrics in one pass,
and the IG planner's float32 screen.

numpy needs about 14 passes over a changed box to refresh its entropy and squared
errors (two logarithms, their products, the casts, four sums); on a team fusing whole
maps that is most of a round. This does it in one pass, reading the old cells and
writing the new ones, with glibc's vector logarithms (libmvec: what -ffast-math lets
GCC call for logf and log1pf in a vectorised loop). Built on Linux x86-64 only (see
setup.py): elsewhere C's scalar logarithms are slower than numpy's own SIMD ones,
and the numpy path runs.

The arithmetic is the numpy path's (m = min(p, 1 - p) in double, rounded to float;
m ln m + (1 - m) ln(1 - m) in float; sums in double); only the logarithms' last bit
and the order of the sums differ, which moves a map's entropy by about 1e-9
relative. Nothing any decision reads comes from here. Where a run is recorded, the
same pass writes each cell's recorded byte (missions.belief_steps), exactly as numpy
does: the recording then reads those bytes instead of the belief.

ig_screen is autonomy.screening.negative_gain in one pass (numpy: fourteen, and a
call each on a few thousand cells): its float32 gains are within the screen's bound
of the float64 ones as numpy's are (the bound holds for any logarithm within a few
ulps; fused multiply-adds only round less), and the screen proves every decision it
takes from them, so decisions stay the float64 gains' to the bit.
*/
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_buffers.h"
#include <math.h>
#include <stdint.h>
#include <string.h>

typedef struct {
    double h_old, h_new, sq_old, sq_new;
} Sums;

/* A block of the row: WIDTH cells, or a multiple. Every cell goes through the same
   vector logarithms (no scalar remainder, whose last bit would differ): a stored
   entropy is then a function of its belief alone, wherever its box starts or ends. */
#define WIDTH 16

static inline __attribute__((always_inline)) float neg_entropy(double p) {
    double q = 1.0 - p;
    float m = (float)(p < q ? p : q);
    float h = m * logf(m) + (1.0f - m) * log1pf(-m);
    return m > 0.0f ? h : 0.0f; /* the limit at p = 0 or 1 */
}

/* One row of a box: cells [0, n) of the belief, its stored (negated) entropies, when
   truth is not NULL its stored squared errors, and when q is not NULL its recorded
   bytes. */
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
static void refresh_row(const double *restrict b, float *restrict cell, const double *restrict truth,
                        double *restrict sq, uint8_t *restrict q, Py_ssize_t n, Sums *s) {
    double h_old = 0.0, h_new = 0.0;
    Py_ssize_t blocks = n - n % WIDTH;
    for (Py_ssize_t i = 0; i < blocks; i++) {
        float h = neg_entropy(b[i]);
        h_old += (double)cell[i];
        cell[i] = h;
        h_new += (double)h;
    }
    if (blocks < n) { /* the rest, padded to a block */
        double pb[WIDTH];
        float pc[WIDTH];
        for (Py_ssize_t i = 0; i < WIDTH; i++) {
            pb[i] = blocks + i < n ? b[blocks + i] : 0.5;
        }
        for (Py_ssize_t i = 0; i < WIDTH; i++) {
            pc[i] = neg_entropy(pb[i]);
        }
        for (Py_ssize_t i = blocks; i < n; i++) {
            h_old += (double)cell[i];
            cell[i] = pc[i - blocks];
            h_new += (double)cell[i];
        }
    }
    s->h_old += h_old;
    s->h_new += h_new;
    if (q != NULL) {
        /* belief_steps.bin's byte, as numpy's unsafe cast of the product writes it
           (exact: 256 is a power of two; truncated through a 32-bit integer on
           x86-64). The row is in the first-level cache by now: the recording then
           reads a byte a cell, not the belief's eight, out of memory. */
        for (Py_ssize_t i = 0; i < n; i++) {
            q[i] = (uint8_t)(int32_t)(b[i] * 256.0);
        }
    }
    if (truth == NULL) {
        return;
    }
    double sq_old = 0.0, sq_new = 0.0;
    for (Py_ssize_t i = 0; i < n; i++) {
        double d = b[i] - truth[i];
        d *= d;
        sq_old += sq[i];
        sq[i] = d;
        sq_new += d;
    }
    s->sq_old += sq_old;
    s->sq_new += sq_new;
}

static PyObject *refresh(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer belief, cell, truth = {0}, sq = {0}, bytes = {0};
    PyObject *truth_obj, *sq_obj, *bytes_obj;
    Py_ssize_t cols, r0, r1, c0, c1;
    if (!PyArg_ParseTuple(args, "y*w*OOOnnnnn", &belief, &cell, &truth_obj, &sq_obj, &bytes_obj,
                          &cols, &r0, &r1, &c0, &c1)) {
        return NULL;
    }
    PyObject *result = NULL;
    int with_truth = truth_obj != Py_None;
    int with_bytes = bytes_obj != Py_None;
    if (with_bytes && PyObject_GetBuffer(bytes_obj, &bytes, PyBUF_WRITABLE) < 0) {
        goto done;
    }
    if (with_truth) {
        if (PyObject_GetBuffer(truth_obj, &truth, PyBUF_SIMPLE) < 0) {
            goto done;
        }
        if (PyObject_GetBuffer(sq_obj, &sq, PyBUF_WRITABLE) < 0) {
            goto done;
        }
    }
    if (!box_inside("refresh", cols, r0, r1, c0, c1)) {
        goto done;
    }
    Py_ssize_t cells = r1 * cols;
    if (!holds(&belief, "refresh", "the belief", cells, sizeof(double)) ||
        !holds(&cell, "refresh", "the entropies", cells, sizeof(float)) ||
        (with_truth && (!holds(&truth, "refresh", "the truth", cells, sizeof(double)) ||
                        !holds(&sq, "refresh", "the squared errors", cells, sizeof(double)))) ||
        (with_bytes && !holds(&bytes, "refresh", "the bytes", cells, 1))) {
        goto done;
    }
    Sums s = {0.0, 0.0, 0.0, 0.0};
    const double *b = belief.buf;
    float *h = cell.buf;
    const double *t = truth.buf;
    double *e = sq.buf;
    uint8_t *q = bytes.buf;
    Py_BEGIN_ALLOW_THREADS;
    for (Py_ssize_t r = r0; r < r1; r++) {
        Py_ssize_t at = r * cols + c0;
        refresh_row(b + at, h + at, with_truth ? t + at : NULL, with_truth ? e + at : NULL,
                    with_bytes ? q + at : NULL, c1 - c0, &s);
    }
    Py_END_ALLOW_THREADS;
    result = Py_BuildValue("dddd", s.h_old, s.h_new, s.sq_old, s.sq_new);
done:
    PyBuffer_Release(&belief);
    PyBuffer_Release(&cell);
    if (truth.obj != NULL) {
        PyBuffer_Release(&truth);
    }
    if (sq.obj != NULL) {
        PyBuffer_Release(&sq);
    }
    if (bytes.obj != NULL) {
        PyBuffer_Release(&bytes);
    }
    return result;
}

/* One row of negative_gain: x = p k + fp, y = (1 - p) k + fn (p and 1 - p rounded to
   float from double), x ln x + y ln y + h_fp + p dh, at most 0. */
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
static void screen_row(const double *restrict b, float *restrict out, Py_ssize_t n, float k,
                       float fp, float fn, float h_fp, float dh) {
    for (Py_ssize_t i = 0; i < n; i++) {
        float p = (float)b[i];
        float x = p * k + fp;
        float y = (float)(1.0 - b[i]) * k + fn;
        float g = x * logf(x) + y * logf(y) + h_fp + p * dh;
        out[i] = g < 0.0f ? g : 0.0f;
    }
}

static PyObject *ig_screen(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *b_obj;
    Py_buffer b = {0}, out;
    double k, fp, fn, h_fp, dh;
    if (!PyArg_ParseTuple(args, "Ow*ddddd", &b_obj, &out, &k, &fp, &fn, &h_fp, &dh)) {
        return NULL;
    }
    PyObject *result = NULL;
    if (PyObject_GetBuffer(b_obj, &b, PyBUF_STRIDES | PyBUF_FORMAT) < 0) {
        goto done;
    }
    if (b.ndim != 2 || b.itemsize != 8 || b.format == NULL || strcmp(b.format, "d") != 0 ||
        b.strides[1] != (Py_ssize_t)sizeof(double)) {
        PyErr_SetString(PyExc_ValueError,
                        "ig_screen: the belief must be a 2-D float64 array with contiguous rows");
        goto done;
    }
    Py_ssize_t rows = b.shape[0], cols = b.shape[1];
    if (!holds(&out, "ig_screen", "the gains", rows * cols, sizeof(float))) {
        goto done;
    }
    const char *base = b.buf;
    float *o = out.buf;
    Py_BEGIN_ALLOW_THREADS;
    for (Py_ssize_t r = 0; r < rows; r++) {
        screen_row((const double *)(base + r * b.strides[0]), o + r * cols, cols, (float)k,
                   (float)fp, (float)fn, (float)h_fp, (float)dh);
    }
    Py_END_ALLOW_THREADS;
    result = Py_None;
    Py_INCREF(result);
done:
    if (b.obj != NULL) {
        PyBuffer_Release(&b);
    }
    PyBuffer_Release(&out);
    return result;
}

static PyMethodDef methods[] = {
    {"refresh", refresh, METH_VARARGS,
     "refresh(belief, cell_h, truth, sq, bytes, cols, r0, r1, c0, c1) -> (h_old, h_new, "
     "sq_old, sq_new)\n\nRecompute the stored negated entropies (float32), squared errors "
     "(float64) and recorded bytes (uint8, (uint8)(256 p)) of rows r0:r1, columns c0:c1 of "
     "C-contiguous maps `cols` wide; the sums of the old and the new cells. `truth` and "
     "`sq` may be None (no squared errors), `bytes` None (no bytes)."},
    {"ig_screen", ig_screen, METH_VARARGS,
     "ig_screen(belief, out, k, fp, fn, h_fp, dh)\n\nautonomy.screening.negative_gain: into "
     "out (float32, C-contiguous, belief's shape) the float32 -IG of each cell of belief "
     "(2-D float64 with contiguous rows, values in (0, 1)), k = 1 - fp - fn, h_fp the "
     "entropy of fp, dh = H(fn) - H(fp)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_refresh", "The one-pass metric refresh (see autonomy.belief).", -1,
    methods,
};

PyMODINIT_FUNC PyInit__refresh(void) { return PyModule_Create(&module); }
