"""dm_control's own `suite/suite_test.py`, from the installed package, on the `helicopter` domain only.

The module builds its parameterised cases at import time from `suite.ALL_TASKS` and `suite.REWARD_VIZ`;
it is loaded here under its own name while those two hold only the helicopter tasks, chosen by
dm_control's own rules (`suite._get_tasks`: every task of the domain, and every task not tagged
`no_reward_visualization`). The cases then run unchanged against the real suite.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from unittest import mock

from dm_control import suite

import heli_mj

DOMAIN = "helicopter"


def _domain_tasks(tag: str | None) -> tuple[tuple[str, str], ...]:
    return tuple(t for t in suite._get_tasks(tag) if t[0] == DOMAIN)


def _load_suite_test():
    path = Path(suite.__file__).with_name("suite_test.py")
    spec = importlib.util.spec_from_file_location("dm_control_suite_test_helicopter", path)
    module = importlib.util.module_from_spec(spec)
    all_tasks = _domain_tasks(None)
    reward_viz = tuple(sorted(set(all_tasks) - set(_domain_tasks("no_reward_visualization"))))
    with mock.patch.multiple(suite, ALL_TASKS=all_tasks, REWARD_VIZ=reward_viz):
        spec.loader.exec_module(module)
    return module


_suite_test = _load_suite_test()


class HelicopterSuiteTest(_suite_test.SuiteTest):
    """dm_control's SuiteTest, parameterised over the helicopter tasks."""


def test_every_task_is_covered():
    assert {task for _, task in _domain_tasks(None)} == set(heli_mj.TASKS)
    assert len(heli_mj.TASKS) >= 4


def test_register_keeps_the_suite_lists_consistent():
    """register() puts each helicopter task in the lists dm_control derives from the tags."""
    all_tasks = set(_domain_tasks(None))
    benchmarking = set(_domain_tasks("benchmarking"))
    no_viz = set(_domain_tasks("no_reward_visualization"))
    mine = {name: {t for t in getattr(suite, name) if t[0] == DOMAIN}
            for name in ("ALL_TASKS", "BENCHMARKING", "EXTRA", "NO_REWARD_VIZ", "REWARD_VIZ")}  # fmt: skip
    assert mine == {"ALL_TASKS": all_tasks, "BENCHMARKING": benchmarking, "EXTRA": all_tasks - benchmarking,
                    "NO_REWARD_VIZ": no_viz, "REWARD_VIZ": all_tasks - no_viz}  # fmt: skip
