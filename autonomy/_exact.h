/* What the files of autonomy._exact share: numpy's clip, and the kernels of
   _exact_lbp.c, _exact_fuse.c and _exact_record.c that _exact.c's module lists. */
#ifndef UAVSENSE_EXACT_H
#define UAVSENSE_EXACT_H
#include <Python.h>

/* np.maximum then np.minimum: NaN goes through, as numpy's. */
static inline double clip(double x, double lo, double hi) {
    double m = x < lo ? lo : x;
    return m > hi ? hi : m;
}

/* The LBP kernels of _exact_lbp.c, in _exact.c's module (hidden: not the .so's API). */
__attribute__((visibility("hidden"))) PyObject *exact_reference_sweep(PyObject *self,
                                                                     PyObject *args);
__attribute__((visibility("hidden"))) PyObject *exact_lbp_solve(PyObject *self, PyObject *args);
/* The whole-map fusions of _exact_fuse.c, in the same module. */
__attribute__((visibility("hidden"))) PyObject *exact_fuse_scalar(PyObject *self,
                                                                 PyObject *args);
__attribute__((visibility("hidden"))) PyObject *exact_fuse_box(PyObject *self, PyObject *args);
/* The recording's kernels of _exact_record.c, in the same module. */
__attribute__((visibility("hidden"))) PyObject *exact_byte_changes(PyObject *self,
                                                                  PyObject *args);
__attribute__((visibility("hidden"))) PyObject *exact_ring_records(PyObject *self,
                                                                  PyObject *args);
#endif
