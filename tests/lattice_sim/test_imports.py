"""lattice_sim is the world: it may use the brain's models, never the bridge or missions.

The one exception is the MAVLink vocabulary the stub vehicle shares with the bridge,
so that both ends of a link encode modes, pick the protocol version and sign the same
way: ``mavlink_bridge.modes``, ``mavlink_bridge.dialect`` and ``mavlink_bridge.signing``,
which import nothing of the bridge but each other.
"""

from pathlib import Path

import lattice_sim
import mavlink_bridge

SHARED_WITH_THE_BRIDGE = {
    "mavlink_bridge.modes",
    "mavlink_bridge.dialect",
    "mavlink_bridge.signing",
}


def test_lattice_sim_imports_neither_missions_nor_the_bridge(modules_imported_by):
    modules = sorted(Path(lattice_sim.__file__).parent.rglob("*.py"))
    assert len(modules) >= 6
    offenders = {}
    for path in modules:
        names = modules_imported_by(path)
        bad = {
            n
            for n in names
            if n.split(".")[0] == "missions"
            or (n.split(".")[0] == "mavlink_bridge" and n not in SHARED_WITH_THE_BRIDGE)
        }
        if bad:
            offenders[str(path.relative_to(path.parents[1]))] = bad
    assert offenders == {}


def test_the_shared_vocabulary_imports_nothing_of_the_bridge(modules_imported_by):
    bridge = Path(mavlink_bridge.__file__).parent
    for name in SHARED_WITH_THE_BRIDGE:
        path = bridge / (name.split(".")[1] + ".py")
        bridge_imports = {n for n in modules_imported_by(path) if n.startswith("mavlink_bridge")}
        assert bridge_imports <= SHARED_WITH_THE_BRIDGE - {name}


def test_the_checker_sees_a_forbidden_import(tmp_path, modules_imported_by):
    bad = tmp_path / "bad.py"
    bad.write_text("from mavlink_bridge.vehicle import connect\nimport missions.cli\n")
    assert modules_imported_by(bad) == {"mavlink_bridge.vehicle", "missions.cli"}
