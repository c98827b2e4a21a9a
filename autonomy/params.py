"""Settings declared once: a dataclass field carries its allowed values and its help.

A settings dataclass declares each field with :func:`setting`; its ``__post_init__``
calls :func:`check_settings`, which raises :class:`InvalidSetting` naming the field,
the value and what is allowed. The mission-file loader reads the same declarations
to know every key, check and convert what a file gives, and word its errors the same
way, so a key's range is written in exactly one place.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

__all__ = [
    "InvalidSetting",
    "Spec",
    "check_settings",
    "format_value",
    "same_as",
    "setting",
    "settings_of",
]

_KIND_WORDS = {
    int: "an integer",
    float: "a number",
    str: "a string",
    bool: "true or false",
    "floats": "a list of numbers",
    "path": "a file path",
}


def format_value(value: Any) -> str:
    """A value as a mission file spells it: strings quoted, booleans lower case."""
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, tuple):
        return format_value(list(value))
    return str(value)


class InvalidSetting(ValueError):
    """A setting's value is not allowed; ``name``, ``value`` and ``reason`` say why."""

    def __init__(self, name: str, value: Any, reason: str) -> None:
        self.name, self.value, self.reason = name, value, reason
        super().__init__(f"{name} = {format_value(value)}: {reason}")


@dataclass(frozen=True)
class Spec:
    """What a setting allows.

    Parameters
    ----------
    kind : {int, float, str, bool, "floats", "path"}
        ``"floats"`` is a non-empty list of numbers, ``"path"`` a file path.
    choices : tuple of str, optional
        The allowed strings.
    lo, hi : float, optional
        Bounds (of every entry, for ``"floats"``); closed unless ``lo_open`` /
        ``hi_open``.
    optional : bool
        None (unset) is allowed.
    help : str
        One line for users.
    """

    kind: type | str
    choices: tuple[str, ...] | None = None
    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False
    optional: bool = False
    help: str = ""

    def describe(self) -> str:
        """What is allowed, in words: ``"a number in (0, 180)"``."""
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        words = _KIND_WORDS[self.kind]
        if self.lo is not None or self.hi is not None:
            lo = "-inf" if self.lo is None else f"{self.lo:g}"
            hi = "inf" if self.hi is None else f"{self.hi:g}"
            lb = "(" if self.lo_open or self.lo is None else "["
            rb = ")" if self.hi_open or self.hi is None else "]"
            words += f" in {lb}{lo}, {hi}{rb}"
        return words

    def shown(self, value: Any) -> Any:
        """``value`` as an error message shows it: a whole number given for a number
        setting reads as that number (``-30`` as ``-30.0``)."""
        if self.kind is float and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        return value

    def _in_range(self, v: float) -> bool:
        if not math.isfinite(v):
            return False
        if self.lo is not None and (v < self.lo or (self.lo_open and v == self.lo)):
            return False
        return not (self.hi is not None and (v > self.hi or (self.hi_open and v == self.hi)))

    def _number(self, value: Any, kind: type) -> int | float | None:
        """``value`` as a number of ``kind`` in range, or None if it is not one."""
        if isinstance(value, bool) or not isinstance(value, int | float):
            return None
        if kind is int:
            if isinstance(value, float) and not value.is_integer():
                return None
            value = int(value)
        else:
            value = float(value)
        return value if self._in_range(value) else None

    def convert(self, value: Any) -> Any:
        """``value`` in the setting's type (ints as floats, lists as tuples).

        Raises
        ------
        ValueError
            With what is allowed (or, for a list, what each entry must be).
        """
        if value is None and self.optional:
            return None
        if self.kind is bool:
            if isinstance(value, bool):
                return value
        elif self.kind in (str, "path"):
            if isinstance(value, str) and (not self.choices or value in self.choices):
                return value
        elif self.kind == "floats":
            return self._floats(value)
        else:
            assert isinstance(self.kind, type)
            number = self._number(value, self.kind)
            if number is not None:
                return number
        raise ValueError(f"must be {self.describe()}")

    def _floats(self, value: Any) -> tuple[float, ...]:
        if not isinstance(value, list | tuple) or not value:
            raise ValueError(f"must be {self.describe()}")
        entries = [self._number(v, float) for v in value]
        if any(v is None for v in entries):
            entry = dataclasses.replace(self, kind=float).describe()
            raise ValueError(f"every entry must be {entry}")
        return tuple(float(v) for v in entries if v is not None)


def setting(default: Any, *, kind: type | str, help: str, **spec: Any) -> Any:
    """A dataclass field with its :class:`Spec` (``setting(30.0, kind=float, lo=0, ...)``)."""
    return dataclasses.field(default=default, metadata={"spec": Spec(kind, help=help, **spec)})


def same_as(cls: Any, name: str, *, help: str | None = None) -> Any:
    """A dataclass field that is the setting ``cls.name`` under another name: the same
    default and the same allowed values (a mission key that feeds a core setting
    declares nothing of its own), with its own ``help`` if given."""
    core = {f.name: f for f in dataclasses.fields(cls)}[name]
    spec: Spec = core.metadata["spec"]
    if help is not None:
        spec = dataclasses.replace(spec, help=help)
    return dataclasses.field(default=core.default, metadata={"spec": spec})


def settings_of(cls_or_obj: Any) -> Iterator[tuple[str, Spec]]:
    """``(name, spec)`` of every declared setting of a dataclass, in field order."""
    for f in dataclasses.fields(cls_or_obj):
        spec = f.metadata.get("spec")
        if spec is not None:
            yield f.name, spec


def check_settings(obj: Any) -> None:
    """Check every declared setting of a dataclass instance, and keep each value in
    its setting's type (``17.0`` for an integer setting becomes ``17``, a list of
    rates a tuple of floats), so that nothing downstream meets a float index.

    Raises
    ------
    InvalidSetting
        The first setting whose value is not allowed.
    """
    for name, spec in settings_of(obj):
        value = getattr(obj, name)
        try:
            converted = spec.convert(value)
        except ValueError as exc:
            raise InvalidSetting(name, spec.shown(value), str(exc)) from None
        if converted is not value:
            object.__setattr__(obj, name, converted)  # frozen: still being built
