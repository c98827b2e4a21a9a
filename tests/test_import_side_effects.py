"""Importing any module of the product changes nothing in the process.

Checked in a fresh interpreter (the test session itself sets MAVLINK20 for its own
pymavlink use): no environment variable set, no matplotlib backend chosen, no signal
handler installed, no logging handler added, nothing printed.
"""

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("autonomy", "lattice_sim", "mavlink_bridge", "missions")
DEPENDENCIES = (
    "numpy",
    "scipy.ndimage",
    "cv2",
    "matplotlib.figure",
    "PIL.Image",
    "pymap3d",
    "pymavlink.mavutil",
    "pymavlink.dialects.v20.ardupilotmega",
    "mavsdk.asyncio",
    "tomli_w",
    "tqdm",
)

PROBE = """
import importlib, json, logging, os, pkgutil, signal, sys
# Third-party packages have import-time habits of their own (pymavlink sets
# MAVLINK_DIALECT, MAVSDK and OpenCV touch LD_LIBRARY_PATH): import them first, so
# that only what our modules do is measured.
for dependency in DEPENDENCIES:
    importlib.import_module(dependency)
env = dict(os.environ)
handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
root = list(logging.getLogger().handlers)
names = []
for package in PACKAGES:
    mod = importlib.import_module(package)
    names.append(package)
    for info in pkgutil.walk_packages(mod.__path__, package + "."):
        importlib.import_module(info.name)
        names.append(info.name)
import matplotlib
print(json.dumps({
    "modules": names,
    "env_added": sorted(set(os.environ) - set(env)),
    "env_changed": sorted(k for k in env if os.environ.get(k) != env[k]),
    "signals_changed": [int(s) for s, h in handlers.items() if signal.getsignal(s) is not h],
    "logging_handlers_added": len(logging.getLogger().handlers) - len(root),
    "backend_forced": "MPLBACKEND" in os.environ or matplotlib.rcParams._get("backend")
        is not matplotlib.rcsetup._auto_backend_sentinel,
}))
"""


def test_importing_every_module_has_no_side_effects():
    env = {
        k: v for k, v in __import__("os").environ.items() if k not in ("MAVLINK20", "MPLBACKEND")
    }
    code = f"PACKAGES = {PACKAGES!r}\nDEPENDENCIES = {DEPENDENCIES!r}\n" + PROBE
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=env, timeout=120
    )
    assert res.returncode == 0, res.stderr
    *printed, last = res.stdout.strip().splitlines()
    facts = json.loads(last)
    assert printed == [] and res.stderr == ""
    assert len(facts["modules"]) > 30
    assert facts["env_added"] == [] and facts["env_changed"] == []
    assert facts["signals_changed"] == []
    assert facts["logging_handlers_added"] == 0
    assert facts["backend_forced"] is False
