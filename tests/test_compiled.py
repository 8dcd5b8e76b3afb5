"""agents.sac.compiled: the SAC loss compiled once per machine, checked against eager, loaded by later runs."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
import torch

from agents.sac import aot, compiled, sac
from agents.sac.compiled import LOSS_TERMS, RTOL, CompiledLoss, agrees, digest, loss_terms
from agents.sac.config import preset_config

HERE = Path(__file__).resolve().parent


def minute_loss(batch_size: int = 256, hidden: tuple[int, int] = (64, 64)):
    """`minute`'s SACLoss (its networks, one environment) and a replay batch of `batch_size` from a rollout."""
    sac.set_threads(1)  # as heli train does: the file name depends on the threads
    torch.manual_seed(0)
    cfg = preset_config("minute", envs=1, nominal_envs=0, batch_size=batch_size, critic_hidden=hidden)
    env = sac.make_environment(cfg, seed=0)
    actor, qvalue, _ = sac.make_agent(cfg, env)
    loss, _ = sac.make_loss(cfg, actor, qvalue)
    replay = sac.make_replay_buffer(cfg)
    replay.extend(env.rollout(300, break_when_any_done=False).reshape(-1))
    return loss, next(sac.sample_batches(replay, cfg))


@pytest.fixture(scope="module")
def loss_and_batch():
    return minute_loss()


def _eager_terms(loss, batch, rng):
    torch.set_rng_state(rng)
    return loss_terms(loss, batch.clone())


@pytest.mark.skipif(
    shutil.which(os.environ.get("CXX", "g++")) is None, reason="no C++ compiler (make test installs g++)"
)
def test_a_compiled_loss_matches_eager_and_a_second_process_loads_it(tmp_path, loss_and_batch):
    """The one real compile of the suite: terms within RTOL of eager from the same random state, the file
    saved, and a fresh process (as the next `heli train --compile` is) loads it instead of compiling."""
    loss, batch = loss_and_batch
    notes: list[str] = []
    rng = torch.get_rng_state()
    objective = CompiledLoss(loss, tmp_path, notes.append)
    got = objective(batch.clone())
    assert objective.compiled is True and len(notes) == 1 and notes[0].startswith("compiling the SAC loss")
    (saved,) = tmp_path.iterdir()
    assert saved.name == f"sac_loss-{digest(loss, batch)}.bin"
    for name, want in zip(LOSS_TERMS, _eager_terms(loss, batch, rng), strict=True):
        assert abs(got[name] - want) <= RTOL * abs(want) + 1e-6, name
    torch.set_rng_state(rng)
    again = objective(batch.clone())  # the same random state: the same draws as the first call
    assert all(again[k] == got[k] for k in LOSS_TERMS)

    code = (f"import sys; sys.path.insert(0, {str(HERE)!r}); from pathlib import Path; "
            "from test_compiled import minute_loss; from agents.sac.compiled import CompiledLoss; "
            f"loss, batch = minute_loss(); c = CompiledLoss(loss, Path({str(tmp_path)!r}), lambda m: print('note:', m)); "
            "c(batch); print('compiled', c.compiled)")  # fmt: skip
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    lines = r.stdout.splitlines()  # (TorchRL logs a line of its own on stdout)
    assert lines[-1] == "compiled True" and not any(line.startswith("note:") for line in lines), lines


def test_agrees_catches_a_wrong_value_and_a_wrong_gradient_and_leaves_no_trace(loss_and_batch):
    loss, batch = loss_and_batch
    rng = torch.get_rng_state()
    assert agrees(loss_terms, loss, batch)
    assert all(p.grad is None for p in loss.parameters()) and torch.equal(torch.get_rng_state(), rng)

    def scaled_value(loss, batch):
        return tuple(t * (1 + 10 * RTOL) for t in loss_terms(loss, batch))

    def scaled_gradient(loss, batch):  # the same values, every gradient 1.5 times eager's
        return tuple(t + 0.5 * (t - t.detach()) for t in loss_terms(loss, batch))

    assert not agrees(scaled_value, loss, batch)
    assert not agrees(scaled_gradient, loss, batch)


def test_the_file_name_follows_what_the_graph_was_traced_from(loss_and_batch):
    loss, batch = loss_and_batch
    loss.target_entropy  # noqa: B018  (registered on first use, as CompiledLoss does before its digest)
    assert digest(loss, batch) == digest(loss, batch.clone())
    smaller_batch = minute_loss(batch_size=128)
    smaller_critic = minute_loss(hidden=(32, 32))
    for other_loss, other_batch in (smaller_batch, smaller_critic):
        other_loss.target_entropy  # noqa: B018
        assert digest(other_loss, other_batch) != digest(loss, batch)


@pytest.mark.parametrize(
    "compile_to, note",
    [
        (RuntimeError("g++ not found\nthe rest of a compiler's log"), "torch.compile of the SAC loss failed (g++ not found)"),
        (lambda loss, batch: tuple(2 * t for t in loss_terms(loss, batch)), "the compiled SAC loss differs from the plain one"),
    ],
)  # fmt: skip
def test_a_failed_or_wrong_compile_trains_eager_and_says_so_in_one_line(
    compile_to, note, tmp_path, monkeypatch, loss_and_batch
):
    loss, batch = loss_and_batch

    def fake_compile(fn, args, **inductor):
        if isinstance(compile_to, Exception):
            raise compile_to
        return compile_to

    monkeypatch.setattr(aot, "compile_function", fake_compile)
    notes: list[str] = []
    objective = CompiledLoss(loss, tmp_path, notes.append)
    rng = torch.get_rng_state()
    got = objective(batch.clone())
    assert objective.compiled is False and notes[1:] == [f"{note}; training with the eager loss"]
    assert not any(tmp_path.iterdir())  # nothing saved
    want = _eager_terms(loss, batch, rng)
    assert all(torch.equal(got[k], w) for k, w in zip(LOSS_TERMS, want, strict=True))
    with pytest.raises(ValueError, match=r"compiled for batches of \[256\], not \[8\]"):
        objective(batch[:8])


def test_a_file_torch_cannot_load_is_compiled_again(tmp_path, monkeypatch, loss_and_batch):
    loss, batch = loss_and_batch
    loss.target_entropy  # noqa: B018
    path = tmp_path / f"sac_loss-{digest(loss, batch)}.bin"
    path.write_bytes(b"half a file")

    class Compiled:  # what aot.compile_function returns, without the minute of compiling
        def __call__(self, loss, batch):
            return loss_terms(loss, batch)

        def save_compiled_function(self, where):
            Path(where).write_bytes(b"compiled")

    monkeypatch.setattr(aot, "compile_function", lambda fn, args, **inductor: Compiled())
    notes: list[str] = []
    objective = CompiledLoss(loss, tmp_path, notes.append)
    objective(batch)
    assert notes[0].startswith(f"could not load the compiled SAC loss {path} (") and notes[0].endswith(
        "compiling it again"
    )
    assert objective.compiled is True and path.read_bytes() == b"compiled"
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # written under a temporary name, renamed


def test_a_second_process_waits_for_the_first_ones_compile_and_loads_it(tmp_path, monkeypatch):
    """Two callers of one file at once (two `heli train` runs, pytest's workers): one compiles, the other
    waits on the lock and loads its file; no lock file is left behind. (Threads: each opens the lock file
    itself, so their flock locks conflict as two processes' would.)"""

    class Compiled:
        def save_compiled_function(self, where):
            Path(where).write_text("compiled")

    compiling, compiles = threading.Event(), []

    def compile_slowly():
        compiles.append(1)
        compiling.set()
        time.sleep(1.0)  # the second caller arrives meanwhile
        return Compiled()

    monkeypatch.setattr(aot, "_load", lambda data: f"loaded {data.decode()}")
    path, results, notes = tmp_path / "f.bin", {}, {"first": [], "second": []}

    def call(name):
        results[name] = aot.load_or_compile(
            path, compile_slowly, lambda fn: True, notes[name].append, "thing", "plain"
        )

    first = threading.Thread(target=call, args=("first",))
    first.start()
    assert compiling.wait(30)
    call("second")
    first.join(30)
    assert (
        len(compiles) == 1
        and isinstance(results["first"], Compiled)
        and results["second"] == "loaded compiled"
    )
    assert notes["second"] == [f"another process is compiling the thing; waiting for it: {path}"]
    assert [p.name for p in tmp_path.iterdir()] == ["f.bin"]


def test_the_cache_follows_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv("HELI_MJ_CACHE", str(tmp_path / "mine"))
    assert aot.cache_dir() == tmp_path / "mine" / "compiled"
    monkeypatch.delenv("HELI_MJ_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert aot.cache_dir() == tmp_path / "xdg" / "heli-mj" / "compiled"


def test_relu_s_backward_keeps_a_float_not_a_bool_mask():
    """_ReluMaskAsFloat: where(relu(x) <= 0, 0, g) becomes g * sign(relu(x)), with the same values."""
    from torch.fx.experimental.proxy_tensor import make_fx

    def relu_backward(x, g):
        return torch.where(torch.relu(x) <= 0, torch.full([], 0.0), g)

    x = torch.tensor([-2.0, -0.0, 0.0, 1e-30, 0.5, 3.0])
    g = torch.tensor([1.0, 2.0, -3.0, 4.0, -5.0, 6.0])
    traced = make_fx(relu_backward, tracing_mode="fake")(x, g)
    compiled._ReluMaskAsFloat()(traced.graph)
    traced.recompile()
    targets = {n.target for n in traced.graph.nodes}
    aten = torch.ops.aten
    assert aten.where.self not in targets and aten.le.Scalar not in targets and aten.sign.default in targets
    assert torch.equal(traced(x, g), relu_backward(x, g))
