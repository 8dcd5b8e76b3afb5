"""docs/airframes.md: its sensitivity table is what the linearisation gives today."""

from __future__ import annotations

from pathlib import Path

from aero.airframe_file import read_airframe
from agents.airframe_check import format_sensitivity, sensitivity

DOC = Path(__file__).resolve().parents[1] / "docs" / "airframes.md"


def test_the_sensitivity_table_is_recomputed():
    assert format_sensitivity(sensitivity(read_airframe("xcell60").params)) in DOC.read_text()
