"""The command line under generated input (Hypothesis): for every subcommand, any mix of its flags with
valid, odd and hostile values ends in exit 0, 1 or 2 with no traceback; an exit 2 is one line and writes
nothing. The work each subcommand would then do (train, evaluate, render, ...) is replaced by a stub that
stops the run: this checks what happens between the argv and the work, where a user's typo lands."""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import benchmarks.__main__ as benchmarks_main
import tools.check_recording
import tools.report
from heli.cli import build_parser, run_command


class ReachedWork(Exception):
    """A subcommand got past its checks to its work."""


def _reached(*args, **kwargs):
    raise ReachedWork


WORK = [  # the functions that do each subcommand's work, imported by the CLI when it runs
    "agents.evaluate.evaluate", "agents.robust.robust", "agents.sac.export.export_onnx", "agents.sac.train.train",
    "agents.sac.tune.tune", "agents.sac.tune.make_storage", "tools.browser_check.check_recording", "viz.viewer.view",
    "viz.figures.plot_training_curve", "benchmarks.sim.bench_sim", "benchmarks.train.bench_train",
    "benchmarks.solve.bench_solve", "tools.report.write", "tools.report.stale", "heli.demo.demo", "benchmarks.inference.bench_inference",
]  # fmt: skip

SPECIAL = [
    "0", "1", "-1", "2", "0.5", "1e308", "-1e-300", "nan", "inf", "", " ", "{}", "[]", '{"wind": 3}',
    '{"action_mode": "gains"}', "lqr", "trim", "sac:hover_sac", "sac:/no/such.pt", "onnx:/no/such.onnx",
    "hover", "track", "gains", "0-9", "5-1", "3", "1,1", "0,0,1", "1,2", "x" * 300, "TMP/out.json",
    "TMP/sub/", "TMP/a.mp4", "TMP/r.rrd", "TMP", "../escape", "journal:TMP/j.log", "sqlite:///TMP/x.db",
    "nosuchdb://x", "\x00", "é", "--", "-",
]  # fmt: skip


def _subparsers(parser: argparse.ArgumentParser, prefix: tuple[str, ...] = ()):
    """(argv prefix, parser) of every leaf subcommand."""
    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield prefix, parser
        return
    for name, sub in subs[0].choices.items():
        yield from _subparsers(sub, (*prefix, name))


TOOLS = {"heli": build_parser, "python -m benchmarks": benchmarks_main.build_parser,
         "python -m tools.check_recording": tools.check_recording.build_parser,
         "python -m tools.report": tools.report.build_parser}  # fmt: skip
"""Each command line of the checkout: the installed `heli` and the clone's benchmarks and tools."""
LEAVES = {(prog, *prefix): p for prog, build in TOOLS.items() for prefix, p in _subparsers(build())}


def _value(action: argparse.Action) -> st.SearchStrategy[str]:
    text = st.one_of(
        st.sampled_from(SPECIAL),
        st.integers(-(10**12), 10**12).map(str),
        st.floats(allow_nan=True, allow_infinity=True).map(repr),
        st.text(max_size=12),
    )
    if action.choices:
        return st.one_of(st.sampled_from([str(c) for c in action.choices]), text)
    return text


def _argv(prefix: tuple[str, ...], parser: argparse.ArgumentParser) -> st.SearchStrategy[list[str]]:
    options = [a for a in parser._actions if a.option_strings and a.dest not in ("help", "no_progress")]
    positionals = [a for a in parser._actions if not a.option_strings]

    @st.composite
    def build(draw) -> list[str]:
        argv = list(prefix)
        for action in positionals:
            argv.append(draw(_value(action)))
        for action in draw(st.lists(st.sampled_from(options), max_size=6, unique_by=id)) if options else []:
            flag = draw(st.sampled_from(action.option_strings))
            if action.nargs == 0:  # a switch (store_true, or either side of --x / --no-x)
                argv.append(flag)
            else:
                argv += [flag, draw(_value(action))]
        return [*argv, "--no-progress"]

    return build()


def _tree(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


@pytest.mark.parametrize("command", [" ".join(k) for k in LEAVES])
def test_generated_flags_end_in_0_1_or_2_without_a_traceback(command, tmp_path, monkeypatch):
    for target in WORK:
        monkeypatch.setattr(target, _reached)
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DISPLAY", raising=False)
    prog = next(p for p in TOOLS if command.startswith(p))
    prefix = tuple(command.removeprefix(prog).split())
    parser = LEAVES[(prog, *prefix)]
    outcomes = []

    # derandomize: the same examples on every run and machine, so that CI does not draw a new case each time
    @settings(max_examples=25, deadline=None, database=None, derandomize=True,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])  # fmt: skip
    @given(_argv(prefix, parser))
    def check(argv: list[str]) -> None:
        argv = [a.replace("TMP", str(tmp_path)) for a in argv]
        before = _tree(tmp_path)
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            try:
                rc = run_command(TOOLS[prog], argv)
            except ReachedWork:
                rc = 0
        text = err.getvalue()
        outcomes.append(rc)
        assert rc in (0, 1, 2), (argv, rc, text)
        assert "Traceback" not in text, (argv, text)
        if rc == 2:
            lines = [ln for ln in text.split("\n") if ln.strip()]  # terminal lines (a name may hold \x1e)
            # "heli CMD: error: ..." or argparse's top-level "heli: error: unrecognized arguments ..."
            assert len(lines) == 1 and lines[0].startswith(prog) and re.match(
                re.escape(prog) + r"( [\w-]+)*: error: ", lines[0]), (argv, text)  # fmt: skip
            assert _tree(tmp_path) == before, argv  # a refused command writes nothing

    check()
    assert os.getcwd() == str(tmp_path)
    takes_values = any(a.option_strings and a.nargs != 0 for a in parser._actions if a.dest != "help")
    assert not takes_values or 2 in outcomes, outcomes  # the generator does reach the refusals
