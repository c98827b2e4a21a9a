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
- misalignment_tiles: a team's per-tile sums of |B_i - B_j| (numpy: two passes and
  two reductions a pair), added in numpy's order (pairwise within a tile's row).
- quantise_changes: a recorded box of belief_steps.bin, its bytes and their changes
  (numpy: a buffered cast, a subtraction and a copy).
*/
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_buffers.h"
#include <math.h>
#include <stdint.h>
#include <string.h>

/* np.maximum then np.minimum: NaN goes through, as numpy's. */
static inline double clip(double x, double lo, double hi) {
    double m = x < lo ? lo : x;
    return m > hi ? hi : m;
}

/* crf._message: (x + t) / (t x + 1), as num = x + t; den = x t; den += 1; num / den. */
static inline double message(double x, double t) {
    double den = x * t;
    den += 1.0;
    return (x + t) / den;
}

/* loopy_bp's node odds from a belief: u / (1 - u), clipped. */
static inline double odds_of(double u, double lo, double hi) { return clip(u / (1.0 - u), lo, hi); }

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


/* crf._one_sweep_from_uniform after loopy_bp's odds: from a region's beliefs u, the
   marginals after one synchronous sweep from uniform messages, into `out`; the
   largest change from the beliefs. `sent` holds rows * cols + cols doubles. */
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
static double sweep(const char *u, Py_ssize_t s0, Py_ssize_t s1, Py_ssize_t rows,
                    Py_ssize_t cols, double t, double odds_lo, double odds_hi,
                    double *restrict out, double *restrict sent) {
    for (Py_ssize_t i = 0; i < rows; i++) {
        const char *row = u + i * s0;
        double *o = out + i * cols, *f = sent + i * cols;
        if (s1 == sizeof(double)) { /* a box of a map: contiguous rows, vectorised */
            const double *x = (const double *)row;
            for (Py_ssize_t j = 0; j < cols; j++) {
                o[j] = odds_of(x[j], odds_lo, odds_hi);
                f[j] = message(o[j], t);
            }
            continue;
        }
        for (Py_ssize_t j = 0; j < cols; j++) {
            o[j] = odds_of(*(const double *)(row + j * s1), odds_lo, odds_hi);
            f[j] = message(o[j], t);
        }
    }
    double residual = 0.0;
    int nan = 0;
    double *total = sent + rows * cols; /* a row */
    for (Py_ssize_t i = 0; i < rows; i++) {
        double *o = out + i * cols;
        const double *f = sent + i * cols;
        /* the products in the general sweep's order: north, south, west, east */
        for (Py_ssize_t j = 0; j < cols; j++) total[j] = o[j];
        if (i > 0)
            for (Py_ssize_t j = 0; j < cols; j++) total[j] *= f[j - cols];
        if (i < rows - 1)
            for (Py_ssize_t j = 0; j < cols; j++) total[j] *= f[j + cols];
        for (Py_ssize_t j = 1; j < cols; j++) total[j] *= f[j - 1];
        for (Py_ssize_t j = 0; j < cols - 1; j++) total[j] *= f[j + 1];
        for (Py_ssize_t j = 0; j < cols; j++) {
            double odds = o[j], p = total[j] / (total[j] + 1.0);
            total[j] = fabs(p - odds / (odds + 1.0));
            o[j] = p;
        }
        for (Py_ssize_t j = 0; j < cols; j++) {
            double d = total[j];
            nan |= d != d;
            residual = d > residual ? d : residual;
        }
    }
    return nan ? NAN : residual;
}

static PyObject *reference_sweep(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *u_obj, *out_obj;
    double t, odds_lo, odds_hi;
    if (!PyArg_ParseTuple(args, "OOddd", &u_obj, &out_obj, &t, &odds_lo, &odds_hi)) {
        return NULL;
    }
    Py_buffer u, out;
    if (PyObject_GetBuffer(u_obj, &u, PyBUF_STRIDES | PyBUF_FORMAT) < 0) {
        return NULL;
    }
    if (PyObject_GetBuffer(out_obj, &out, PyBUF_C_CONTIGUOUS | PyBUF_WRITABLE | PyBUF_FORMAT) <
        0) {
        PyBuffer_Release(&u);
        return NULL;
    }
    PyObject *result = NULL;
    double *sent = NULL;
    if (u.ndim != 2 || u.itemsize != 8 || u.format == NULL || strcmp(u.format, "d") != 0 ||
        out.ndim != 2 || out.itemsize != 8 || out.format == NULL || strcmp(out.format, "d") != 0 ||
        out.shape[0] != u.shape[0] || out.shape[1] != u.shape[1]) {
        PyErr_SetString(PyExc_ValueError,
                        "reference_sweep: u must be a 2-D float64 array and out a C-contiguous "
                        "one of its shape");
        goto done;
    }
    Py_ssize_t rows = u.shape[0], cols = u.shape[1];
    sent = PyMem_Malloc((size_t)(rows * cols + cols + 1) * sizeof(double));
    if (sent == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    double residual;
    Py_BEGIN_ALLOW_THREADS;
    residual = sweep(u.buf, u.strides[0], u.strides[1], rows, cols, t, odds_lo, odds_hi, out.buf,
                     sent);
    Py_END_ALLOW_THREADS;
    result = PyFloat_FromDouble(residual);
done:
    PyMem_Free(sent);
    PyBuffer_Release(&u);
    PyBuffer_Release(&out);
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

static PyObject *misalignment_tiles(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer a, b, out;
    Py_ssize_t rows, cols, r0, r1, c0, c1, tile, out_cols;
    if (!PyArg_ParseTuple(args, "y*y*w*nnnnnnnn", &a, &b, &out, &rows, &cols, &r0, &r1, &c0, &c1,
                          &tile, &out_cols)) {
        return NULL;
    }
    PyObject *result = NULL;
    double *acc = NULL;
    Py_ssize_t tile_rows = tile > 0 ? (rows + tile - 1) / tile : 0;
    if (tile <= 0 || tile > 128 || r0 < 0 || c0 < 0 || r1 < r0 || c1 < c0 || r1 > rows ||
        c1 > cols || r0 % tile || c0 % tile || (r1 % tile && r1 != rows) ||
        (c1 % tile && c1 != cols) || out_cols != (cols + tile - 1) / tile) {
        PyErr_SetString(PyExc_ValueError,
                        "misalignment_tiles: the box is not tile-aligned inside the map");
        goto done;
    }
    if (!holds(&a, "misalignment_tiles", "the first map", rows * cols, sizeof(double)) ||
        !holds(&b, "misalignment_tiles", "the second map", rows * cols, sizeof(double)) ||
        !holds(&out, "misalignment_tiles", "the tile sums", tile_rows * out_cols,
               sizeof(double))) {
        goto done;
    }
    acc = PyMem_Malloc((size_t)(c1 - c0 + 1) * sizeof(double));
    if (acc == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS;
    tile_sums(a.buf, b.buf, cols, r0, r1, c0, c1, tile, out.buf, out_cols, acc);
    Py_END_ALLOW_THREADS;
    result = Py_NewRef(Py_None);
done:
    PyMem_Free(acc);
    PyBuffer_Release(&a);
    PyBuffer_Release(&b);
    PyBuffer_Release(&out);
    return result;
}

/* Messages.total over a row: odds * north * south * west * east, in that order. (The
   row helpers take restrict arguments: GCC vectorises their loops only then.) */
static inline void total_row(const double *restrict o, const double *restrict mn,
                             const double *restrict ms, const double *restrict mw,
                             const double *restrict me, double *restrict total, Py_ssize_t w) {
    for (Py_ssize_t j = 0; j < w; j++) {
        double x = o[j] * mn[j];
        x *= ms[j];
        x *= mw[j];
        x *= me[j];
        total[j] = x;
    }
}

/* What a row's cells send opposite to the direction of m: the message of the cavity
   total / m, 1 from the inactive cells (off, if not NULL). */
static inline void messages_row(const double *restrict total, const double *restrict m,
                                const uint8_t *restrict off, double t, double *restrict out,
                                Py_ssize_t w) {
    for (Py_ssize_t j = 0; j < w; j++) out[j] = message(total[j] / m[j], t);
    if (off != NULL) {
        for (Py_ssize_t j = 0; j < w; j++) out[j] = off[j] ? 1.0 : out[j];
    }
}

/* A row's marginals before the first sweep, x / (x + 1) of the total x (into q). */
static inline void first_marginals_row(const double *restrict total, double *restrict q,
                                       Py_ssize_t w) {
    for (Py_ssize_t j = 0; j < w; j++) q[j] = total[j] / (total[j] + 1.0);
}

/* A row's new marginals x / (x + 1) of x = odds * north * south * west * east (in that
   order) into q, and how far each moved into moves. (Without restrict arguments GCC
   would need more run-time alias checks than it makes, and leave it scalar.) */
static inline void marginal_row(const double *restrict o, const double *restrict mn,
                                const double *restrict ms, const double *restrict mw,
                                const double *restrict me, double *restrict q,
                                double *restrict moves, Py_ssize_t w) {
    for (Py_ssize_t j = 0; j < w; j++) {
        double x = o[j] * mn[j];
        x *= ms[j];
        x *= mw[j];
        x *= me[j];
        double pn = x / (x + 1.0);
        moves[j] = fabs(pn - q[j]);
        q[j] = pn;
    }
}

/* One iteration of crf.loopy_bp's general loop over the box r0:r1, c0:c1 of a
   window: the synchronous (Jacobi) sweep of crf._sweep on the messages, the new
   marginals into p, the largest change; `moved` gets the bounding box of the cells
   that moved by more than tol (r0 = -1: none). Message plane d's row r starts at
   plane[d] + r * sr (bytes), its cells contiguous. `work` holds 5 box-sized planes. */
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
static double lbp_box(const double *odds, char *const plane[4], Py_ssize_t sr, double *p,
                      const uint8_t *inactive, Py_ssize_t cols, Py_ssize_t r0, Py_ssize_t r1,
                      Py_ssize_t c0, Py_ssize_t c1, double t, double tol, double *work,
                      Py_ssize_t moved[4]) {
#define ROW(d, r) ((double *)(plane[d] + (r) * sr) + c0)
    Py_ssize_t h = r1 - r0, w = c1 - c0, n = h * w;
    double *nw = work, *diff = work + 4 * n; /* nw: four planes, N S W E */
    for (Py_ssize_t i = 0; i < h; i++) {
        Py_ssize_t r = r0 + i;
        const double *o = odds + r * cols + c0;
        const double *mn = ROW(0, r), *ms = ROW(1, r), *mw = ROW(2, r), *me = ROW(3, r);
        const double *msg[4] = {mn, ms, mw, me};
        const uint8_t *off = inactive != NULL ? inactive + r * cols + c0 : NULL;
        double *total = diff; /* a row's Messages.total, before the sweep */
        total_row(o, mn, ms, mw, me, total, w);
        for (int d = 0; d < 4; d++) {
            double *out = nw + d * n + i * w;
            messages_row(total, msg[d], off, t, out, w);
        }
    }
    double residual = 0.0;
    int nan = 0;
    moved[0] = -1;
    for (Py_ssize_t i = 0; i < h; i++) {
        Py_ssize_t r = r0 + i;
        /* What each cell sent opposite to d arrives at its neighbour from d: a row's
           new messages, then (while they are in the cache) its marginals. */
        double *north = ROW(0, r), *south = ROW(1, r), *west = ROW(2, r), *east = ROW(3, r);
        if (i > 0) {
            const double *from_n = nw + 1 * n + (i - 1) * w;
            for (Py_ssize_t j = 0; j < w; j++) north[j] = from_n[j];
        }
        if (i < h - 1) {
            const double *from_s = nw + 0 * n + (i + 1) * w;
            for (Py_ssize_t j = 0; j < w; j++) south[j] = from_s[j];
        }
        const double *from_w = nw + 3 * n + i * w, *from_e = nw + 2 * n + i * w;
        for (Py_ssize_t j = 1; j < w; j++) west[j] = from_w[j - 1];
        for (Py_ssize_t j = 0; j < w - 1; j++) east[j] = from_e[j + 1];
        marginal_row(odds + r * cols + c0, north, south, west, east, p + r * cols + c0, diff, w);
        Py_ssize_t first = -1, last = -1;
        for (Py_ssize_t j = 0; j < w; j++) {
            double d = diff[j];
            nan |= d != d;
            residual = d > residual ? d : residual;
            if (d > tol) {
                if (first < 0) first = j;
                last = j;
            }
        }
        if (first >= 0) {
            if (moved[0] < 0) {
                moved[0] = i;
                moved[2] = first;
                moved[3] = last;
            }
            moved[1] = i;
            if (first < moved[2]) moved[2] = first;
            if (last > moved[3]) moved[3] = last;
        }
    }
    return nan ? NAN : residual;
#undef ROW
}

/* crf.loopy_bp on a window, from its first marginals (of the messages as they are;
   into p) to its last (the inactive cells' own odds' at the end): crf._iterate's loop
   from the first sweep over the whole window; each sweep next only over the cells
   that moved by more than tol, grown by `margin` (or the whole window again when none
   did), until a sweep over the whole window moves none by more than tol or
   max_iterations are done. */
static double lbp_loop(const double *odds, char *const plane[4], Py_ssize_t sr, double *p,
                       const uint8_t *inactive, Py_ssize_t rows, Py_ssize_t cols, double t,
                       double tol, Py_ssize_t max_iterations, Py_ssize_t margin, double *work,
                       int *converged, Py_ssize_t *iterations, Py_ssize_t *swept) {
    Py_ssize_t r0 = 0, r1 = rows, c0 = 0, c1 = cols, moved[4];
    double residual = INFINITY;
    *converged = 0;
    *iterations = 0;
    *swept = 0;
    for (Py_ssize_t r = 0; r < rows; r++) { /* _odds_to_p(msgs.total(odds)) */
        const double *o = odds + r * cols;
        total_row(o, (const double *)(plane[0] + r * sr), (const double *)(plane[1] + r * sr),
                  (const double *)(plane[2] + r * sr), (const double *)(plane[3] + r * sr),
                  work, cols);
        first_marginals_row(work, p + r * cols, cols);
    }
    while (*iterations < max_iterations) {
        residual = lbp_box(odds, plane, sr, p, inactive, cols, r0, r1, c0, c1, t, tol, work,
                           moved);
        *iterations += 1;
        *swept += (r1 - r0) * (c1 - c0);
        int whole = r0 == 0 && r1 == rows && c0 == 0 && c1 == cols;
        *converged = residual <= tol && whole;
        if (*converged || *iterations == max_iterations) {
            break;
        }
        if (moved[0] < 0) {
            r0 = 0, r1 = rows, c0 = 0, c1 = cols;
        } else { /* boxes.grow of the moved cells' box */
            Py_ssize_t top = r0 + moved[0], bottom = r0 + moved[1] + 1;
            Py_ssize_t left = c0 + moved[2], right = c0 + moved[3] + 1;
            r0 = top - margin > 0 ? top - margin : 0;
            r1 = bottom + margin < rows ? bottom + margin : rows;
            c0 = left - margin > 0 ? left - margin : 0;
            c1 = right + margin < cols ? right + margin : cols;
        }
    }
    if (inactive != NULL) { /* np.where(active, p, _odds_to_p(odds)) */
        for (Py_ssize_t k = 0; k < rows * cols; k++) {
            p[k] = inactive[k] ? odds[k] / (odds[k] + 1.0) : p[k];
        }
    }
    return residual;
}

static PyObject *lbp_solve(PyObject *self, PyObject *args) {
    (void)self;
    PyObject *m_obj, *inactive_obj;
    Py_buffer odds, p, m, inactive = {0};
    Py_ssize_t max_iterations, margin;
    double t, tol;
    if (!PyArg_ParseTuple(args, "y*Ow*Oddnn", &odds, &m_obj, &p, &inactive_obj, &t, &tol,
                          &max_iterations, &margin)) {
        return NULL;
    }
    PyObject *result = NULL;
    double *work = NULL;
    int have_m = 0;
    if (PyObject_GetBuffer(m_obj, &m, PyBUF_STRIDES | PyBUF_WRITABLE | PyBUF_FORMAT) < 0) {
        goto done;
    }
    have_m = 1;
    if (m.ndim != 3 || m.shape[0] != 4 || m.itemsize != 8 || m.format == NULL ||
        strcmp(m.format, "d") != 0 || m.strides[2] != (Py_ssize_t)sizeof(double)) {
        PyErr_SetString(PyExc_ValueError,
                        "lbp_solve: the messages must be a (4, rows, cols) float64 array "
                        "with contiguous rows");
        goto done;
    }
    Py_ssize_t rows = m.shape[1], cols = m.shape[2];
    if (inactive_obj != Py_None &&
        PyObject_GetBuffer(inactive_obj, &inactive, PyBUF_C_CONTIGUOUS) < 0) {
        goto done;
    }
    if (max_iterations < 1 || margin < 0) {
        PyErr_SetString(PyExc_ValueError, "lbp_solve: max_iterations >= 1 and margin >= 0");
        goto done;
    }
    if (!holds(&odds, "lbp_solve", "the odds", rows * cols, sizeof(double)) ||
        !holds(&p, "lbp_solve", "the marginals", rows * cols, sizeof(double)) ||
        (inactive.obj != NULL &&
         !holds(&inactive, "lbp_solve", "the inactive mask", rows * cols, 1))) {
        goto done;
    }
    work = PyMem_Malloc((size_t)(4 * rows * cols + cols + 1) * sizeof(double));
    if (work == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    int converged;
    Py_ssize_t iterations, swept;
    double residual;
    Py_BEGIN_ALLOW_THREADS;
    char *const plane[4] = {(char *)m.buf, (char *)m.buf + m.strides[0],
                            (char *)m.buf + 2 * m.strides[0], (char *)m.buf + 3 * m.strides[0]};
    residual = lbp_loop(odds.buf, plane, m.strides[1], p.buf,
                        inactive.obj != NULL ? inactive.buf : NULL, rows, cols, t, tol,
                        max_iterations, margin, work, &converged, &iterations, &swept);
    Py_END_ALLOW_THREADS;
    result = Py_BuildValue("(dNnn)", residual, PyBool_FromLong(converged), iterations, swept);
done:
    PyMem_Free(work);
    PyBuffer_Release(&odds);
    PyBuffer_Release(&p);
    if (have_m) PyBuffer_Release(&m);
    if (inactive.obj != NULL) PyBuffer_Release(&inactive);
    return result;
}

/* belief_writer's record of a belief box: each cell's byte q = (uint8)(256 p), as
   numpy's unsafe cast of the product (exact: 256 is a power of two), truncated through
   a 32-bit integer as numpy's cast is on x86-64 (a p of 1 comes out as 0); q - held
   (mod 256) into changes, row after row; q into held. */
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
static void quantise_rows(const double *b, uint8_t *held, Py_ssize_t cols, Py_ssize_t r0,
                          Py_ssize_t r1, Py_ssize_t c0, Py_ssize_t c1, uint8_t *changes) {
    Py_ssize_t width = c1 - c0;
    for (Py_ssize_t r = r0; r < r1; r++) {
        const double *restrict row = b + r * cols + c0;
        uint8_t *restrict h = held + r * cols + c0;
        uint8_t *restrict out = changes + (r - r0) * width;
        for (Py_ssize_t j = 0; j < width; j++) {
            uint8_t q = (uint8_t)(int32_t)(row[j] * 256.0);
            out[j] = (uint8_t)(q - h[j]);
            h[j] = q;
        }
    }
}

static PyObject *quantise_changes(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer belief, held, changes;
    Py_ssize_t cols, r0, r1, c0, c1;
    if (!PyArg_ParseTuple(args, "y*w*w*nnnnn", &belief, &held, &changes, &cols, &r0, &r1, &c0,
                          &c1)) {
        return NULL;
    }
    PyObject *result = NULL;
    if (!box_inside("quantise_changes", cols, r0, r1, c0, c1)) {
        goto done;
    }
    if (!holds(&belief, "quantise_changes", "the belief", r1 * cols, sizeof(double)) ||
        !holds(&held, "quantise_changes", "the held bytes", r1 * cols, 1) ||
        !holds(&changes, "quantise_changes", "the changes", (r1 - r0) * (c1 - c0), 1)) {
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS;
    quantise_rows(belief.buf, held.buf, cols, r0, r1, c0, c1, changes.buf);
    Py_END_ALLOW_THREADS;
    result = Py_NewRef(Py_None);
done:
    PyBuffer_Release(&belief);
    PyBuffer_Release(&held);
    PyBuffer_Release(&changes);
    return result;
}

static PyMethodDef methods[] = {
    {"bayes_box", bayes_box, METH_VARARGS,
     "bayes_box(belief, observed, news, carried, cols, r0, r1, c0, c1, lo, hi, map_lo, map_hi) "
     "-> newly\n\nFuse a news belief (C-contiguous, the box's shape) into rows r0:r1, "
     "columns c0:c1 of a C-contiguous map `cols` wide by the Bayes rule, with both inputs "
     "and the result clipped to [lo, hi], then the map's values to [map_lo, map_hi]; mark "
     "the carried cells observed; returns how many of them were not before."},
    {"reference_sweep", reference_sweep, METH_VARARGS,
     "reference_sweep(u, out, t, odds_lo, odds_hi) -> residual\n\nThe reference refinement's "
     "LBP: from beliefs u (2-D float64, any strides) the marginals after one synchronous "
     "sweep from uniform messages, t = (1 - w) / w, odds clipped to [odds_lo, odds_hi], "
     "written into out (C-contiguous, u's shape); the largest change of a marginal."},
    {"bayes_update_box", bayes_update_box, METH_VARARGS,
     "bayes_update_box(belief, z, cols, r0, r1, c0, c1, ratio0, ratio1, lo, hi)\n\n"
     "belief.bayes_update in place over rows r0:r1, columns c0:c1 of a C-contiguous map "
     "`cols` wide: z (uint8, C-contiguous, the box's shape) picks the likelihood ratio "
     "ratio1 where nonzero, else ratio0; the posterior clipped to [lo, hi]."},
    {"misalignment_tiles", misalignment_tiles, METH_VARARGS,
     "misalignment_tiles(a, b, out, rows, cols, r0, r1, c0, c1, tile, out_cols)\n\n"
     "Into out (the tile grid of a pair, C-contiguous, out_cols tiles wide), the sums of "
     "|a - b| over each tile of the tile-aligned box r0:r1, c0:c1 of two C-contiguous "
     "rows x cols maps, summed as autonomy.alignment sums them."},
    {"lbp_solve", lbp_solve, METH_VARARGS,
     "lbp_solve(odds, messages, p, inactive, t, tol, max_iterations, margin) -> (residual, "
     "converged, iterations, cells swept)\n\ncrf.loopy_bp's general loop on a window: "
     "synchronous sweeps of the messages ((4, rows, cols) float64, contiguous rows, any "
     "strides otherwise), each after the first only over the cells that moved by more "
     "than tol (grown by margin), the marginals into p (C-contiguous, rows x cols; what "
     "it holds is not read), the inactive cells' from their odds alone."},
    {"quantise_changes", quantise_changes, METH_VARARGS,
     "quantise_changes(belief, held, changes, cols, r0, r1, c0, c1)\n\nThe record of rows "
     "r0:r1, columns c0:c1 of a C-contiguous float64 map `cols` wide, values in [0, 1): "
     "each cell's byte q = (uint8)(256 p), q - held (mod 256) into changes (the box's "
     "cells, row after row), q into held (uint8, the map's shape, C-contiguous)."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_exact", "Hot paths in one pass, numpy's numbers to the bit (see "
    "autonomy.kernels).", -1, methods,
};

PyMODINIT_FUNC PyInit__exact(void) { return PyModule_Create(&module); }
