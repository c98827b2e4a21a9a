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

/* 1 from the inactive cells (off) of a row of messages they send. */
static inline void silence(const uint8_t *restrict off, double *restrict out, Py_ssize_t w) {
    for (Py_ssize_t j = 0; j < w; j++) out[j] = off[j] ? 1.0 : out[j];
}

/* Row i's new north messages: what row i - 1 (its total, its old south messages and
   inactive flags, NULL if none) sends south: the message of its cavity total / south. */
static inline void from_above(const double *restrict total, const double *restrict south_old,
                              const uint8_t *restrict off, double t, double *restrict north,
                              Py_ssize_t w) {
    for (Py_ssize_t j = 0; j < w; j++) north[j] = message(total[j] / south_old[j], t);
    if (off != NULL) silence(off, north, w);
}

/* Row i's new south messages: what row i + 1 (its total, its still old north messages
   and inactive flags) sends north; row i's old south messages go into keep, for row
   i + 1's from_above. */
static inline void from_below(const double *restrict total, const double *restrict north_below,
                              const uint8_t *restrict off, double t, double *restrict south,
                              double *restrict keep, Py_ssize_t w) {
    for (Py_ssize_t j = 0; j < w; j++) {
        keep[j] = south[j];
        south[j] = message(total[j] / north_below[j], t);
    }
    if (off != NULL) silence(off, south, w);
}

/* A row's new west and east messages, in place: cell j - 1 sends east what arrives at
   cell j from the west, and cell j sends west what arrives at j - 1 from the east (each
   iteration reads the old messages it replaces before it writes them). */
static inline void sideways(const double *restrict total, const uint8_t *restrict off, double t,
                            double *restrict west, double *restrict east, Py_ssize_t w) {
    for (Py_ssize_t j = 1; j < w; j++) {
        double to_east = message(total[j - 1] / east[j - 1], t);
        double to_west = message(total[j] / west[j], t);
        west[j] = to_east;
        east[j - 1] = to_west;
    }
    if (off != NULL && w > 1) {
        silence(off, west + 1, w - 1);
        silence(off + 1, east, w - 1);
    }
}

/* A row's marginals before the first sweep, x / (x + 1) of the total x (into q). */
static inline void first_marginals_row(const double *restrict total, double *restrict q,
                                       Py_ssize_t w) {
    for (Py_ssize_t j = 0; j < w; j++) q[j] = total[j] / (total[j] + 1.0);
}

/* The bits of a double that is not negative: their order as integers is the numbers'
   order, with NaN (its sign cleared) above infinity; integer maxima vectorise where
   the comparison of doubles does not (it must skip NaN). */
#define INF_BITS 0x7FF0000000000000ull
static inline uint64_t bits_of(double x) {
    uint64_t b;
    memcpy(&b, &x, sizeof b);
    return b;
}
static inline double of_bits(uint64_t b) {
    double x;
    memcpy(&x, &b, sizeof x);
    return x;
}

/* A row's new marginals x / (x + 1) of x = odds * north * south * west * east (in that
   order) into q, and how far each moved into moves; returns the bits of the largest
   move (above INF_BITS if one is NaN). (Without restrict arguments GCC would need more
   run-time alias checks than it makes, and leave it scalar.) */
static inline uint64_t marginal_row(const double *restrict o, const double *restrict mn,
                                    const double *restrict ms, const double *restrict mw,
                                    const double *restrict me, double *restrict q,
                                    double *restrict moves, Py_ssize_t w) {
    uint64_t top = 0;
    for (Py_ssize_t j = 0; j < w; j++) {
        double x = o[j] * mn[j];
        x *= ms[j];
        x *= mw[j];
        x *= me[j];
        double pn = x / (x + 1.0);
        double d = fabs(pn - q[j]);
        moves[j] = d;
        q[j] = pn;
        uint64_t b = bits_of(d);
        top = b > top ? b : top;
    }
    return top;
}

/* One iteration of crf.loopy_bp's general loop over the box r0:r1, c0:c1 of a
   window: the synchronous (Jacobi) sweep of crf._sweep on the messages, the new
   marginals into p, the largest change; `moved` gets the bounding box of the cells
   that moved by more than tol (r0 = -1: none). Message plane d's row r starts at
   plane[d] + r * sr (bytes), its cells contiguous. One pass over the rows, in place:
   every new message is made from old ones only, as in the sweep, so row i keeps the
   totals of rows i - 1, i and i + 1 and row i - 1's old south messages. `work` holds
   6 box rows; any[r] says whether row r of the window has an inactive cell. */
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
static double lbp_box(const double *odds, char *const plane[4], Py_ssize_t sr, double *p,
                      const uint8_t *inactive, const uint8_t *any, Py_ssize_t cols,
                      Py_ssize_t r0, Py_ssize_t r1, Py_ssize_t c0, Py_ssize_t c1, double t,
                      double tol, double *work, Py_ssize_t moved[4]) {
#define ROW(d, r) ((double *)(plane[d] + (r) * sr) + c0)
#define OFF(r) (inactive != NULL && any[r] ? inactive + (r) * cols + c0 : NULL)
    Py_ssize_t h = r1 - r0, w = c1 - c0;
    double *total[3] = {work, work + w, work + 2 * w}; /* rows i - 1, i, i + 1 */
    double *keep = work + 3 * w, *kept = work + 4 * w, *diff = work + 5 * w;
    moved[0] = -1;
    if (h <= 0 || w <= 0) return 0.0;
    total_row(odds + r0 * cols + c0, ROW(0, r0), ROW(1, r0), ROW(2, r0), ROW(3, r0), total[1], w);
    uint64_t residual = 0; /* the bits of the largest move, NaN above INF_BITS */
    for (Py_ssize_t i = 0; i < h; i++) {
        Py_ssize_t r = r0 + i;
        double *north = ROW(0, r), *south = ROW(1, r), *west = ROW(2, r), *east = ROW(3, r);
        if (i < h - 1) { /* row i + 1's total, while its messages are old */
            total_row(odds + (r + 1) * cols + c0, ROW(0, r + 1), ROW(1, r + 1), ROW(2, r + 1),
                      ROW(3, r + 1), total[2], w);
        }
        if (i > 0) from_above(total[0], kept, OFF(r - 1), t, north, w);
        if (i < h - 1) from_below(total[2], ROW(0, r + 1), OFF(r + 1), t, south, keep, w);
        sideways(total[1], OFF(r), t, west, east, w);
        uint64_t top = marginal_row(odds + r * cols + c0, north, south, west, east,
                                    p + r * cols + c0, diff, w);
        residual = top > residual ? top : residual;
        Py_ssize_t first = 0, last = w - 1; /* the row's first and last cells that moved */
        if (top > INF_BITS || of_bits(top) > tol) { /* by more than tol (NaN does not) */
            while (first < w && !(diff[first] > tol)) first++;
            while (last > first && !(diff[last] > tol)) last--;
        } else {
            first = w;
        }
        if (first < w) {
            if (moved[0] < 0) {
                moved[0] = i;
                moved[2] = first;
                moved[3] = last;
            }
            moved[1] = i;
            if (first < moved[2]) moved[2] = first;
            if (last > moved[3]) moved[3] = last;
        }
        double *spent = total[0]; /* roll the totals and the kept row down one row */
        total[0] = total[1];
        total[1] = total[2];
        total[2] = spent;
        double *swap = kept;
        kept = keep;
        keep = swap;
    }
    return residual > INF_BITS ? NAN : of_bits(residual);
#undef OFF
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
                       uint8_t *any, int *converged, Py_ssize_t *iterations, Py_ssize_t *swept) {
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
        if (inactive != NULL) { /* whether lbp_box must silence cells of the row */
            uint8_t some = 0;
            for (Py_ssize_t j = 0; j < cols; j++) some |= inactive[r * cols + j];
            any[r] = some != 0;
        }
    }
    while (*iterations < max_iterations) {
        residual = lbp_box(odds, plane, sr, p, inactive, any, cols, r0, r1, c0, c1, t, tol, work,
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
    /* lbp_box's 6 rows, and a flag a row (lbp_loop's any) after them */
    work = PyMem_Malloc((size_t)(6 * cols + 1) * sizeof(double) + (size_t)rows);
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
                        max_iterations, margin, work, (uint8_t *)(work + 6 * cols + 1),
                        &converged, &iterations, &swept);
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
