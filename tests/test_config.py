"""`TrainConfig` is the one declaration of every training setting: `heli train`'s flags are generated from its
fields, `heli tune` reads them with the same flags, and older run folders' configs still load."""

from __future__ import annotations

import argparse
import dataclasses

import pytest

from agents.sac.config import DEAD_FIELDS, GROUPS, TrainConfig, flag, preset_config, settings
from heli.cli import build_parser


def _train_parser() -> argparse.ArgumentParser:
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices["train"]


def test_train_flags_are_the_config_fields():
    """The config groups' flags of `heli train` and TrainConfig's fields are the same set, named alike."""
    train = _train_parser()
    in_groups = {
        a.dest: a.option_strings
        for g in train._action_groups
        if g.title.split(":")[0] in GROUPS
        for a in g._group_actions
    }
    assert set(in_groups) == {f.name for f in settings()}
    assert all(in_groups[name][0] == flag(name) for name in in_groups)
    others = {a.dest for a in train._actions} - set(in_groups)
    assert others == {"help", "no_progress", "out", "resume", "print_config"}


def test_every_field_is_documented_and_grouped():
    for f in settings():
        assert f.metadata["help"] and f.metadata["group"] in GROUPS, f.name


def test_flags_reach_the_config():
    args = _train_parser().parse_args(
        [
            "--target-entropy",
            "-3.5",
            "--actor-hidden",
            "8,8",
            "--task-options",
            '{"sensors": "typical"}',
            "--stop-on-success",
        ]
    )
    assert (args.target_entropy, args.actor_hidden, args.task_options, args.stop_on_success) == (
        -3.5, (8, 8), {"sensors": "typical"}, True)  # fmt: skip
    assert _train_parser().parse_args(["--target-entropy", "auto"]).target_entropy == "auto"
    assert _train_parser().parse_args([]).lr is None  # unset: the preset's value
    tune = build_parser().parse_args(["tune", "--target-entropy", "auto", "--task-options", "{}"])
    assert (tune.target_entropy, tune.task_options) == ("auto", {})  # heli tune reads them as heli train does


def test_a_switch_the_preset_turns_on_can_be_turned_off(tmp_path):
    """`minute` stops at the first 27/27 and `robust` sees the integral; --no-X turns each off."""
    from heli.train import _new_run

    for preset, switch in [("minute", "stop_on_success"), ("robust", "observe_integral")]:
        out = str(tmp_path / preset)
        on, _, _ = _new_run(_train_parser().parse_args(["--preset", preset, "--out", out]))
        off, _, _ = _new_run(
            _train_parser().parse_args(["--preset", preset, "--out", out, f"--no-{flag(switch)[2:]}"])
        )
        assert (getattr(on, switch), getattr(off, switch)) == (True, False)


def test_old_configs_with_dead_fields_load():
    """config.json of runs written before `extra` was removed still loads; an unknown field does not."""
    doc = preset_config("fast").to_json()
    assert TrainConfig.from_json({**doc, **{key: {} for key in DEAD_FIELDS}}) == TrainConfig.from_json(doc)
    with pytest.raises(TypeError):
        TrainConfig.from_json({**doc, "warp": 9})


def test_bad_target_entropy_names_the_flag():
    with pytest.raises(ValueError, match="--target-entropy"):
        dataclasses.replace(preset_config("fast"), target_entropy=float("nan"))


def test_the_defaults_are_fast_and_every_preset_is_its_differences():
    """TrainConfig's field defaults are the `fast` preset (they held the thesis reward and lr 3e-4, a
    configuration no preset yields), and no preset repeats a default."""
    from agents.sac.config import TrainConfig, preset_config
    from agents.sac.presets import PRESETS

    assert dataclasses.asdict(TrainConfig()) == dataclasses.asdict(preset_config("fast"))
    assert PRESETS["fast"] == {}
    defaults = {
        f.name: f.default for f in dataclasses.fields(TrainConfig) if f.default is not dataclasses.MISSING
    }
    repeated = {
        (p, k)
        for p, values in PRESETS.items()
        for k, v in values.items()
        if k in defaults and v == defaults[k]
    }
    assert repeated == set()
