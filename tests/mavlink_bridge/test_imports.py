"""mavlink_bridge knows nothing of beliefs: it imports neither autonomy nor lattice_sim."""

from pathlib import Path

import mavlink_bridge

FORBIDDEN = {"autonomy", "lattice_sim", "missions"}


def test_mavlink_bridge_does_not_import_the_brain_or_the_world(imports_of):
    modules = sorted(Path(mavlink_bridge.__file__).parent.rglob("*.py"))
    assert len(modules) >= 2
    assert {p.name: imports_of(p) & FORBIDDEN for p in modules} == {p.name: set() for p in modules}
