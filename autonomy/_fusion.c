/* autonomy._fusion: Bayes fusion of a news belief over its box, in one pass.

A team's UAVs fuse tens of thousands of news boxes a mission (16 UAVs with BM: about
50 000); numpy takes nine passes and three temporaries a box (the two clips, the
rule, the output clip, the write into the map, the newly observed cells). This is the
same arithmetic in one pass, in IEEE double precision with the operations in numpy's
order: no -ffast-math and no fused multiply-adds (setup.py), so the fused beliefs,
and every decision after them, are the numpy path's to the bit.
*/
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>

/* np.maximum then np.minimum: NaN goes through, as numpy's. */
static inline double clip(double x, double lo, double hi) {
    double m = x < lo ? lo : x;
    return m > hi ? hi : m;
}

/* One row: `n` cells of the map (belief, observed) and of the news (belief, carried). */
static Py_ssize_t bayes_row(double *restrict b, uint8_t *restrict seen, const double *restrict news,
                            const uint8_t *restrict carried, Py_ssize_t n, double lo, double hi,
                            double map_lo, double map_hi) {
    Py_ssize_t newly = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        double x = clip(b[i], lo, hi);
        double y = clip(news[i], lo, hi);
        /* fusion._bayes: num = b n; den = 1 - b; den *= 1 - n; den += num; num / den */
        double num = x * y;
        double den = 1.0 - x;
        den *= 1.0 - y;
        den += num;
        double fused = clip(num / den, lo, hi);
        b[i] = clip(fused, map_lo, map_hi);
        newly += carried[i] & (seen[i] ^ 1);
        seen[i] |= carried[i];
    }
    return newly;
}

static int check(Py_buffer *buf, const char *name, Py_ssize_t cells, Py_ssize_t itemsize) {
    if (buf->len < cells * itemsize) {
        PyErr_Format(PyExc_ValueError, "bayes_box: %s holds %zd bytes, %zd are needed", name,
                     buf->len, cells * itemsize);
        return 0;
    }
    return 1;
}

static PyObject *bayes_box(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer belief, observed, news, carried;
    Py_ssize_t cols, r0, r1, c0, c1;
    double lo, hi, map_lo, map_hi;
    if (!PyArg_ParseTuple(args, "w*w*y*y*nnnnndddd", &belief, &observed, &news, &carried, &cols,
                          &r0, &r1, &c0, &c1, &lo, &hi, &map_lo, &map_hi)) {
        return NULL;
    }
    PyObject *result = NULL;
    Py_ssize_t width = c1 - c0, box = (r1 - r0) * (c1 - c0);
    if (cols <= 0 || r0 < 0 || c0 < 0 || r1 < r0 || c1 < c0 || c1 > cols) {
        PyErr_SetString(PyExc_ValueError, "bayes_box: the box is outside the map");
        goto done;
    }
    if (!check(&belief, "the belief", r1 * cols, sizeof(double)) ||
        !check(&observed, "the observed mask", r1 * cols, 1) ||
        !check(&news, "the news belief", box, sizeof(double)) ||
        !check(&carried, "the news's carried mask", box, 1)) {
        goto done;
    }
    Py_ssize_t newly = 0;
    double *b = belief.buf;
    uint8_t *seen = observed.buf;
    const double *y = news.buf;
    const uint8_t *c = carried.buf;
    Py_BEGIN_ALLOW_THREADS;
    for (Py_ssize_t r = r0; r < r1; r++) {
        Py_ssize_t at = r * cols + c0, from = (r - r0) * width;
        newly += bayes_row(b + at, seen + at, y + from, c + from, width, lo, hi, map_lo, map_hi);
    }
    Py_END_ALLOW_THREADS;
    result = PyLong_FromSsize_t(newly);
done:
    PyBuffer_Release(&belief);
    PyBuffer_Release(&observed);
    PyBuffer_Release(&news);
    PyBuffer_Release(&carried);
    return result;
}

static PyMethodDef methods[] = {
    {"bayes_box", bayes_box, METH_VARARGS,
     "bayes_box(belief, observed, news, carried, cols, r0, r1, c0, c1, lo, hi, map_lo, map_hi) "
     "-> newly\n\nFuse a news belief (C-contiguous, the box's shape) into rows r0:r1, "
     "columns c0:c1 of a C-contiguous map `cols` wide by the Bayes rule, with both inputs "
     "and the result clipped to [lo, hi], then the map's values to [map_lo, map_hi]; mark "
     "the carried cells observed; returns how many of them were not before."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_fusion", "Bayes fusion of a news box in one pass (see "
    "autonomy.reference).", -1, methods,
};

PyMODINIT_FUNC PyInit__fusion(void) { return PyModule_Create(&module); }
