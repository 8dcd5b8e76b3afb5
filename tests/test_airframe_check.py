"""`heli airframe check` (heli/airframe.py, agents/airframe_check.py): a good file's trim, rotor numbers,
modes and LQR poles; a bad one is one line naming the field, exit status 2."""

from __future__ import annotations

import re

import pytest

from aero.airframe_file import AIRFRAMES_DIR
from heli.cli import main


def test_check_prints_the_trim_rotor_numbers_modes_and_lqr_poles(capsys):
    assert main(["airframe", "check", "xcell60"]) == 0
    out = capsys.readouterr().out
    assert re.search(r"hover trim: collective 0\.14\d\d rad", out)
    assert re.search(r"Lock number 0\.85\d", out) and re.search(r"flapping time constant 0\.119\d s", out)
    assert "hover oscillation" in out and "heave (vertical speed)" in out and "yaw (yaw rate)" in out
    assert "neutral: the heading" in out
    radius = float(re.search(r"spectral radius of the discrete loop (\d\.\d+)", out).group(1))
    assert radius < 1.0


@pytest.mark.parametrize(("old", "new", "field"), [
    ("mass_kg = { value = 11.5,", "mass_kg = { value = -1.0,", "params.mass_kg"),
    ("izz_kgm2 = { value = 1.9,", "izz_kgm2 = { value = 2.5,", "params.izz_kgm2"),
    ("rotor_speed_radps = { value = 115.0,", "rotor_speed_rpm = { value = 1098.0,", "params.rotor_speed_rpm"),
    ("mass_kg = { value = 11.5,", "mass_kg = { value = 60.0,", "collective"),  # no trim within the ranges
])  # fmt: skip
def test_a_bad_file_is_one_line_exit_2(tmp_path, capsys, old, new, field):
    path = tmp_path / "mine.toml"
    path.write_text((AIRFRAMES_DIR / "evolution_ex.toml").read_text().replace(old, new, 1))
    assert main(["airframe", "check", str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == "" and len(captured.err.strip().splitlines()) == 1 and field in captured.err
