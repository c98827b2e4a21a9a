"""mavlink_bridge knows nothing of beliefs (it imports neither autonomy, lattice_sim nor
missions), its modules import each other without a circle, and importing them changes
nothing in the process."""

import ast
import os
import subprocess
import sys
from pathlib import Path

import mavlink_bridge

FORBIDDEN = {"autonomy", "lattice_sim", "missions"}
PACKAGE = Path(mavlink_bridge.__file__).parent


def test_mavlink_bridge_does_not_import_the_brain_or_the_world(imports_of):
    modules = sorted(PACKAGE.rglob("*.py"))
    assert len(modules) >= 2
    assert {p.name: imports_of(p) & FORBIDDEN for p in modules} == {p.name: set() for p in modules}


def _name(path: Path) -> str:
    """``logs.tlog`` for ``mavlink_bridge/logs/tlog.py``, ``logs`` for its package."""
    parts = path.relative_to(PACKAGE).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts) or "__init__"


def _bridge_imports_at_import_time(path: Path) -> set[str]:
    """The bridge modules ``path`` imports when it is imported (top-level statements;
    imports inside functions run later, if at all), as :func:`_name` names them."""
    names = set()
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.ImportFrom) and node.module == "mavlink_bridge":
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith("mavlink_bridge."):
            names.add(node.module.removeprefix("mavlink_bridge."))
        elif isinstance(node, ast.Import):
            names |= {
                a.name.removeprefix("mavlink_bridge.")
                for a in node.names
                if a.name.startswith("mavlink_bridge.")
            }
    return names


def test_the_modules_import_each_other_without_a_circle():
    graph = {_name(p): _bridge_imports_at_import_time(p) for p in PACKAGE.rglob("*.py")}
    assert "vehicle" in graph["pymavlink_backend"] and "vehicle" in graph["mavsdk_backend"]
    assert {"pymavlink_backend", "mavsdk_backend"} <= graph["connect"]
    assert {"logs.tlog", "logs.markers"} <= graph["link"] and "logs" in graph["logs.track"]
    assert [m for m, deps in graph.items() if "connect" in deps] == []
    done: set[str] = set()

    def visit(module: str, path: tuple[str, ...]) -> None:
        assert module not in path, " -> ".join((*path, module))
        if module not in done:
            for dep in graph[module]:
                visit(dep, (*path, module))
            done.add(module)

    for module in graph:
        visit(module, ())
    assert done == set(graph)


def test_importing_every_module_changes_nothing_in_the_process():
    modules = sorted(
        f"mavlink_bridge.{_name(p)}" for p in PACKAGE.rglob("*.py") if _name(p) != "__init__"
    )
    script = (
        "import os, sys\n"
        f"for name in {modules!r}:\n"
        "    __import__(name)\n"
        "from pymavlink import mavutil\n"
        "import mavsdk.logging\n"
        "print(os.environ.get('MAVLINK20'), mavutil.mavlink.__name__,\n"
        "      mavsdk.logging._log_callback_ref is None)\n"
    )
    env = {k: v for k, v in os.environ.items() if k != "MAVLINK20"}
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env,
                         timeout=60)  # fmt: skip
    assert res.returncode == 0, res.stderr
    # No MAVLINK20, pymavlink's own default dialect, MAVSDK's log not taken over.
    assert res.stdout.split() == ["None", "pymavlink.dialects.v10.all", "True"], res.stdout
    assert res.stderr == ""
