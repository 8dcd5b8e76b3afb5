"""docs/DESIGN.md's lists are the code's: its commands, presets, controllers and task options."""

from __future__ import annotations

import re
from pathlib import Path

import benchmarks.__main__ as benchmarks_main
from agents.names import CONTROLLERS
from agents.sac.presets import PRESETS
from heli.cli import build_parser
from heli_mj.tasks import TASK_OPTIONS

DESIGN = (Path(__file__).resolve().parents[1] / "docs/DESIGN.md").read_text()


def _subcommands(parser=None) -> set[str]:
    parser = parser or build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return set(action.choices)


def test_design_lists_every_subcommand_and_no_other():
    listed = set(re.findall(r"^- `heli ([a-z][a-z-]*)", DESIGN, flags=re.M))
    assert listed == _subcommands()


def test_design_lists_every_benchmark_and_no_other():
    listed = set(re.findall(r"`python -m benchmarks ([a-z]+)", DESIGN))
    assert listed == _subcommands(benchmarks_main.build_parser())


def test_design_lists_every_preset():
    (listed,) = re.findall(r"`heli train --preset \{([a-z|]+)\}", DESIGN)
    assert listed.split("|") == list(PRESETS)


def test_design_lists_every_controller():
    (listed,) = re.findall(r"`heli eval --controller \{([a-z_:A-Z|]+)\}", DESIGN)
    assert listed.split("|") == list(CONTROLLERS)


def test_design_lists_every_task_option():
    (line,) = re.findall(r"^Task options \(`heli_mj\.tasks\.TASK_OPTIONS`\): (.*)$", DESIGN, flags=re.M)
    assert re.findall(r"`(\w+)`", line) == list(TASK_OPTIONS)


def test_a_list_edited_by_hand_is_caught():
    edited = DESIGN.replace("`heli train --preset {", "`heli train --preset {turbo|")
    (listed,) = re.findall(r"`heli train --preset \{([a-z|]+)\}", edited)
    assert listed.split("|") != list(PRESETS)


def _parsers(name: str, parser):
    yield name, parser
    for action in parser._actions:
        if action.__class__.__name__ == "_SubParsersAction":
            for sub, p in action.choices.items():
                yield from _parsers(f"{name} {sub}".strip(), p)


def test_every_out_flag_says_whether_it_is_a_file_or_a_folder():
    """One flag for one meaning: --out is the command's output, a FILE.ext or a DIR as its metavar says."""
    outs = {
        name: a.metavar
        for build in (build_parser, benchmarks_main.build_parser)
        for name, p in _parsers(build().prog, build())
        for a in p._actions
        if "--out" in a.option_strings
    }
    assert {"heli train", "heli tune", "heli render", "python -m benchmarks solve"} <= set(outs)
    assert all(re.fullmatch(r"DIR|FILE\.[a-z0-9]+", m or "") for m in outs.values()), outs
