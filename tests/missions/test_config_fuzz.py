"""Fuzzing the mission loader: any tables, any values, any mangled file give either a
mission or the one-line MissionError that names the place — never another exception.
Budget: :mod:`tests.fuzzing`."""

import dataclasses

from hypothesis import given, settings
from hypothesis import strategies as st

from missions.config import _SECTION_TYPES, MissionError, load_mission, parse_mission
from tests.conftest import ROOT
from tests.fuzzing import EXAMPLES

KEYS = {name: [f.name for f in dataclasses.fields(cls)] for name, cls in _SECTION_TYPES.items()}
QUICKSTART = (ROOT / "missions" / "configs" / "quickstart.toml").read_text(encoding="utf-8")

scalars = st.one_of(
    st.booleans(), st.integers(-(2**63), 2**63 - 1), st.integers(-5, 500), st.floats(),
    st.text(max_size=12), st.sampled_from(["stub", "ig", "bm", "synthetic", "px4", "rtl", ""]),
)  # fmt: skip
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=5), inner, max_size=3)
    ),
    max_leaves=8,
)


@st.composite
def tables(draw):
    """Sections, mostly known, with keys mostly known and values of any TOML type."""
    data = {}
    for _ in range(draw(st.integers(0, 4))):
        name = draw(st.sampled_from(sorted(KEYS)) | st.text(max_size=8))
        if draw(st.integers(0, 9)) == 0:
            data[name] = draw(values)  # a section that is not a table
            continue
        keys = KEYS.get(name, []) or ["x"]
        data[name] = draw(st.dictionaries(st.sampled_from(keys) | st.text(max_size=8), values,
                                          max_size=4))  # fmt: skip
    return data


def _one_line(exc: MissionError) -> None:
    text = str(exc)
    assert text and "\n" not in text and "Traceback" not in text, text


@settings(max_examples=EXAMPLES, deadline=None)
@given(data=tables())
def test_any_tables_give_a_mission_or_a_one_line_error(data):
    try:
        parse_mission(data)
    except MissionError as exc:
        _one_line(exc)


@st.composite
def mangled(draw):
    """The quickstart file with a few characters deleted, inserted or replaced."""
    text = list(QUICKSTART)
    for _ in range(draw(st.integers(1, 6))):
        i = draw(st.integers(0, len(text) - 1))
        op = draw(st.sampled_from(["delete", "insert", "replace"]))
        char = draw(st.sampled_from([*'=[]".#\n0123456789-eE.,{}_ ', "nan", "inf", "x"]))
        if op == "delete":
            del text[i]
        elif op == "insert":
            text.insert(i, char)
        else:
            text[i] = char
    return "".join(text)


@settings(max_examples=EXAMPLES, deadline=None)
@given(text=mangled())
def test_a_mangled_mission_file_gives_a_mission_or_a_one_line_error(text, tmp_path_factory):
    path = tmp_path_factory.mktemp("mangled") / "mission.toml"
    path.write_text(text, encoding="utf-8")
    try:
        load_mission(path)
    except MissionError as exc:
        _one_line(exc)
