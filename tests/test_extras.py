"""A subcommand whose extra is missing names it in one line (heli.extras reads pyproject's extras from
the installed metadata)."""

from __future__ import annotations

import sys

import pytest
from helpers import heli

from heli.extras import extra_of


@pytest.mark.parametrize(
    "module, extra",
    [("torch", "learning"), ("torchrl.envs", "learning"), ("rerun", "viz"), ("imageio_ffmpeg", "viz"),
     ("onnxruntime", "export"), ("optuna", "tuning"), ("gymnasium", "gymnasium"), ("numpy", None),
     ("no_such_module", None)],
)  # fmt: skip
def test_each_optional_module_maps_to_its_extra(module, extra):
    assert extra_of(module) == extra


def test_a_missing_extra_is_one_line_naming_it(capsys, monkeypatch, tmp_path):
    for name in [m for m in sys.modules if m == "viz.rerun_log" or m == "rerun" or m.startswith("rerun.")]:
        monkeypatch.delitem(sys.modules, name)
    monkeypatch.setitem(sys.modules, "rerun", None)  # `import rerun` now fails as if it were not installed
    rc, lines, _ = heli(
        capsys, "record", "--controller", "lqr", "--start", "0,0,1", "--out", str(tmp_path / "a.rrd")
    )
    assert rc == 2
    assert lines == ["heli record: error: this needs rerun, from the extra 'viz': pip install 'heli-mj[viz]'"]
    assert not (tmp_path / "a.rrd").exists()
