"""Airframe files (aero/airframe_file.py): the shipped Evolution-EX is aero.HeliParams' defaults, a file
writes back to itself, and every kind of mistake is one line naming the field."""

from __future__ import annotations

import dataclasses
import re

import pytest

import aero
from aero.airframe_file import (
    AIRFRAMES_DIR,
    AirframeError,
    airframe_from_params,
    read_airframe,
    shipped_airframes,
    write_airframe,
)

EX = AIRFRAMES_DIR / "evolution_ex.toml"


def test_the_evolution_ex_file_is_heliparams_defaults_field_by_field():
    airframe = read_airframe("evolution_ex")
    nominal = aero.HeliParams()
    for f in dataclasses.fields(aero.HeliParams):
        got, want = getattr(airframe.params, f.name), getattr(nominal, f.name)
        assert got == want and type(got) is type(want), f.name
    assert airframe.params == nominal
    assert airframe.name == "evolution_ex"
    assert set(airframe.sources) >= {f"params.{f.name}" for f in dataclasses.fields(aero.HeliParams)}
    assert read_airframe(EX).digest == airframe.digest == airframe_from_params(nominal).digest
    assert "evolution_ex" in shipped_airframes()


def test_an_airframe_writes_back_to_the_same_values_and_sources(tmp_path):
    for name in shipped_airframes():
        airframe = read_airframe(name)
        write_airframe(tmp_path / f"{name}.toml", airframe)
        again = read_airframe(tmp_path / f"{name}.toml")
        assert again.params == airframe.params and again.digest == airframe.digest
        assert again.sources == airframe.sources and again.reference == airframe.reference


def test_the_digest_follows_the_values():
    airframe = read_airframe("evolution_ex")
    heavier = dataclasses.replace(airframe, params=dataclasses.replace(airframe.params, mass_kg=12.0))
    assert heavier.digest != airframe.digest and re.fullmatch(r"[0-9a-f]{12}", heavier.digest)


def _edited(tmp_path, old: str, new: str):
    text = EX.read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize(("old", "new", "message"), [
    ("mass_kg = { value = 11.5,", "mass_lb = { value = 25.4,", r"params\.mass_lb: wrong unit; give it in SI as mass_kg"),
    ("mass_kg = { value = 11.5,", "payload_kg = { value = 1.0, source = \"x\" }\nmass_kg = { value = 11.5,",
     r"params\.payload_kg: unknown field"),
    ('inflow = { value = "exact", source = "docs/MODEL.md: exact momentum theory (3.54), not the regression fit (3.61)" }\n',
     "", r"params\.inflow: missing field"),
    ("mass_kg = { value = 11.5,", "mass_kg = { value = -11.5,", r"params\.mass_kg: must be > 0"),
    ("hub_z_m = { value = -0.32,", "hub_z_m = { value = 0.32,", r"params\.hub_z_m: must be < 0 \(the main hub is above"),
    ("tail_hub_x_m = { value = -1.22,", "tail_hub_x_m = { value = 1.22,", r"params\.tail_hub_x_m: must be < 0"),
    ("mass_kg = { value = 11.5,", "mass_kg = { value = nan,", r"params\.mass_kg: must be finite"),
    ("mass_kg = { value = 11.5,", "mass_kg = { value = inf,", r"params\.mass_kg: must be finite"),
    ("mass_kg = { value = 11.5,", 'mass_kg = { value = "heavy",', r"params\.mass_kg: must be a number"),
    ("izz_kgm2 = { value = 1.9,", "izz_kgm2 = { value = 2.0,", r"params\.izz_kgm2: the principal moments .* triangle inequality"),
    ("blade_count = { value = 2,", "blade_count = { value = 2.5,", r"params\.blade_count: must be a whole number"),
    ('inflow = { value = "exact",', 'inflow = { value = "guess",', r"params\.inflow: must be one of exact, fit"),
    ('mass_kg = { value = 11.5, source = "thesis (m)" }', "mass_kg = 11.5", r"params\.mass_kg: must be \{ value"),
    ('source = "thesis (m)"', 'source = ""', r"params\.mass_kg: the source must be"),
    ("fuselage_x_m = { value = 0.05,", "fuselage_x_m = { value = [0.05],", r"geometry\.fuselage_x_m: must be a number"),
    ("value = [0.45, 0.15, 0.2]", "value = [0.45, 0.15]", r"geometry\.fuselage_half_size_m: must be a list of 3"),
    ("blade_root_m = { value = 0.01,", "blade_root_m = { value = 1.5,", r"geometry\.blade_root_m: must be < params\.rotor_radius_m"),
    ("[geometry]", "[geometry]\nfuselage_width_m = { value = 1.0, source = \"x\" }", r"geometry\.fuselage_width_m: unknown field"),
    ("[params]", "[parameters]", r"parameters: unknown table"),
    ("mass_kg = { value = 11.5,", "mass_kg = { value = = 11.5,", r"not a readable TOML file"),
])  # fmt: skip
def test_each_kind_of_mistake_is_one_line_naming_the_field(tmp_path, old, new, message):
    path = _edited(tmp_path, old, new)
    with pytest.raises(AirframeError) as caught:
        read_airframe(path)
    text = str(caught.value)
    assert "\n" not in text and text.startswith(f"{path}: ")
    assert re.search(message, text), text


def test_an_unknown_name_lists_the_shipped_airframes():
    with pytest.raises(
        AirframeError, match=r"airframe 'nope': no such file, and not a shipped airframe \(.*evolution_ex"
    ):
        read_airframe("nope")
