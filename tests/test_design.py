"""docs/DESIGN.md's lists are the code's: its commands, presets, controllers and task options."""

from __future__ import annotations

import re
from pathlib import Path

from agents.cli import build_parser
from agents.config import PRESETS
from agents.controllers import CONTROLLERS
from heli_mj.tasks import TASK_OPTIONS

DESIGN = (Path(__file__).resolve().parents[1] / "docs/DESIGN.md").read_text()


def _subcommands() -> set[str]:
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return set(action.choices)


def test_design_lists_every_subcommand_and_no_other():
    listed = set(re.findall(r"^- `heli ([a-z][a-z-]*)", DESIGN, flags=re.M))
    assert listed == _subcommands()


def test_design_lists_every_preset():
    (listed,) = re.findall(r"`heli train --preset \{([a-z|]+)\}", DESIGN)
    assert listed.split("|") == list(PRESETS)


def test_design_lists_every_controller():
    (listed,) = re.findall(r"`heli eval --controller \{([a-z:A-Z|]+)\}", DESIGN)
    assert listed.split("|") == list(CONTROLLERS)


def test_design_lists_every_task_option():
    (line,) = re.findall(r"^Task options \(`heli_mj\.tasks\.TASK_OPTIONS`\): (.*)$", DESIGN, flags=re.M)
    assert re.findall(r"`(\w+)`", line) == list(TASK_OPTIONS)


def test_a_list_edited_by_hand_is_caught():
    edited = DESIGN.replace("`heli train --preset {", "`heli train --preset {turbo|")
    (listed,) = re.findall(r"`heli train --preset \{([a-z|]+)\}", edited)
    assert listed.split("|") != list(PRESETS)
