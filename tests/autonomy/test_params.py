"""Settings declared once: the checks, the words, and the core types that use them."""

import math
from dataclasses import dataclass

import pytest

from autonomy.lattice import Lattice
from autonomy.params import InvalidSetting, Spec, check_settings, format_value, setting, settings_of
from autonomy.sensor import SensorModel


@dataclass(frozen=True)
class Example:
    ratio: float = setting(0.5, kind=float, lo=0.0, hi=1.0, lo_open=True, help="a ratio")
    count: int = setting(3, kind=int, lo=1, help="a count")
    mode: str = setting("a", kind=str, choices=("a", "b"), help="a mode")
    flag: bool = setting(False, kind=bool, help="a flag")
    table: tuple[float, ...] | None = setting(
        None, kind="floats", lo=0, hi=2, optional=True, help="t"
    )
    derived: float = 0.0  # not a setting

    def __post_init__(self) -> None:
        check_settings(self)


def test_settings_are_listed_in_field_order_without_derived_fields():
    assert [name for name, _ in settings_of(Example)] == ["ratio", "count", "mode", "flag", "table"]
    assert dict(settings_of(Example))["ratio"].help == "a ratio"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"ratio": 0.0}, "ratio = 0.0: must be a number in (0, 1]"),
        ({"ratio": math.nan}, "ratio = nan: must be a number in (0, 1]"),
        ({"count": 0}, "count = 0: must be an integer in [1, inf)"),
        ({"count": True}, "count = true: must be an integer in [1, inf)"),
        ({"mode": "c"}, "mode = 'c': must be one of 'a', 'b'"),
        ({"flag": 1}, "flag = 1: must be true or false"),
        ({"table": (0.5, 3.0)}, "table = [0.5, 3.0]: every entry must be a number in [0, 2]"),
        ({"table": ()}, "table = []: must be a list of numbers in [0, 2]"),
    ],
)
def test_a_bad_value_names_the_setting_the_value_and_what_is_allowed(kwargs, message):
    with pytest.raises(InvalidSetting) as info:
        Example(**kwargs)
    assert str(info.value) == message
    ((name, value),) = kwargs.items()
    assert info.value.name == name and info.value.value is value


def test_convert_gives_the_settings_type():
    assert Spec(float).convert(3) == 3.0 and isinstance(Spec(float).convert(3), float)
    assert Spec(int).convert(4.0) == 4 and isinstance(Spec(int).convert(4.0), int)
    assert Spec("floats").convert([1, 2.5]) == (1.0, 2.5)
    assert Spec(int, optional=True).convert(None) is None
    with pytest.raises(ValueError, match="must be an integer"):
        Spec(int).convert(2.5)
    assert (
        format_value("x") == "'x'"
        and format_value(False) == "false"
        and format_value((1, 2)) == "[1, 2]"
    )


def test_core_types_check_their_settings():
    with pytest.raises(InvalidSetting, match=r"fov_deg = -30.0: must be a number in \(0, 180\)"):
        SensorModel(fov_deg=-30)
    with pytest.raises(InvalidSetting, match="levels = 0"):
        Lattice(levels=0)
    with pytest.raises(InvalidSetting, match="needs one rate per lattice level"):
        SensorModel(level_altitudes_m=(5.0, 10.0), error_rates=(0.1,))
    with pytest.raises(InvalidSetting, match="together"):
        SensorModel(level_altitudes_m=(5.0,), false_positive_rates=(0.1,))
