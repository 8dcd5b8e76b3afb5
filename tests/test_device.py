"""`heli train --device`: cpu (the default) trains exactly as without the flag, and a device that is not here
or is no device at all is one line and exit status 2."""

from __future__ import annotations

import pytest
from helpers import TRAIN_TINY, heli

torch = pytest.importorskip("torch")


def _weights(path) -> dict:
    return torch.load(path, weights_only=True)["actor"]


def test_device_cpu_trains_the_same_weights_bit_for_bit(tmp_path, run_heli):
    """The same tiny seed with and without --device cpu: every saved actor tensor identical, and the checkpoint's
    critics too (networks, replay buffer and loss stayed where they were)."""
    runs = {}
    for name, extra in (("default", []), ("cpu", ["--device", "cpu"])):
        out = tmp_path / name
        r = run_heli("train", "--frames", "300", "--eval-every", "300", "--seed", "3", "--out", str(out), *TRAIN_TINY,
                     *extra)  # fmt: skip
        assert r.returncode == 0, r.stderr
        runs[name] = out
    a, b = _weights(runs["default"] / "policy_last.pt"), _weights(runs["cpu"] / "policy_last.pt")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    la = torch.load(runs["default"] / "checkpoint.pt", weights_only=True)["loss"]
    lb = torch.load(runs["cpu"] / "checkpoint.pt", weights_only=True)["loss"]
    assert la.keys() == lb.keys() and all(torch.equal(la[k], lb[k]) for k in la)


@pytest.mark.parametrize(
    ("device", "message"),
    [
        ("cuda:0", "heli train: error: --device cuda:0: no such device here (torch sees 0 CUDA device(s))"),
        ("tpu", "heli train: error: --device must be cpu, cuda or cuda:K, got 'tpu'"),
    ],
)
def test_a_device_that_is_not_here_is_one_line_and_exit_2(tmp_path, capsys, device, message):
    if device.startswith("cuda") and torch.cuda.is_available():
        pytest.skip("a CUDA device is here")
    out = tmp_path / "run"
    rc, err, _ = heli(capsys, "train", "--frames", "300", "--device", device, "--out", str(out), *TRAIN_TINY)
    assert (rc, err) == (2, [message])
    assert not out.exists()
