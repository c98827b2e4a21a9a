/* autonomy._exact's whole-map fusions by the linear averaging rules (the module is
   _exact.c; its header comment is there): autonomy.fusion's rules, numpy's operations
   in numpy's order, then fuse()'s clip, in one pass over the map, with one news value
   (fuse_scalar) or with a news box and 0.5 around it (fuse_box: a team's exchange). */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_buffers.h"
#include "_exact.h"
#include <stdint.h>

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

/* The news box's cells: fusion.fuse of the box, its local values and its news clipped
   to [lo, hi] first: weighted b x + k n, consensus b + (n - b) k, confidence-weighted
   (b x + k n) / z, each clipped; the carried cells marked observed. Returns how many
   of them were not before. */
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
static Py_ssize_t fuse_news_row(double *restrict b, uint8_t *restrict seen,
                                const double *restrict news, const uint8_t *restrict carried,
                                Py_ssize_t n, int rule, double x, double k, double z, double lo,
                                double hi) {
    Py_ssize_t newly = 0;
    for (Py_ssize_t i = 0; i < n; i++) {
        double v = clip(b[i], lo, hi);
        double y = clip(news[i], lo, hi);
        double fused;
        if (rule == WEIGHTED) {
            fused = v * x + k * y;
        } else if (rule == CONSENSUS) {
            double step = y - v;
            step *= k;
            fused = v + step;
        } else {
            fused = (v * x + k * y) / z;
        }
        b[i] = clip(fused, lo, hi);
        newly += carried[i] & (seen[i] ^ 1);
        seen[i] |= carried[i];
    }
    return newly;
}

/* mapping.fused_values of an unmasked exchange by a linear rule, into the map: the news
   box from its news, every other cell with news of 0.5 (x, y, z as fuse_scalar takes
   them); the map is within [lo, hi] already (the caller clipped it). */
static Py_ssize_t fuse_box_cells(double *b, uint8_t *seen, const double *news,
                                 const uint8_t *carried, Py_ssize_t cells, Py_ssize_t cols,
                                 const Py_ssize_t box[4], int rule, const double half[3],
                                 const double at_news[3], double lo, double hi) {
    Py_ssize_t r0 = box[0], r1 = box[1], c0 = box[2], c1 = box[3], width = c1 - c0;
    if (r0 == r1 || c0 == c1) {
        fuse_cells(b, cells, rule, half[0], half[1], half[2], lo, hi);
        return 0;
    }
    Py_ssize_t newly = 0, done = 0; /* cells before `done` are fused */
    for (Py_ssize_t r = r0; r < r1; r++) {
        Py_ssize_t at = r * cols + c0;
        fuse_cells(b + done, at - done, rule, half[0], half[1], half[2], lo, hi);
        newly += fuse_news_row(b + at, seen + at, news + (r - r0) * width,
                               carried + (r - r0) * width, width, rule, at_news[0], at_news[1],
                               at_news[2], lo, hi);
        done = at + width;
    }
    fuse_cells(b + done, cells - done, rule, half[0], half[1], half[2], lo, hi);
    return newly;
}

PyObject *exact_fuse_box(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer belief, observed, news, carried;
    Py_ssize_t cols, box[4];
    int rule;
    double half[3], at_news[3], lo, hi;
    if (!PyArg_ParseTuple(args, "w*w*y*y*nnnnnidddddddd", &belief, &observed, &news, &carried,
                          &cols, &box[0], &box[1], &box[2], &box[3], &rule, &half[0], &half[1],
                          &half[2], &at_news[0], &at_news[1], &at_news[2], &lo, &hi)) {
        return NULL;
    }
    PyObject *result = NULL;
    Py_ssize_t cells = belief.len / (Py_ssize_t)sizeof(double);
    Py_ssize_t area = (box[1] - box[0]) * (box[3] - box[2]);
    if (rule < WEIGHTED || rule > CONFIDENCE_WEIGHTED) {
        PyErr_Format(PyExc_ValueError, "fuse_box: no rule %d (0, 1 or 2)", rule);
        goto done;
    }
    if (!box_inside("fuse_box", cols, box[0], box[1], box[2], box[3])) {
        goto done;
    }
    if (belief.len % (Py_ssize_t)sizeof(double) != 0 || cells % cols != 0) {
        PyErr_Format(PyExc_ValueError, "fuse_box: the map holds %zd bytes, not rows of %zd doubles",
                     belief.len, cols);
        goto done;
    }
    if (!holds(&belief, "fuse_box", "the belief", box[1] * cols, sizeof(double)) ||
        !holds(&observed, "fuse_box", "the observed mask", cells, 1) ||
        !holds(&news, "fuse_box", "the news belief", area, sizeof(double)) ||
        !holds(&carried, "fuse_box", "the news's carried mask", area, 1)) {
        goto done;
    }
    Py_ssize_t newly;
    Py_BEGIN_ALLOW_THREADS;
    newly = fuse_box_cells(belief.buf, observed.buf, news.buf, carried.buf, cells, cols, box, rule,
                           half, at_news, lo, hi);
    Py_END_ALLOW_THREADS;
    result = PyLong_FromSsize_t(newly);
done:
    PyBuffer_Release(&belief);
    PyBuffer_Release(&observed);
    PyBuffer_Release(&news);
    PyBuffer_Release(&carried);
    return result;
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
