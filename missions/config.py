"""Mission files (TOML): every key declared once, loaded into frozen dataclasses.

Each section is a dataclass whose fields are declared with
:func:`autonomy.params.setting` (type, range, help): the mission file's keys, their
checks and the resolved-config writer all come from those declarations. Where the
core has a settings type the section *is* that type — ``[lattice]`` is
:class:`~autonomy.lattice.Lattice`, ``[sensor]`` :class:`~autonomy.sensor.SensorModel`,
``[mapping]`` :class:`~autonomy.mapping.MappingConfig` — with the fields other sections
determine (the lattice's field, the sensor's level altitudes) filled in here.

Unknown sections or keys are errors, and every error names the key, the bad value and
what is allowed. Relative paths (``field.image``) resolve against the mission file's
folder.
"""

from __future__ import annotations

import dataclasses
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import tomli_w

from autonomy.lattice import Field, Lattice
from autonomy.mapping import MappingConfig
from autonomy.params import InvalidSetting, Spec, format_value, settings_of
from autonomy.sensor import SensorModel
from missions.sections import (
    FieldSection,
    MissionSection,
    PlannerSection,
    TeamSection,
    VehicleSection,
)

__all__ = [
    "SCHEMA",
    "MissionConfig",
    "MissionError",
    "Override",
    "apply_overrides",
    "dumps_toml",
    "format_override",
    "load_mission",
    "parse_mission",
    "parse_override",
    "read_mission_file",
]


class MissionError(ValueError):
    """A mission file or override that cannot be run; the message says why and how."""


@dataclass(frozen=True)
class MissionConfig:
    """A whole mission, one attribute per section of the mission file."""

    mission: MissionSection = dataclasses.field(default_factory=MissionSection)
    field: FieldSection = dataclasses.field(default_factory=FieldSection)
    lattice: Lattice = dataclasses.field(default_factory=Lattice)
    sensor: SensorModel = dataclasses.field(default_factory=SensorModel)
    mapping: MappingConfig = dataclasses.field(default_factory=MappingConfig)
    planner: PlannerSection = dataclasses.field(default_factory=PlannerSection)
    team: TeamSection = dataclasses.field(default_factory=TeamSection)
    vehicle: VehicleSection = dataclasses.field(default_factory=VehicleSection)

    def __post_init__(self) -> None:
        # What one section determines of another is derived here, once, whoever built
        # the config (the loader, or code with dataclasses.replace).
        for sname, derive in _DERIVED.items():
            section = getattr(self, sname)
            want = derive(self.__dict__)
            if any(getattr(section, k) != v for k, v in want.items()):
                object.__setattr__(self, sname, replace(section, **want))

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Every key's value, by section (None for an optional key left unset)."""
        return {
            f.name: {k: getattr(getattr(self, f.name), k) for k in SCHEMA[f.name]}
            for f in fields(self)
        }


_SECTION_TYPES: dict[str, type] = {
    "mission": MissionSection,
    "field": FieldSection,
    "lattice": Lattice,
    "sensor": SensorModel,
    "mapping": MappingConfig,
    "planner": PlannerSection,
    "team": TeamSection,
    "vehicle": VehicleSection,
}
SCHEMA: dict[str, dict[str, Spec]] = {
    name: dict(settings_of(cls)) for name, cls in _SECTION_TYPES.items()
}
"""Every key of a mission file, by section, with what it allows."""


def _name(text: str) -> str:
    """A section or key name as an error shows it: quoted when it has characters that
    would break the one-line message (a newline, a control character) or is empty."""
    return text if text.isprintable() and text.strip() else repr(text)


def _fail(where: str, value: Any, reason: str) -> MissionError:
    return MissionError(f"{where} = {format_value(value)}: {reason}")


def _values(sname: str, table: Any) -> dict[str, Any]:
    """A section's table checked and converted key by key."""
    if not isinstance(table, dict):
        raise _fail(sname, table, f"must be a [{sname}] table of keys")
    schema = SCHEMA[sname]
    values = {}
    for kname, value in table.items():
        spec = schema.get(kname)
        if spec is None:
            raise MissionError(
                f"{sname}.{_name(kname)}: unknown key (allowed in [{sname}]: {', '.join(schema)})"
            )
        try:
            values[kname] = spec.convert(value)
        except ValueError as exc:
            raise _fail(f"{sname}.{kname}", spec.shown(value), str(exc)) from None
    return values


def _build(sname: str, values: dict[str, Any], derived: dict[str, Any]) -> Any:
    try:
        return _SECTION_TYPES[sname](**values, **derived)
    except InvalidSetting as exc:  # the core type's own checks
        raise _fail(f"{sname}.{exc.name}", exc.value, exc.reason) from None
    except ValueError as exc:
        raise MissionError(f"[{sname}]: {exc}") from None


_DERIVED: dict[str, Callable[[dict[str, Any]], dict[str, Any]]] = {
    "lattice": lambda s: {"field": Field(s["field"].size_m, s["field"].cells)},
    "sensor": lambda s: {"level_altitudes_m": tuple(float(h) for h in s["lattice"].altitudes_m())},
}
"""The fields of a core settings type that earlier sections determine: the lattice
spans the field; the sensor's rate tables are per lattice level."""


def _resolve_image(cfg: MissionConfig, base: Path | None) -> MissionConfig:
    f = cfg.field
    if f.terrain not in ("image", "mask"):
        return cfg
    if not f.image:
        raise MissionError(
            f"field.image = '': field.terrain = {f.terrain!r} needs the path of an "
            "image file (set field.image, or use field.terrain = 'synthetic')"
        )
    path = Path(f.image).expanduser()
    if not path.is_absolute() and base is not None:
        path = base / path
    if not path.is_file():
        raise MissionError(f"field.image = {f.image!r}: no such file ({path})")
    return replace(cfg, field=replace(f, image=str(path.resolve())))


def _cross_checks(cfg: MissionConfig) -> None:
    levels = cfg.lattice.levels
    for where, level in (
        ("team.start_level", cfg.team.start_level),
        ("planner.sweep_level", cfg.planner.sweep_level),
    ):
        if level is not None and level >= levels:
            raise _fail(where, level, f"must be below lattice.levels ({levels})")
    if cfg.team.uavs > cfg.lattice.horizontal**2 * levels:
        raise _fail("team.uavs", cfg.team.uavs, "more UAVs than lattice poses")


def parse_mission(data: dict[str, Any], *, base: Path | None = None) -> MissionConfig:
    """Validate a parsed mission table into a :class:`MissionConfig`.

    Parameters
    ----------
    data : dict
        ``{section: {key: value}}`` as ``tomllib`` gives it.
    base : Path, optional
        Folder that relative paths are relative to.
    """
    unknown = [s for s in data if s not in _SECTION_TYPES]
    if unknown:
        raise MissionError(
            f"[{_name(unknown[0])}]: unknown section (allowed: {', '.join(_SECTION_TYPES)})"
        )
    built: dict[str, Any] = {}
    for sname in _SECTION_TYPES:  # in order: later sections derive from earlier ones
        derived = _DERIVED[sname](built) if sname in _DERIVED else {}
        built[sname] = _build(sname, _values(sname, data.get(sname, {})), derived)
    cfg = _resolve_image(MissionConfig(**built), base)
    _cross_checks(cfg)
    return cfg


def read_mission_file(path: str | Path) -> dict[str, Any]:
    """A mission file's tables as ``tomllib`` gives them (not yet validated).

    Raises
    ------
    MissionError
        No such file, unreadable, or not TOML.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MissionError(f"{path}: mission file not found") from None
    except OSError as exc:
        raise MissionError(f"{path}: cannot read mission file ({exc.strerror})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise MissionError(f"{path}: not valid TOML ({exc})") from None


def load_mission(path: str | Path, overrides: Sequence[Override | str] = ()) -> MissionConfig:
    """Read, override and validate a mission file.

    Parameters
    ----------
    path : str or Path
    overrides : sequence
        ``"section.key=value"`` strings (values in TOML syntax, bare words are
        strings) or ``("section.key", value)`` pairs, applied in order.
    """
    data = apply_overrides(read_mission_file(path), overrides)
    return parse_mission(data, base=Path(path).resolve().parent)


Override = tuple[str, Any]
"""``("section.key", value)``: a value given as a value, not as TOML text."""


def parse_override(text: str) -> Override:
    """``"section.key=value"`` → ``("section.key", value)``; the value in TOML syntax,
    or a bare word as a string (``planner.kind=sweep``)."""
    name, sep, raw = text.partition("=")
    if not sep:
        raise MissionError(
            f"--set {text!r}: expected section.key=value, e.g. --set sensor.fov_deg=46"
        )
    try:
        value = tomllib.loads(f"v = {raw.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw.strip()
    return name.strip(), value


def apply_overrides(data: dict[str, Any], overrides: Sequence[Override | str]) -> dict[str, Any]:
    """``data`` with each override applied in order (see :func:`load_mission`)."""
    out = {k: dict(v) if isinstance(v, dict) else v for k, v in data.items()}
    for item in overrides:
        name, value = parse_override(item) if isinstance(item, str) else item
        sname, dot, kname = name.partition(".")
        if not dot or not sname or not kname:
            raise MissionError(
                f"--set {name!r}: expected section.key=value, e.g. --set sensor.fov_deg=46"
            )
        table = out.setdefault(sname, {})
        if not isinstance(table, dict):
            raise MissionError(f"--set {name!r}: {sname} is not a section")
        table[kname] = value
    return out


def format_override(override: Override | str) -> str:
    """An override as ``--set`` spells it: ``"section.key=value"`` (TOML syntax)."""
    if isinstance(override, str):
        return override
    name, value = override
    return f"{name}={_toml_value(value)}"


def _toml_value(value: Any) -> str:
    """A value in TOML syntax, on one line."""
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return tomli_w.dumps({"v": value})[4:].strip()


def dumps_toml(cfg: MissionConfig, *, header: str = "") -> str:
    """The mission as TOML, every key with its value; an optional key left unset is a
    comment (``# key = (unset)``); ``header`` becomes a comment at the top."""
    parts = ["".join(f"# {line}\n" for line in header.splitlines())]
    for sname, table in cfg.to_dict().items():
        values = {k: v for k, v in table.items() if v is not None}
        unset = "".join(f"# {k} = (unset)\n" for k, v in table.items() if v is None)
        parts.append(tomli_w.dumps({sname: values}) + unset)
    return "\n".join(p for p in parts if p)
