"""Airframe files: one helicopter's numbers in TOML, each with its unit in its name and its source.

An airframe file (airframes/*.toml; docs/airframes.md) has four tables:

- `[airframe]`: `name` and `description`.
- `[params]`: every `aero.HeliParams` field as `field = { value = ..., source = "..." }`.
- `[geometry]`: the few numbers the MJCF needs that the aero does not (the fuselage drawn, the blade root,
  the mast above the hub, the tail rotor beside the boom); the rotor radii and hub positions are params'.
- `[reference]` (optional): published numbers the model's form does not take (a product of inertia, the
  blade inertia, a hinge offset), kept beside the values derived from them; any `name_unit = {...}`.

`read_airframe(name_or_path)` gives an `Airframe` (a shipped one by name, `airframes/NAME.toml`), every
mistake one `AirframeError` line naming the field; `write_airframe(path, airframe)` writes one back.
Standard library and numpy only (tomllib: Python 3.11).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from importlib.resources import files
from pathlib import Path

from aero.params import HeliParams

AIRFRAMES_DIR = Path(str(files("aero.airframes")))
"""airframes/ of the repository: the package data `aero.airframes` (pyproject.toml maps the folder)."""
DEFAULT_AIRFRAME = "evolution_ex"
"""The airframe flown where none is named: the thesis's Evolution-EX (aero.HeliParams' defaults)."""

POSITIVE = frozenset({
    "mass_kg", "gravity_mps2", "ixx_kgm2", "iyy_kgm2", "izz_kgm2", "air_density_kgpm3", "rotor_speed_radps",
    "rotor_radius_m", "blade_chord_m", "lift_slope_per_rad", "tail_radius_m", "tail_chord_m",
    "tail_lift_slope_per_rad", "tail_gear_ratio", "flap_time_constant_s", "bar_time_constant_s",
})  # fmt: skip
"""Fields that must be > 0."""
NON_NEGATIVE = frozenset({
    "drag_coeff_zero", "hub_stiffness_nmprad", "downwash_factor", "fuselage_area_x_m2", "fuselage_area_y_m2",
    "fuselage_area_z_m2", "fin_area_m2", "fin_lift_slope_per_rad", "stab_area_m2", "stab_lift_slope_per_rad",
    "k_mu", "k_c", "k_d",
})  # fmt: skip
"""Fields that must be >= 0."""
NEGATIVE = {
    "hub_z_m": "the main hub is above the CG (FRD z is down)",
    "tail_hub_x_m": "the tail rotor is aft of the CG (FRD x is forward)",
    "fin_x_m": "the fin is aft of the CG",
    "stab_x_m": "the stabilizer is aft of the CG",
}
"""Fields that must be < 0, and why."""
COUNTS = frozenset({"blade_count", "tail_blade_count"})
"""Integer fields >= 1."""
CHOICES = {"inflow": ("exact", "fit")}
"""Text fields and their choices."""
GEOMETRY = {
    "fuselage_half_size_m": 3,
    "fuselage_x_m": 1,
    "blade_root_m": 1,
    "mast_above_hub_m": 1,
    "tail_rotor_side_m": 1,
}
"""The MJCF's own numbers and how many values each has (models/heli.xml, heli_mj/model_build.py)."""
PARAM_FIELDS = tuple(f.name for f in dataclasses.fields(HeliParams))


class AirframeError(ValueError):
    """A mistake in an airframe file: one line naming the file and the field."""


@dataclass(frozen=True, eq=False)
class Airframe:
    """One helicopter: its name, aero parameters, MJCF geometry, the source of every value, and the
    published numbers its values were derived from. Equal (and hashed) by `digest`."""

    name: str
    params: HeliParams
    geometry: dict
    sources: dict = field(default_factory=dict)
    reference: dict = field(default_factory=dict)
    description: str = ""

    @property
    def digest(self) -> str:
        """12 hex digits of the SHA-256 of the flown values (params and geometry; not names or sources)."""
        values = {
            "params": {f: getattr(self.params, f) for f in PARAM_FIELDS},
            "geometry": {k: list(v) if isinstance(v, tuple | list) else v for k, v in self.geometry.items()},
        }
        text = json.dumps(values, sort_keys=True, allow_nan=False)
        return hashlib.sha256(text.encode()).hexdigest()[:12]

    @property
    def label(self) -> str:
        """`name (digest)`, as a run folder and an evaluation JSON record it."""
        return f"{self.name} ({self.digest})"

    def record(self) -> dict:
        """{"name", "digest"}: what a run folder and an evaluation JSON keep of it."""
        return {"name": self.name, "digest": self.digest}

    def __eq__(self, other) -> bool:
        return isinstance(other, Airframe) and other.digest == self.digest

    def __hash__(self) -> int:
        return hash(self.digest)


def shipped_airframes() -> tuple[str, ...]:
    """The names of the airframes shipped in airframes/."""
    return tuple(sorted(p.stem for p in AIRFRAMES_DIR.glob("*.toml")))


def airframe_path(name_or_path) -> Path:
    """The file a name (a shipped airframe) or a path names.

    Raises:
        AirframeError: neither a shipped name nor an existing file.
    """
    text = str(name_or_path)
    shipped = AIRFRAMES_DIR / f"{text}.toml"
    if "/" not in text and not text.endswith(".toml") and shipped.is_file():
        return shipped
    path = Path(text)
    if path.is_file():
        return path
    raise AirframeError(
        f"airframe {text!r}: no such file, and not a shipped airframe ({', '.join(shipped_airframes())})"
    )


def read_airframe(name_or_path) -> Airframe:
    """The airframe of a shipped name (`evolution_ex`, `xcell60`) or a TOML file's path.

    Raises:
        AirframeError: one line naming the file and the field (unknown or missing field, wrong unit or sign,
            a value that is not a finite number, an impossible inertia).
    """
    path = airframe_path(name_or_path)
    try:
        doc = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise AirframeError(f"{path}: not a readable TOML file ({e})") from None
    try:
        return parse_airframe(doc, default_name=path.stem)
    except AirframeError as e:
        raise AirframeError(f"{path}: {e}") from None


def parse_airframe(doc: dict, default_name: str = "airframe") -> Airframe:
    """An Airframe from a parsed file's tables (read_airframe without the file).

    Raises:
        AirframeError: as read_airframe, naming the field.
    """
    unknown = sorted(set(doc) - {"airframe", "params", "geometry", "reference"})
    if unknown:
        raise AirframeError(
            f"{unknown[0]}: unknown table (the tables are airframe, params, geometry, reference)"
        )
    head = _table(doc, "airframe", required=False)
    name = head.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise AirframeError(f"airframe.name: must be a non-empty string, got {name!r}")
    sources: dict[str, str] = {}
    values = _entries(_table(doc, "params"), "params", PARAM_FIELDS, sources)
    geometry = _entries(_table(doc, "geometry"), "geometry", tuple(GEOMETRY), sources)
    reference = {}
    for key, entry in _table(doc, "reference", required=False).items():
        reference[key] = float(_number(_entry(entry, f"reference.{key}", sources), f"reference.{key}"))
    for key, value in values.items():
        values[key] = _check_param(key, value)
    for key, value in geometry.items():
        geometry[key] = _check_geometry(key, value)
    _check_inertia(values)
    params = HeliParams(**values)
    if not geometry["blade_root_m"] < params.rotor_radius_m:
        raise AirframeError(
            f"geometry.blade_root_m: must be < params.rotor_radius_m, got {geometry['blade_root_m']}"
        )
    return Airframe(name, params, geometry, sources, reference, str(head.get("description", "")))


def _table(doc: dict, key: str, required: bool = True) -> dict:
    table = doc.get(key)
    if table is None and not required:
        return {}
    if not isinstance(table, dict):
        raise AirframeError(f"{key}: missing table [{key}]" if table is None else f"{key}: must be a table")
    return table


def _entries(table: dict, where: str, fields: tuple[str, ...], sources: dict) -> dict:
    """{field: value} of a table whose keys must be exactly `fields`, each `{ value, source }`."""
    for key in table:
        if key not in fields:
            raise AirframeError(_unknown(f"{where}.{key}", key, fields))
    missing = [f for f in fields if f not in table]
    if missing:
        raise AirframeError(f"{where}.{missing[0]}: missing field ({len(missing)} missing in all)")
    return {key: _entry(table[key], f"{where}.{key}", sources) for key in fields}


def _unknown(where: str, key: str, fields: tuple[str, ...]) -> str:
    """The line for an unknown key: a wrong unit where its stem is a field's, else an unknown field."""
    stem = key.rsplit("_", 1)[0]
    same = [f for f in fields if f.rsplit("_", 1)[0] == stem or f.startswith(stem + "_")]
    if same and "_" in key:
        return f"{where}: wrong unit; give it in SI as {same[0]} (the unit is the name's last part)"
    return f"{where}: unknown field"


def _entry(entry, where: str, sources: dict):
    """The value of `{ value = ..., source = "..." }`, its source kept in sources[where]."""
    if not isinstance(entry, dict) or set(entry) != {"value", "source"}:
        raise AirframeError(f'{where}: must be {{ value = ..., source = "..." }}, got {entry!r}')
    if not isinstance(entry["source"], str) or not entry["source"].strip():
        raise AirframeError(f"{where}: the source must be a non-empty string")
    sources[where] = entry["source"]
    return entry["value"]


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise AirframeError(f"{where}: must be a number, got {value!r}")
    if not math.isfinite(value):
        raise AirframeError(f"{where}: must be finite, got {value!r}")
    return value


def _check_param(key: str, value):
    """The value of params.KEY checked (a float, except the counts and the choices)."""
    where = f"params.{key}"
    if key in CHOICES:
        if value not in CHOICES[key]:
            raise AirframeError(f"{where}: must be one of {', '.join(CHOICES[key])}, got {value!r}")
        return value
    if key in COUNTS:
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise AirframeError(f"{where}: must be a whole number >= 1, got {value!r}")
        return value
    value = float(_number(value, where))
    if key in POSITIVE and not value > 0:
        raise AirframeError(f"{where}: must be > 0, got {value!r}")
    if key in NON_NEGATIVE and not value >= 0:
        raise AirframeError(f"{where}: must be >= 0, got {value!r}")
    if key in NEGATIVE and not value < 0:
        raise AirframeError(f"{where}: must be < 0 ({NEGATIVE[key]}), got {value!r}")
    return value


def _check_geometry(key: str, value):
    where, size = f"geometry.{key}", GEOMETRY[key]
    if size > 1:
        if not isinstance(value, list) or len(value) != size:
            raise AirframeError(f"{where}: must be a list of {size} numbers, got {value!r}")
        numbers = tuple(float(_number(v, where)) for v in value)
        if min(numbers) <= 0:
            raise AirframeError(f"{where}: every size must be > 0, got {value!r}")
        return numbers
    value = float(_number(value, where))
    if key != "fuselage_x_m" and value < 0:
        raise AirframeError(f"{where}: must be >= 0, got {value!r}")
    return value


def _check_inertia(values: dict) -> None:
    inertia = [values["ixx_kgm2"], values["iyy_kgm2"], values["izz_kgm2"]]
    for key, moment in zip(("ixx_kgm2", "iyy_kgm2", "izz_kgm2"), inertia, strict=True):
        if 2 * moment > sum(inertia):
            raise AirframeError(
                f"params.{key}: the principal moments {inertia} kg m^2 break the triangle inequality "
                f"({key} must not exceed the other two together): no rigid body has them"
            )


def airframe_from_params(params: HeliParams, name: str = "custom") -> Airframe:
    """An Airframe of HeliParams built in code, drawn with the default airframe's geometry."""
    base = read_default()
    return Airframe(name, params, dict(base.geometry), description="aero.HeliParams built in code")


_DEFAULT: list[Airframe] = []


def read_default() -> Airframe:
    """The default airframe (DEFAULT_AIRFRAME), read once."""
    if not _DEFAULT:
        _DEFAULT.append(read_airframe(DEFAULT_AIRFRAME))
    return _DEFAULT[0]


def write_airframe(path, airframe: Airframe) -> None:
    """Write an airframe file that read_airframe reads back to an equal Airframe (same digest, names and
    sources); a value without a recorded source is written with the source "not given"."""
    lines = ["[airframe]", f"name = {_toml(airframe.name)}"]
    if airframe.description:
        lines.append(f"description = {_toml(airframe.description)}")
    sections = (
        ("params", {f: getattr(airframe.params, f) for f in PARAM_FIELDS}),
        ("geometry", airframe.geometry),
        ("reference", airframe.reference),
    )
    for table, values in sections:
        if not values:
            continue
        lines += ["", f"[{table}]"]
        for key, value in values.items():
            source = airframe.sources.get(f"{table}.{key}", "not given")
            lines.append(f"{key} = {{ value = {_toml(value)}, source = {_toml(source)} }}")
    Path(path).write_text("\n".join(lines) + "\n")


def _toml(value) -> str:
    """A TOML literal of a str, int, float or list of them (JSON's string escapes are TOML's)."""
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, tuple | list):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise AirframeError(f"cannot write {value!r} to an airframe file")
    return repr(value)


__all__ = [
    "AIRFRAMES_DIR",
    "DEFAULT_AIRFRAME",
    "Airframe",
    "AirframeError",
    "airframe_from_params",
    "airframe_path",
    "parse_airframe",
    "read_airframe",
    "read_default",
    "shipped_airframes",
    "write_airframe",
]
