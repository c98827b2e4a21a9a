/* Argument checks shared by the kernels of _refresh.c and _exact.c: a bad call raises
   ValueError naming the kernel and the argument, never reads beyond a buffer. */
#ifndef UAVSENSE_BUFFERS_H
#define UAVSENSE_BUFFERS_H
#include <Python.h>

/* Whether `buf` holds `cells` items of `itemsize` bytes (else ValueError). */
static inline int holds(Py_buffer *buf, const char *kernel, const char *name, Py_ssize_t cells,
                 Py_ssize_t itemsize) {
    if (buf->len < cells * itemsize) {
        PyErr_Format(PyExc_ValueError, "%s: %s holds %zd bytes, %zd are needed", kernel, name,
                     buf->len, cells * itemsize);
        return 0;
    }
    return 1;
}

/* Whether rows r0:r1, columns c0:c1 lie in a map `cols` wide (else ValueError). */
static inline int box_inside(const char *kernel, Py_ssize_t cols, Py_ssize_t r0, Py_ssize_t r1,
                      Py_ssize_t c0, Py_ssize_t c1) {
    if (cols <= 0 || r0 < 0 || c0 < 0 || r1 < r0 || c1 < c0 || c1 > cols) {
        PyErr_Format(PyExc_ValueError, "%s: the box is outside the map", kernel);
        return 0;
    }
    return 1;
}
#endif
