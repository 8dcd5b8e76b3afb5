"""`heli train`'s default run folder is the one its help promises (no training: the new run's set-up only)."""

from __future__ import annotations

from pathlib import Path

from heli import train
from heli.cli import build_parser


def test_a_new_run_without_out_goes_to_runs_sac_task_preset_seed(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    args = build_parser().parse_args(["train", "--preset", "minute", "--task", "recover", "--seed", "3"])
    cfg, state, out = train._new_run(args)
    assert (cfg.preset, cfg.task, cfg.seed) == ("minute", "recover", 3)
    assert state is None and out == Path("runs/sac_recover_minute_seed3")
    args = build_parser().parse_args(["train"])
    assert train._new_run(args)[2] == Path("runs/sac_hover_fast_seed0")


def test_the_help_names_the_default_run_folder():
    sub = next(a for a in build_parser()._subparsers._group_actions if a.choices)
    (out,) = [a for a in sub.choices["train"]._actions if "--out" in a.option_strings]
    assert "(default runs/sac_TASK_PRESET_seedN)" in out.help
