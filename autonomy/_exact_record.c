/* The recording's kernels of autonomy._exact (missions.belief_writer,
   missions._belief_sink): a map's bytes into the shared ring, and their changes.

- ring_records: a step's changed boxes of one map, their bytes copied into the ring
  and their hand-over heads packed (Python: per box, a slice's bounds, the ring's
  room, a strided copy and a struct, about 4 us a box; here about 1 us a call and
  the copies).
- byte_changes: a recorded box, the changes of its bytes, in place, cut to the box of
  the nonzero ones (numpy: a subtraction, an addition and two reductions); the
  recording process loads the module's file on its own.
*/
#define PY_SSIZE_T_CLEAN
#include <Python.h>

#include "_buffers.h"
#include <stdint.h>
#include <string.h>

#include "_exact.h"

/* The recording process's record of a belief box (missions._belief_sink): `box` holds
   the box's bytes as the mission copied them, row after row; each becomes its change
   from what a reader holds, q - held (mod 256), and q goes into held (the whole map,
   `cols` wide). Each row's changes are OR-ed as they are made (a vector reduction):
   rows[r - r0] says whether any is nonzero. */
__attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))
static void change_rows(uint8_t *box, uint8_t *held, Py_ssize_t cols, Py_ssize_t r0,
                        Py_ssize_t r1, Py_ssize_t c0, Py_ssize_t c1, uint8_t *rows) {
    Py_ssize_t width = c1 - c0;
    for (Py_ssize_t r = r0; r < r1; r++) {
        uint8_t *restrict now = box + (r - r0) * width;
        uint8_t *restrict h = held + r * cols + c0;
        uint8_t any = 0;
        for (Py_ssize_t j = 0; j < width; j++) {
            uint8_t q = now[j];
            uint8_t d = (uint8_t)(q - h[j]);
            now[j] = d;
            any |= d;
            h[j] = q;
        }
        rows[r - r0] = any;
    }
}

/* The box within rows r0:r1, columns c0:c1 whose cells' changes are not all zero
   (empty: r0:r0, c0:c0), and its changes moved to the start of `changes`, row after
   row; the whole box, unmoved, where the cut would keep more than three quarters of
   its cells (the move would cost more than the compression saves).
   Each row moves to an earlier place (or stays), so rows in order never write over
   one still to move. */
static void tighten(uint8_t *changes, const uint8_t *rows, Py_ssize_t r0, Py_ssize_t r1,
                    Py_ssize_t c0, Py_ssize_t c1, Py_ssize_t tight[4]) {
    Py_ssize_t width = c1 - c0, first = r1, last = r0 - 1, lo = c1, hi = c0;
    for (Py_ssize_t r = r0; r < r1; r++) {
        if (!rows[r - r0]) {
            continue;
        }
        const uint8_t *row = changes + (r - r0) * width;
        Py_ssize_t a = 0, z = width - 1;
        while (!row[a]) {
            a++;
        }
        while (!row[z]) {
            z--;
        }
        first = first < r ? first : r;
        last = r;
        lo = lo < c0 + a ? lo : c0 + a;
        hi = hi > c0 + z + 1 ? hi : c0 + z + 1;
    }
    if (last < first) {
        tight[0] = tight[1] = r0, tight[2] = tight[3] = c0;
        return;
    }
    Py_ssize_t w = hi - lo;
    if (4 * w * (last + 1 - first) > 3 * width * (r1 - r0)) {
        tight[0] = r0, tight[1] = r1, tight[2] = c0, tight[3] = c1;
        return;
    }
    tight[0] = first, tight[1] = last + 1, tight[2] = lo, tight[3] = hi;
    for (Py_ssize_t r = first; r <= last; r++) {
        memmove(changes + (r - first) * w, changes + (r - r0) * width + (lo - c0), (size_t)w);
    }
}

PyObject *exact_byte_changes(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer box, held;
    Py_ssize_t cols, r0, r1, c0, c1;
    if (!PyArg_ParseTuple(args, "w*w*nnnnn", &box, &held, &cols, &r0, &r1, &c0, &c1)) {
        return NULL;
    }
    PyObject *result = NULL;
    uint8_t *rows = NULL;
    Py_ssize_t tight[4];
    if (!box_inside("byte_changes", cols, r0, r1, c0, c1)) {
        goto done;
    }
    if (!holds(&box, "byte_changes", "the box", (r1 - r0) * (c1 - c0), 1) ||
        !holds(&held, "byte_changes", "the held bytes", r1 * cols, 1)) {
        goto done;
    }
    rows = PyMem_Malloc((size_t)(r1 - r0 + 1));
    if (rows == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    Py_BEGIN_ALLOW_THREADS;
    change_rows(box.buf, held.buf, cols, r0, r1, c0, c1, rows);
    tighten(box.buf, rows, r0, r1, c0, c1, tight);
    Py_END_ALLOW_THREADS;
    result = Py_BuildValue("nnnn", tight[0], tight[1], tight[2], tight[3]);
done:
    PyMem_Free(rows);
    PyBuffer_Release(&box);
    PyBuffer_Release(&held);
    return result;
}

/* missions._belief_sink.HANDOVER, "<iiHHHHHHHHIQ": the record's head and where its
   bytes start in the ring (a test holds the two equal). */
#define HEAD_BYTES 36

static uint8_t *put(uint8_t *at, uint64_t v, int bytes) {
    for (int k = 0; k < bytes; k++) {
        at[k] = (uint8_t)(v >> (8 * k));  /* little-endian, as struct's "<" */
    }
    return at + bytes;
}

/* One box of the list: (rows, cols), two slices of step 1, bounded like numpy's
   slicing of a rows x cols map (as kernels.bounds). */
static int box_of(PyObject *item, Py_ssize_t rows, Py_ssize_t cols, Py_ssize_t b[4]) {
    if (!PyTuple_Check(item) || PyTuple_GET_SIZE(item) != 2 ||
        !PySlice_Check(PyTuple_GET_ITEM(item, 0)) || !PySlice_Check(PyTuple_GET_ITEM(item, 1))) {
        PyErr_SetString(PyExc_TypeError, "ring_records: a box is a tuple of two slices");
        return 0;
    }
    Py_ssize_t sizes[2] = {rows, cols};
    for (int k = 0; k < 2; k++) {
        Py_ssize_t start, stop, step;
        if (PySlice_Unpack(PyTuple_GET_ITEM(item, k), &start, &stop, &step) < 0) {
            return 0;
        }
        PySlice_AdjustIndices(sizes[k], &start, &stop, step);
        if (step != 1) {
            PyErr_Format(PyExc_ValueError,
                         "a changed box with steps, %R, cannot be recorded", item);
            return 0;
        }
        b[2 * k] = start;
        b[2 * k + 1] = stop > start ? stop : start;
    }
    return 1;
}

/* ring_records(ring, next, free_until, quantised, rows, cols, boxes, step, uav, f0, f1, f2,
   f3) -> (heads, next, done): what BeliefRing.fill's numpy path does (the box's place,
   its copy, HANDOVER.pack) for each box in turn, until the next finds no room before
   free_until. */
PyObject *exact_ring_records(PyObject *self, PyObject *args) {
    (void)self;
    Py_buffer ring, quantised;
    unsigned long long next, free_until;
    Py_ssize_t rows, cols, fp[4];
    int step, uav;
    PyObject *boxes;
    if (!PyArg_ParseTuple(args, "w*KKy*nnOiinnnn", &ring, &next, &free_until, &quantised, &rows,
                          &cols, &boxes, &step, &uav, &fp[0], &fp[1], &fp[2], &fp[3])) {
        return NULL;
    }
    PyObject *result = NULL, *seq = NULL;
    Py_ssize_t(*bounds)[4] = NULL;
    uint8_t *heads = NULL;
    if (rows < 0 || cols < 0 || rows > 0xFFFF || cols > 0xFFFF) {
        PyErr_Format(PyExc_ValueError, "ring_records: a map of %zd x %zd cells", rows, cols);
        goto done;
    }
    for (int k = 0; k < 4; k++) {
        if (fp[k] < 0 || fp[k] > 0xFFFF) {
            PyErr_Format(PyExc_ValueError, "ring_records: the footprint's %zd is not a u16",
                         fp[k]);
            goto done;
        }
    }
    if (!holds(&quantised, "ring_records", "the map's bytes", rows * cols, 1)) {
        goto done;
    }
    seq = PySequence_Fast(boxes, "ring_records: the boxes must be a sequence");
    if (seq == NULL) {
        goto done;
    }
    Py_ssize_t n_boxes = PySequence_Fast_GET_SIZE(seq), size = ring.len;
    bounds = PyMem_Malloc(sizeof(*bounds) * (size_t)(n_boxes ? n_boxes : 1));
    heads = PyMem_Malloc(HEAD_BYTES * (size_t)(n_boxes ? n_boxes : 1));
    if (bounds == NULL || heads == NULL) {
        PyErr_NoMemory();
        goto done;
    }
    /* Every box checked before any is copied: an error hands nothing over. */
    for (Py_ssize_t i = 0; i < n_boxes; i++) {
        Py_ssize_t *b = bounds[i];
        if (!box_of(PySequence_Fast_GET_ITEM(seq, i), rows, cols, b)) {
            goto done;
        }
        if (2 * (b[1] - b[0]) * (b[3] - b[2]) > size) {
            PyErr_Format(PyExc_ValueError, "%zd bytes: at most half the ring's %zd at a time",
                         (b[1] - b[0]) * (b[3] - b[2]), size);
            goto done;
        }
    }
    Py_ssize_t done_boxes = 0;
    uint8_t *out = heads;
    const uint8_t *q = quantised.buf;
    uint8_t *room = ring.buf;
    for (; done_boxes < n_boxes; done_boxes++) {
        const Py_ssize_t *b = bounds[done_boxes];
        Py_ssize_t width = b[3] - b[2], n = (b[1] - b[0]) * width;
        unsigned long long start = 0;
        if (n) {
            start = next;
            unsigned long long at = start % (unsigned long long)size;
            if (at + (unsigned long long)n > (unsigned long long)size) {
                start += (unsigned long long)size - at;  /* from the ring's beginning */
                at = 0;
            }
            if (start + (unsigned long long)n > free_until) {
                break;  /* no room until the recording process consumes more */
            }
            if (width == cols) {  /* whole rows: one block */
                memcpy(room + at, q + b[0] * cols, (size_t)n);
            } else {
                for (Py_ssize_t r = b[0]; r < b[1]; r++) {
                    memcpy(room + at + (unsigned long long)((r - b[0]) * width),
                           q + r * cols + b[2], (size_t)width);
                }
            }
            next = start + (unsigned long long)n;
        }
        out = put(out, (uint32_t)step, 4);
        out = put(out, (uint32_t)uav, 4);
        for (int k = 0; k < 4; k++) {
            out = put(out, (uint64_t)b[k], 2);
        }
        for (int k = 0; k < 4; k++) {
            out = put(out, (uint64_t)fp[k], 2);
        }
        out = put(out, (uint64_t)n, 4);
        out = put(out, start, 8);
    }
    result = Py_BuildValue("y#Kn", (const char *)heads, (Py_ssize_t)(out - heads), next,
                           done_boxes);
done:
    PyMem_Free(bounds);
    PyMem_Free(heads);
    Py_XDECREF(seq);
    PyBuffer_Release(&ring);
    PyBuffer_Release(&quantised);
    return result;
}
