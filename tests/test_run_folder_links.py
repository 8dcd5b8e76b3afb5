"""A run folder cannot be redirected (agents.sac.io.folder_lock, agents.sac.replay, agents.sac.trust): a
symbolic link where the training writes is refused and its target left untouched, and pruning the replay
folder deletes only the files the training wrote."""

from __future__ import annotations

import pytest
import torch
from helpers import TRAIN_TINY, one_line_error, run_heli
from tensordict import TensorDict
from torchrl.data import LazyTensorStorage, ReplayBuffer

from agents.errors import UnsafePath
from agents.sac.io import LOCK_NAME, folder_lock
from agents.sac.replay import prune_replay, save_replay


def test_a_lock_link_is_refused_and_its_target_untouched(tmp_path):
    target = tmp_path / "precious.txt"
    target.write_text("a user's file\n")
    out = tmp_path / "run"
    out.mkdir()
    (out / LOCK_NAME).symlink_to(target)
    with pytest.raises(
        UnsafePath, match=f"^{out / LOCK_NAME} is a symbolic link; refusing to write through it"
    ):
        with folder_lock(out):
            pass
    assert target.read_text() == "a user's file\n"


def test_a_dangling_lock_link_creates_nothing(tmp_path):
    target = tmp_path / "nowhere"
    out = tmp_path / "run"
    out.mkdir()
    (out / LOCK_NAME).symlink_to(target)
    with pytest.raises(UnsafePath), folder_lock(out):
        pass
    assert not target.exists()


@pytest.mark.slow
def test_heli_train_refuses_a_replay_link_in_one_line_and_leaves_its_target(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "thesis.tex").write_text("years of work\n")
    out = tmp_path / "run"
    out.mkdir()
    (out / "replay").symlink_to(elsewhere)
    r = run_heli("train", "--frames", "300", "--out", str(out), *TRAIN_TINY, timeout=300)
    assert r.returncode == 2, r.stderr[-2000:]
    assert one_line_error(r).startswith(f"heli train: error: {out / 'replay'} is a symbolic link; ")
    assert [p.name for p in elsewhere.iterdir()] == ["thesis.tex"]
    assert (elsewhere / "thesis.tex").read_text() == "years of work\n"


def _buffer(rows: int) -> ReplayBuffer:
    buffer = ReplayBuffer(storage=LazyTensorStorage(1000))
    buffer.extend(TensorDict({"x": torch.arange(float(rows))}, batch_size=[rows]))
    return buffer


def test_pruning_deletes_only_the_files_the_training_wrote(tmp_path):
    out = tmp_path / "run"
    first = save_replay(_buffer(10), out, 10)
    replay = out / "replay"
    (replay / "notes.txt").write_text("mine\n")
    (replay / "replay_0000000005.pt").write_bytes(b"a user's file of the training's name")
    second = save_replay(_buffer(20), out, 20)
    prune_replay(out, keep=second["file"])
    assert sorted(p.name for p in replay.iterdir()) == [
        "notes.txt", "replay_0000000005.pt", "replay_0000000020.pt", "written.json"
    ]  # fmt: skip
    assert (replay / "notes.txt").read_text() == "mine\n" and first["file"] == "replay/replay_0000000010.pt"


def test_pruning_keeps_a_recorded_file_the_user_changed(tmp_path):
    out = tmp_path / "run"
    first = save_replay(_buffer(10), out, 10)
    (out / first["file"]).write_bytes(b"the user's now")
    second = save_replay(_buffer(20), out, 20)
    prune_replay(out, keep=second["file"])
    assert (out / first["file"]).read_bytes() == b"the user's now"


def test_pruning_refuses_a_replay_link(tmp_path):
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "replay_0000000010.pt").write_bytes(b"not the training's")
    out = tmp_path / "run"
    out.mkdir()
    (out / "replay").symlink_to(elsewhere)
    with pytest.raises(UnsafePath, match="is a symbolic link"):
        prune_replay(out, keep="replay/replay_0000000020.pt")
    assert [p.name for p in elsewhere.iterdir()] == ["replay_0000000010.pt"]
