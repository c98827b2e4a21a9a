"""autonomy/ is pure: it imports numpy, scipy, the standard library and itself only."""

import sys
from pathlib import Path

import autonomy

ALLOWED_THIRD_PARTY = {"numpy", "scipy"}
PACKAGE_DIR = Path(autonomy.__file__).parent


def test_every_module_imports_only_numpy_scipy_stdlib_and_autonomy(imports_of):
    modules = sorted(PACKAGE_DIR.rglob("*.py"))
    assert len(modules) >= 8
    offenders = {}
    for path in modules:
        bad = {
            n
            for n in imports_of(path)
            if n not in ALLOWED_THIRD_PARTY and n != "autonomy" and n not in sys.stdlib_module_names
        }
        if bad:
            offenders[path.name] = bad
    assert offenders == {}


def test_the_checker_sees_a_forbidden_import(tmp_path, imports_of):
    bad = tmp_path / "bad.py"
    bad.write_text("import cv2\nfrom lattice_sim import camera\nimport numpy as np\n")
    assert imports_of(bad) == {"cv2", "lattice_sim", "numpy"}


def test_no_io_clock_or_async_modules_in_autonomy(imports_of):
    forbidden = {"time", "asyncio", "socket", "os", "io", "pathlib", "threading"}
    for path in PACKAGE_DIR.rglob("*.py"):
        assert not (imports_of(path) & forbidden), path.name
