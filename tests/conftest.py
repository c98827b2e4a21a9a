"""Fixtures every test package shares.

pymavlink's ``mavutil`` decides between MAVLink 1 and 2 when it is first imported, from
the ``MAVLINK20`` environment variable; the product sets it only when it opens a
connection (``mavlink_bridge.dialect``). Test modules use pymavlink directly at import,
so the variable is set here, before any of them is collected.
"""

from __future__ import annotations

import ast
import os
import platform
import shutil
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")

ROOT = Path(__file__).resolve().parents[1]

KERNELS_BUILT_HERE = sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64")
"""Whether setup.py builds the compiled kernels here: there a missing kernel fails
the tests that compare it with numpy, it is not skipped."""
needs_kernel = pytest.mark.skipif(not KERNELS_BUILT_HERE, reason="compiled only on Linux x86-64")

RUN_FILES = frozenset(
    {
        "config.resolved.toml",
        "metrics.csv",
        "trajectory.csv",
        "summary.json",
        "belief_final.npz",
        "belief_steps.bin",
        "belief_final.png",
        "ground_truth.png",
        "entropy.png",
        "mse.png",
        "altitude.png",
        "coverage.png",
        "trajectory3d.png",
    }
)


LOGS = ROOT / "tests" / "data" / "logs"


@pytest.fixture(scope="session")
def shipped_log() -> Callable[[str], Path]:
    """``shipped_log(name)``: the path of a real flight log in ``tests/data/logs``."""

    def path(name: str) -> Path:
        p = LOGS / name
        assert p.is_file(), f"no shipped log {name} (tests/data/logs/README.md lists them)"
        return p

    return path


@pytest.fixture
def free_udp_port() -> Callable[[], int]:
    """A function that returns a UDP port on loopback that nobody holds right now."""
    from missions.stubs import free_udp_port as free

    return free


def _module_imports(path: Path) -> set[str]:
    """The full module names a Python file imports (absolute imports only)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def _imports(path: Path) -> set[str]:
    return {name.split(".")[0] for name in _module_imports(path)}


@pytest.fixture
def imports_of() -> Callable[[Path], set[str]]:
    """The top-level package names a Python file imports (absolute imports only)."""
    return _imports


@pytest.fixture
def modules_imported_by() -> Callable[[Path], set[str]]:
    """The full module names a Python file imports (absolute imports only)."""
    return _module_imports


@pytest.fixture(scope="session")
def run_files() -> frozenset[str]:
    """The files every ``uavsense sim`` run folder holds (with plots)."""
    return RUN_FILES


def _uavsense(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    exe = shutil.which("uavsense")
    cmd = [exe] if exe else [sys.executable, "-m", "missions.cli"]
    return subprocess.run([*cmd, *args], capture_output=True, text=True, timeout=120, cwd=cwd)


@pytest.fixture(scope="session")
def uavsense() -> Callable[..., subprocess.CompletedProcess[str]]:
    """Run the installed ``uavsense`` console script: ``uavsense("sim", path, ...)``."""
    return _uavsense
