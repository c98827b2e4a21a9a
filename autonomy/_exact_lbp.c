/* autonomy._exact's LBP kernels (the module is _exact.c; this file's header comment
   is there): the reference refinement's sweep and the general LBP loop of evidence
   mode, with numpy's numbers to the bit. */
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_buffers.h"
#include "_exact.h"
#include <math.h>
#include <stdint.h>
#include <string.h>

/* crf._message: (x + t) / (t x + 1), as num = x + t; den = x t; den += 1; num / den. */
static inline double message(double x, double t) {
    double den = x * t;
    den += 1.0;
    return (x + t) / den;
}

/* loopy_bp's node odds from a belief: u / (1 - u), clipped. */
static inline double odds_of(double u, double lo, double hi) { return clip(u / (1.0 - u), lo, hi); }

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

PyObject *exact_reference_sweep(PyObject *self, PyObject *args) {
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

/* Row i of the box has a cell that moved by more than tol (or a NaN move): grow the
   box of moved cells, `moved` (r0 = -1: none yet), by its first and last such cells
   (a NaN is not more than tol). */
static inline void note_moved(const double *diff, Py_ssize_t w, double tol, Py_ssize_t i,
                              Py_ssize_t moved[4]) {
    Py_ssize_t first = 0, last = w - 1;
    while (first < w && !(diff[first] > tol)) first++;
    if (first == w) return; /* only NaN moves */
    while (!(diff[last] > tol)) last--;
    if (moved[0] < 0) {
        moved[0] = i;
        moved[2] = first;
        moved[3] = last;
    }
    moved[1] = i;
    if (first < moved[2]) moved[2] = first;
    if (last > moved[3]) moved[3] = last;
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
        if (top > INF_BITS || of_bits(top) > tol) note_moved(diff, w, tol, i, moved);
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

PyObject *exact_lbp_solve(PyObject *self, PyObject *args) {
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
