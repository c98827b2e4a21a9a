"""The compiled part of the build (everything else is in pyproject.toml).

Two optional C extensions (``autonomy/kernels.py`` says what they do), built on Linux
x86-64 only: the metric refresh pays through glibc's vector logarithms, and where
those are missing C's scalar ones are slower than numpy's. A failed build is not an
error: numpy then does the same work.
"""

import platform
import sys

from setuptools import Extension, setup


def _extensions() -> list[Extension]:
    if not sys.platform.startswith("linux") or platform.machine() not in ("x86_64", "AMD64"):
        return []
    refresh = Extension(
        "autonomy._refresh",
        ["autonomy/_refresh.c"],
        depends=["autonomy/_buffers.h"],
        # -ffast-math lets GCC vectorise logf and log1pf through glibc's libmvec (its
        # <math.h> declares their vector variants only then).
        extra_compile_args=["-O3", "-ffast-math", "-std=c11"],
        libraries=["m"],
        optional=True,
    )
    exact = Extension(
        "autonomy._exact",
        [
            "autonomy/_exact.c",
            "autonomy/_exact_lbp.c",
            "autonomy/_exact_fuse.c",
            "autonomy/_exact_record.c",
        ],
        depends=["autonomy/_buffers.h", "autonomy/_exact.h"],
        # numpy's arithmetic to the bit: IEEE double, no fused multiply-adds.
        extra_compile_args=["-O3", "-std=c11", "-ffp-contract=off", "-fno-fast-math"],
        libraries=["m"],
        optional=True,
    )
    return [refresh, exact]


setup(ext_modules=_extensions())
