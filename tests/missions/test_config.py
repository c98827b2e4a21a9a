import tomllib
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from missions.config import (
    SCHEMA,
    MissionConfig,
    MissionError,
    apply_overrides,
    dumps_toml,
    load_mission,
    parse_mission,
)

CONFIGS = Path(__file__).parents[2] / "missions" / "configs"


@pytest.mark.parametrize("path", sorted(CONFIGS.glob("*.toml")), ids=lambda p: p.name)
def test_every_shipped_mission_file_loads_and_round_trips(path):
    cfg = load_mission(path)
    again = parse_mission(tomllib.loads(dumps_toml(cfg)))
    assert again == cfg


def test_paper_settings_exist_with_their_field_of_view():
    for name, terrain, fov in (
        ("synthetic-30", "synthetic", 30),
        ("real-30", "image", 30),
        ("real-46", "image", 46),
    ):
        cfg = load_mission(CONFIGS / f"table1-{name}.toml")
        assert (cfg.field.terrain, cfg.sensor.fov_deg, cfg.mission.steps) == (terrain, fov, 300)
        for kind in ("ig", "random", "sweep"):
            assert (
                load_mission(CONFIGS / f"table1-{name}.toml", [f"planner.kind={kind}"]).planner.kind
                == kind
            )


def test_defaults_are_the_spec_defaults():
    cfg = parse_mission({})
    assert cfg == MissionConfig()
    assert (cfg.mission.steps, cfg.field.size_m, cfg.field.cells) == (300, 50.0, 400)
    assert (cfg.lattice.horizontal, cfg.lattice.levels, cfg.sensor.fov_deg) == (17, 6, 30.0)
    assert (cfg.sensor.a, cfg.sensor.b, cfg.mapping.iterations) == (1.0, 0.015, 1)


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"sensor": {"fov_deg": -30}}, "sensor.fov_deg = -30.0: must be a number in (0, 180)"),
        ({"sensor": {"fov": 30}}, "sensor.fov: unknown key"),
        ({"sensors": {}}, "[sensors]: unknown section"),
        ({"mapping": {"lbp": "full"}}, "one of 'reference', 'evidence', 'none'"),
        ({"mission": {"steps": "many"}}, "mission.steps = 'many': must be an integer"),
        ({"mission": {"steps": 2.5}}, "mission.steps = 2.5"),
        ({"team": {"masked": 1}}, "team.masked = 1: must be true or false"),
        ({"field": {"terrain": "image"}}, "field.image = ''"),
        ({"field": {"terrain": "image", "image": "nowhere.tif"}}, "no such file"),
        ({"sensor": {"error_rates": [0.1, 0.2]}}, "one rate per lattice level (6)"),
        ({"team": {"start_level": 6}}, "below lattice.levels"),
    ],
)
def test_bad_values_name_the_key_the_value_and_what_is_allowed(data, message):
    with pytest.raises(MissionError) as info:
        parse_mission(data)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_overrides_parse_toml_values_and_bare_words():
    data = apply_overrides(
        {"sensor": {"fov_deg": 30}},
        [
            "sensor.fov_deg=46",
            "planner.kind=sweep",
            "team.masked=true",
            "sensor.error_rates=[0.1, 0.2]",
            'mission.name="x y"',
        ],
    )
    assert data["sensor"] == {"fov_deg": 46, "error_rates": [0.1, 0.2]}
    assert data["planner"] == {"kind": "sweep"}
    assert data["team"] == {"masked": True}
    assert data["mission"] == {"name": "x y"}
    with pytest.raises(MissionError, match=r"section\.key=value"):
        apply_overrides({}, ["fov_deg=3"])


def test_image_paths_resolve_against_the_mission_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "m.npy").write_bytes(b"")
    mission = tmp_path / "sub" / "mission.toml"
    mission.write_text('[field]\nterrain = "mask"\nimage = "m.npy"\n')
    cfg = load_mission(mission)
    assert Path(cfg.field.image) == (tmp_path / "sub" / "m.npy").resolve()


def test_unreadable_or_invalid_files(tmp_path):
    with pytest.raises(MissionError, match="not found"):
        load_mission(tmp_path / "none.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[mission\nsteps = 3")
    with pytest.raises(MissionError, match="not valid TOML"):
        load_mission(bad)


_values = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8),
    st.lists(st.floats(-1, 2), max_size=7),
)


@settings(max_examples=300, deadline=None)
@given(
    st.dictionaries(
        st.sampled_from(sorted(SCHEMA)),
        st.dictionaries(
            st.sampled_from(sorted({k for t in SCHEMA.values() for k in t})), _values, max_size=4
        ),
        max_size=3,
    )
)
def test_hostile_mission_tables_give_a_config_or_a_mission_error(data):
    try:
        cfg = parse_mission(
            {s: {k: v for k, v in t.items() if v is not None} for s, t in data.items()}
        )
    except MissionError as exc:
        assert "\n" not in str(exc) and str(exc)
    else:
        assert isinstance(cfg, MissionConfig)
        assert parse_mission(tomllib.loads(dumps_toml(cfg))) == cfg


def test_each_key_is_declared_once_with_help_and_the_core_sections_are_core_types():
    from autonomy.lattice import Lattice
    from autonomy.mapping import MappingConfig
    from autonomy.sensor import SensorModel

    cfg = parse_mission(
        {
            "field": {"size_m": 80.0, "cells": 160},
            "lattice": {"levels": 4},
            "sensor": {"error_rates": [0.1, 0.2, 0.3, 0.4]},
        }
    )
    assert isinstance(cfg.lattice, Lattice) and isinstance(cfg.sensor, SensorModel)
    assert isinstance(cfg.mapping, MappingConfig)
    # What other sections determine is filled in: the lattice's field, the sensor's
    # level altitudes (the tables are per level).
    assert (cfg.lattice.field.size_m, cfg.lattice.field.cells) == (80.0, 160)
    assert cfg.sensor.level_altitudes_m == tuple(cfg.lattice.altitudes_m())
    assert cfg.sensor.rates(cfg.lattice.altitude_m(2)) == (0.3, 0.3)
    # Every key has a line of help, and every number a bound; derived fields are no keys.
    for section, keys in SCHEMA.items():
        for key, spec in keys.items():
            assert spec.help, f"{section}.{key} has no help"
            if spec.kind in (int, float, "floats"):
                assert spec.lo is not None or spec.hi is not None, f"{section}.{key}"
    # A key that feeds a core setting is that setting's declaration, not a copy.
    from autonomy.comm import CommGraph
    from autonomy.fusion import FusionParams
    from autonomy.lattice import Field
    from autonomy.params import settings_of
    from autonomy.team import Rounds, Sharing

    fed = {
        ("field", "size_m"): (Field, "size_m"),
        ("field", "cells"): (Field, "cells"),
        ("team", "comm_metric"): (CommGraph, "metric"),
        ("team", "comm_range_m"): (CommGraph, "range_m"),
        ("team", "comm_range_steps"): (CommGraph, "range_steps"),
        ("team", "sharing"): (Sharing, "mode"),
        ("team", "fusion"): (Sharing, "rule"),
        ("team", "masked"): (Sharing, "masked"),
        ("team", "fusion_alpha"): (FusionParams, "alpha"),
        ("team", "fusion_consensus_eps"): (FusionParams, "consensus_rate"),
        ("team", "fusion_omega"): (FusionParams, "omega"),
        ("team", "fusion_clip"): (FusionParams, "eps"),
        ("team", "schedule"): (Rounds, "schedule"),
    }
    for (section, key), (core, name) in fed.items():
        assert SCHEMA[section][key] is dict(settings_of(core))[name], f"{section}.{key}"
    assert "field" not in SCHEMA["lattice"] and "level_altitudes_m" not in SCHEMA["sensor"]
    # The resolved file writes keys, not derived fields, and reads back the same.
    text = dumps_toml(cfg, header="as run")
    assert text.startswith("# as run\n") and "level_altitudes_m" not in text
    assert parse_mission(tomllib.loads(text)) == cfg


def test_overrides_may_be_values_not_toml_text():
    cfg = parse_mission(
        apply_overrides({}, [("vehicle.connect", "udpin://0.0.0.0:14540"), ("sensor.fov_deg", 46)])
    )
    assert cfg.vehicle.connect == "udpin://0.0.0.0:14540" and cfg.sensor.fov_deg == 46.0
    # A value with TOML's quote characters stays what it is.
    odd = parse_mission(apply_overrides({}, [("mission.name", 'it\'s "odd"')]))
    assert odd.mission.name == 'it\'s "odd"'
    assert parse_mission(tomllib.loads(dumps_toml(odd))) == odd


def test_a_config_built_in_code_derives_what_sections_determine():
    from dataclasses import replace

    from missions.build import build_world
    from missions.sections import FieldSection

    cfg = MissionConfig(field=FieldSection(size_m=80.0, cells=80))
    assert (cfg.lattice.field.size_m, cfg.lattice.field.cells) == (80.0, 80)
    assert cfg.sensor.level_altitudes_m == tuple(cfg.lattice.altitudes_m())
    world = build_world(cfg)
    assert world.terrain.shape == world.team.agents[0].mapper.belief.shape == (80, 80)
    again = replace(cfg, field=FieldSection(cells=40))
    assert again.lattice.field.cells == 40 and again == parse_mission({"field": {"cells": 40}})


def test_settings_keep_their_type():
    from autonomy.lattice import Lattice
    from autonomy.params import InvalidSetting

    assert type(Lattice(horizontal=17.0).horizontal) is int  # a float index never escapes
    with pytest.raises(InvalidSetting, match=r"horizontal = 17\.5: must be an integer"):
        Lattice(horizontal=17.5)
    cfg = parse_mission({"sensor": {"error_rates": [0.1, 0.1, 0.2, 0.2, 0.3, 0.3]}})
    assert cfg.sensor.error_rates == (0.1, 0.1, 0.2, 0.2, 0.3, 0.3)


def test_the_resolved_config_lists_unset_optional_keys_as_comments():
    text = dumps_toml(parse_mission({}), header="as run")
    assert "# image_gsd_m = (unset)" in text and "# sweep_level = (unset)" in text
    assert "# error_rates = (unset)" in text
    assert parse_mission(tomllib.loads(text)) == parse_mission({})
