/* autonomy._exact: hot paths in one pass, with numpy's numbers to the bit.

Each kernel is the numpy code it replaces, in IEEE double precision with the
operations in numpy's order: no -ffast-math and no fused multiply-adds (setup.py), so
the beliefs, and every decision after them, are the numpy path's to the bit.

- bayes_box: a team's Bayes fusion of a news box (16 UAVs with BM fuse about 50 000
  a mission; numpy takes nine passes and three temporaries a box).
- bayes_update_box: the Bayes update of a footprint, in place (five passes).
- reference_sweep: the reference refinement's one LBP sweep from uniform messages
  (four divisions a cell; numpy adds eleven passes around them).
- lbp_solve: the general LBP loop (evidence mode's solves: the sweeps, the marginals
  and the shrinking box; numpy: about twenty passes and temporaries an iteration).
- misalignment_pairs: a team's per-tile sums of |B_i - B_j| for some pairs (numpy: two
  passes and two reductions a pair), added in numpy's order (pairwise within a tile's
  row), a band of tiles of every pair at once.
- fuse_scalar: an averaging rule's whole-map fusion with news of one value, clip
  included (numpy: two to four passes and a temporary); fuse_box: a team's exchange by
  such a rule, the news box with its news and 0.5 everywhere else, observed cells
  marked (numpy: two fusions, the box's clips and copies, a count).
- ring_records, byte_changes (_exact_record.c): the recording of belief_steps.bin, a
  map's changed boxes into the shared ring, and their byte changes.
*/
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_buffers.h"
#include <math.h>
#include <stdint.h>
#include <string.h>

#include "_exact.h"

/* One row: `n` cells of the map (belief, observed) and of the news (belief, carried). */
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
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
    if (!box_inside("bayes_box", cols, r0, r1, c0, c1)) {
        goto done;
    }
    if (!holds(&belief, "bayes_box", "the belief", r1 * cols, sizeof(double)) ||
        !holds(&observed, "bayes_box", "the observed mask", r1 * cols, 1) ||
        !holds(&news, "bayes_box", "the news belief", box, sizeof(double)) ||
        !holds(&carried, "bayes_box", "the news's carried mask", box, 1)) {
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

/* belief.bayes_update in place over a box of the map: the likelihood ratio looked up
   by the observed bit (any nonzero byte is a 1, as take(mode="clip")). */
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
static void bayes_rows(double *b, Py_ssize_t cols, const uint8_t *z, Py_ssize_t r0, Py_ssize_t r1,
                       Py_ssize_t c0, Py_ssize_t c1, double ratio0, double ratio1, double lo,
                       double hi) {
    Py_ssize_t width = c1 - c0;
    for (Py_ssize_t r = r0; r < r1; r++) {
        double *restrict row = b + r * cols + c0;
        const uint8_t *restrict zr = z + (r - r0) * width;
        for (Py_ssize_t j = 0; j < width; j++) {
            double ratio = zr[j] ? ratio1 : ratio0;
            double num = row[j] * ratio;
            double den = num + (1.0 - row[j]);
            row[j] = clip(num / den, lo, hi);
        }
    }
}

static PyObject *bayes_update_box(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer belief, z;
    Py_ssize_t cols, r0, r1, c0, c1;
    double ratio0, ratio1, lo, hi;
    if (!PyArg_ParseTuple(args, "w*y*nnnnndddd", &belief, &z, &cols, &r0, &r1, &c0, &c1, &ratio0,
                          &ratio1, &lo, &hi)) {
        return NULL;
    }
    PyObject *result = NULL;
    if (!box_inside("bayes_update_box", cols, r0, r1, c0, c1)) {
        goto done;
    }
    if (!holds(&belief, "bayes_update_box", "the belief", r1 * cols, sizeof(double)) ||
        !holds(&z, "bayes_update_box", "the observation", (r1 - r0) * (c1 - c0), 1)) {
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS;
    bayes_rows(belief.buf, cols, z.buf, r0, r1, c0, c1, ratio0, ratio1, lo, hi);
    Py_END_ALLOW_THREADS;
    result = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&belief);
    PyBuffer_Release(&z);
    return result;
}

/* numpy's pairwise sum of n <= 128 doubles (what np.add.reduce does over a short
   contiguous axis): eight partial sums, then the rest in order. */
static inline double pairwise(const double *a, Py_ssize_t n) {
    if (n < 8) {
        double res = 0.0;
        for (Py_ssize_t i = 0; i < n; i++) res += a[i];
        return res;
    }
    double r[8];
    for (int k = 0; k < 8; k++) r[k] = a[k];
    Py_ssize_t i = 8;
    for (; i < n - n % 8; i += 8)
        for (int k = 0; k < 8; k++) r[k] += a[i + k];
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; i++) res += a[i];
    return res;
}

/* alignment.Misalignment._resum: per tile of a tile-aligned box, the sum of
   |a - b|, as alignment._row_tiles then _col_tiles make it (each tile's rows added in
   order per column, then the tile's columns by pairwise). `acc` holds c1 - c0. */
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
static void tile_sums(const double *a, const double *b, Py_ssize_t cols, Py_ssize_t r0,
                      Py_ssize_t r1, Py_ssize_t c0, Py_ssize_t c1, Py_ssize_t tile, double *out,
                      Py_ssize_t out_cols, double *restrict acc) {
    Py_ssize_t width = c1 - c0;
    for (Py_ssize_t top = r0; top < r1; top += tile) {
        Py_ssize_t bottom = top + tile < r1 ? top + tile : r1;
        const double *ra = a + top * cols + c0, *rb = b + top * cols + c0;
        for (Py_ssize_t j = 0; j < width; j++) acc[j] = fabs(ra[j] - rb[j]);
        for (Py_ssize_t r = top + 1; r < bottom; r++) {
            ra = a + r * cols + c0;
            rb = b + r * cols + c0;
            for (Py_ssize_t j = 0; j < width; j++) acc[j] += fabs(ra[j] - rb[j]);
        }
        double *o = out + (top / tile) * out_cols + c0 / tile;
        for (Py_ssize_t j = 0; j < width; j += tile) {
            *o++ = pairwise(acc + j, j + tile < width ? tile : width - j);
        }
    }
}

/* The maps of misalignment_pairs: each a C-contiguous float64 buffer of `cells`. */
static int map_buffers(PyObject *seq, Py_buffer *views, Py_ssize_t n, Py_ssize_t cells) {
    for (Py_ssize_t m = 0; m < n; m++) {
        if (PyObject_GetBuffer(PySequence_Fast_GET_ITEM(seq, m), &views[m], PyBUF_SIMPLE) < 0) {
            return (int)m;
        }
        if (!holds(&views[m], "misalignment_pairs", "a map", cells, sizeof(double))) {
            return (int)m + 1;
        }
    }
    return -1;
}

/* Whether every (first, second, slot) triple of `pairs` names two maps and a slot. */
static int pairs_inside(const int64_t *pairs, Py_ssize_t n_pairs, Py_ssize_t maps,
                        Py_ssize_t slots) {
    for (Py_ssize_t p = 0; p < n_pairs; p++) {
        const int64_t *t = pairs + 3 * p;
        if (t[0] < 0 || t[0] >= maps || t[1] < 0 || t[1] >= maps || t[2] < 0 || t[2] >= slots) {
            PyErr_Format(PyExc_ValueError,
                         "misalignment_pairs: pair %zd names map or slot (%lld, %lld, %lld) "
                         "outside %zd maps and %zd slots",
                         p, (long long)t[0], (long long)t[1], (long long)t[2], maps, slots);
            return 0;
        }
    }
    return 1;
}

/* Band after band of tiles, every pair of the band's maps: a map's band is read from
   memory once and then from the cache for its other pairs (pair after pair over the
   whole box read every map once per pair). Each tile is summed as before. */
static void pair_sums(const double *const *maps, const int64_t *pairs, Py_ssize_t n_pairs,
                      Py_ssize_t cols, Py_ssize_t r0, Py_ssize_t r1, Py_ssize_t c0, Py_ssize_t c1,
                      Py_ssize_t tile, double *out, Py_ssize_t slot_cells, Py_ssize_t out_cols,
                      double *acc) {
    for (Py_ssize_t top = r0; top < r1; top += tile) {
        Py_ssize_t bottom = top + tile < r1 ? top + tile : r1;
        for (Py_ssize_t p = 0; p < n_pairs; p++) {
            const int64_t *t = pairs + 3 * p;
            tile_sums(maps[t[0]], maps[t[1]], cols, top, bottom, c0, c1, tile,
                      out + t[2] * slot_cells, out_cols, acc);
        }
    }
}

static PyObject *misalignment_pairs(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *maps_obj;
    Py_buffer pairs, out;
    Py_ssize_t rows, cols, r0, r1, c0, c1, tile, out_cols;
    if (!PyArg_ParseTuple(args, "Oy*w*nnnnnnnn", &maps_obj, &pairs, &out, &rows, &cols, &r0, &r1,
                          &c0, &c1, &tile, &out_cols)) {
        return NULL;
    }
    PyObject *result = NULL, *seq = NULL;
    Py_buffer *views = NULL;
    const double **planes = NULL;
    double *acc = NULL;
    Py_ssize_t n_maps = 0, got = 0;
    Py_ssize_t tile_rows = tile > 0 ? (rows + tile - 1) / tile : 0;
    if (tile <= 0 || tile > 128 || r0 < 0 || c0 < 0 || r1 < r0 || c1 < c0 || r1 > rows ||
        c1 > cols || r0 % tile || c0 % tile || (r1 % tile && r1 != rows) ||
        (c1 % tile && c1 != cols) || out_cols != (cols + tile - 1) / tile) {
        PyErr_SetString(PyExc_ValueError,
                        "misalignment_pairs: the box is not tile-aligned inside the map");
        goto done;
    }
    if (pairs.len % (3 * (Py_ssize_t)sizeof(int64_t))) {
        PyErr_SetString(PyExc_ValueError,
                        "misalignment_pairs: the pairs must be int64 (first, second, slot) triples");
        goto done;
    }
    seq = PySequence_Fast(maps_obj, "misalignment_pairs: the maps must be a sequence");
    if (seq == NULL) {
        goto done;
    }
    n_maps = PySequence_Fast_GET_SIZE(seq);
    Py_ssize_t n_pairs = pairs.len / (3 * (Py_ssize_t)sizeof(int64_t));
    Py_ssize_t slot_cells = tile_rows * out_cols;
    Py_ssize_t slots = slot_cells ? out.len / ((Py_ssize_t)sizeof(double) * slot_cells) : 0;
    views = PyMem_Calloc((size_t)n_maps + 1, sizeof(Py_buffer));
    planes = PyMem_Calloc((size_t)n_maps + 1, sizeof(double *));
    acc = PyMem_Malloc((size_t)(c1 - c0 + 1) * sizeof(double));
    if (views == NULL || planes == NULL || acc == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    int failed = map_buffers(seq, views, n_maps, rows * cols);
    got = failed < 0 ? n_maps : failed;
    if (failed >= 0 || !pairs_inside(pairs.buf, n_pairs, n_maps, slots)) {
        goto done;
    }
    for (Py_ssize_t m = 0; m < n_maps; m++) {
        planes[m] = views[m].buf;
    }
    Py_BEGIN_ALLOW_THREADS;
    pair_sums(planes, pairs.buf, n_pairs, cols, r0, r1, c0, c1, tile, out.buf, slot_cells,
              out_cols, acc);
    Py_END_ALLOW_THREADS;
    result = Py_NewRef(Py_None);
done:
    for (Py_ssize_t m = 0; m < got; m++) {
        PyBuffer_Release(&views[m]);
    }
    PyMem_Free(views);
    PyMem_Free(planes);
    PyMem_Free(acc);
    Py_XDECREF(seq);
    PyBuffer_Release(&pairs);
    PyBuffer_Release(&out);
    return result;
}
static PyMethodDef methods[] = {
    {"bayes_box", bayes_box, METH_VARARGS,
     "bayes_box(belief, observed, news, carried, cols, r0, r1, c0, c1, lo, hi, map_lo, map_hi) "
     "-> newly\n\nFuse a news belief (C-contiguous, the box's shape) into rows r0:r1, "
     "columns c0:c1 of a C-contiguous map `cols` wide by the Bayes rule, with both inputs "
     "and the result clipped to [lo, hi], then the map's values to [map_lo, map_hi]; mark "
     "the carried cells observed; returns how many of them were not before."},
    {"reference_sweep", exact_reference_sweep, METH_VARARGS,
     "reference_sweep(u, out, t, odds_lo, odds_hi) -> residual\n\nThe reference refinement's "
     "LBP: from beliefs u (2-D float64, any strides) the marginals after one synchronous "
     "sweep from uniform messages, t = (1 - w) / w, odds clipped to [odds_lo, odds_hi], "
     "written into out (C-contiguous, u's shape); the largest change of a marginal."},
    {"bayes_update_box", bayes_update_box, METH_VARARGS,
     "bayes_update_box(belief, z, cols, r0, r1, c0, c1, ratio0, ratio1, lo, hi)\n\n"
     "belief.bayes_update in place over rows r0:r1, columns c0:c1 of a C-contiguous map "
     "`cols` wide: z (uint8, C-contiguous, the box's shape) picks the likelihood ratio "
     "ratio1 where nonzero, else ratio0; the posterior clipped to [lo, hi]."},
    {"misalignment_pairs", misalignment_pairs, METH_VARARGS,
     "misalignment_pairs(maps, pairs, out, rows, cols, r0, r1, c0, c1, tile, out_cols)\n\n"
     "For each (first, second, slot) of pairs (int64 triples, C-contiguous), into slot "
     "`slot` of out (C-contiguous float64, slots of the tile grid, out_cols tiles wide) the "
     "sums of |maps[first] - maps[second]| over each tile of the tile-aligned box r0:r1, "
     "c0:c1 (maps: a sequence of C-contiguous float64 rows x cols maps), summed as "
     "autonomy.alignment sums them; band after band of tiles, every pair in each."},
    {"lbp_solve", exact_lbp_solve, METH_VARARGS,
     "lbp_solve(odds, messages, p, inactive, t, tol, max_iterations, margin) -> (residual, "
     "converged, iterations, cells swept)\n\ncrf.loopy_bp's general loop on a window: "
     "synchronous sweeps of the messages ((4, rows, cols) float64, contiguous rows, any "
     "strides otherwise), each after the first only over the cells that moved by more "
     "than tol (grown by margin), the marginals into p (C-contiguous, rows x cols; what "
     "it holds is not read), the inactive cells' from their odds alone."},
    {"fuse_scalar", exact_fuse_scalar, METH_VARARGS,
     "fuse_scalar(b, rule, x, y, z, lo, hi)\n\nautonomy.fusion's linear averaging rule "
     "`rule` (0 weighted: b x + y; 1 consensus: b + (x - b) y; 2 confidence-weighted: "
     "(b x + y) / z) in place over a C-contiguous float64 map with one news value, then "
     "clipped to [lo, hi]: numpy's operations in numpy's order."},
    {"fuse_box", exact_fuse_box, METH_VARARGS,
     "fuse_box(belief, observed, news, carried, cols, r0, r1, c0, c1, rule, x, y, z, xn, kn, zn, "
     "lo, hi) -> newly\n\nAn exchange by a linear averaging rule `rule` (as fuse_scalar's) "
     "into a C-contiguous float64 map `cols` wide, within [lo, hi] already: the news box (rows "
     "r0:r1, columns c0:c1; news and carried C-contiguous, its shape) fused with the news, "
     "clipped to [lo, hi] (weighted: b xn + kn n; consensus: b + (n - b) kn; "
     "confidence-weighted: (b xn + kn n) / zn), every other cell with one news value as "
     "fuse_scalar(x, y, z) fuses it; the carried cells marked observed; returns how many of "
     "them were not before."},
    {"byte_changes", exact_byte_changes, METH_VARARGS,
     "byte_changes(box, held, cols, r0, r1, c0, c1) -> (r0, r1, c0, c1)\n\n"
     "The record of rows r0:r1, columns c0:c1 of a map: `box` (uint8, writable) holds "
     "the box's bytes q, row after row, and each becomes q - held (mod 256); q goes into "
     "held (the bytes a reader holds, uint8, C-contiguous, `cols` wide). Returns the "
     "smallest box holding every nonzero change (empty: r0:r0, c0:c0), whose changes are "
     "then at the start of `box`, row after row (what follows them is not to be read), "
     "or the whole box where that would keep more than three quarters of its cells."},
    {"ring_records", exact_ring_records, METH_VARARGS,
     "ring_records(ring, next, free_until, quantised, rows, cols, boxes, step, uav, f0, f1, "
     "f2, f3) -> (heads, next, done)\n\nEach box (rows, cols: slices of step 1) of a map's "
     "bytes (`quantised`, uint8, C-contiguous, rows x cols) copied into the ring (uint8, "
     "writable; positions count bytes from its creation, `next` the next free one, and a "
     "box that would run past its end starts again at its beginning), in turn, until one "
     "would pass `free_until`; returns their hand-over heads (missions._belief_sink's "
     "HANDOVER: step, uav, the box, the footprint f0:f1, f2:f3, its bytes and where they "
     "start), the next free position and how many boxes were done. Every box is checked "
     "first: one with steps or of more than half the ring raises ValueError, and nothing "
     "is copied."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_exact", "Hot paths in one pass, numpy's numbers to the bit (see "
    "autonomy.kernels).", -1, methods,
};

PyMODINIT_FUNC PyInit__exact(void) { return PyModule_Create(&module); }
