"""`heli train` on a disk that fills up: one line, exit 1, no partial files, and the last checkpoint with its
replay buffer still consistent and resumable. A real full file system: a small tmpfs (needs root and
mount; skipped elsewhere)."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest
import torch
from helpers import TRAIN_TINY as TINY
from helpers import fill, one_line_error, run_heli, small_disk

from agents.sac.replay import WRITTEN_NAME, check_replay

pytestmark = pytest.mark.skipif(os.geteuid() != 0 or shutil.which("mount") is None, reason="needs root")


def leftovers(run: Path) -> list[Path]:
    """Temporary files a failed write would leave (heli_mj.files.atomic_file names them .NAME.XXXX.tmp)."""
    return [p for p in run.rglob("*") if p.name.endswith(".tmp") or p.name.endswith(".tmp.mp4")]


@pytest.mark.slow
def test_disk_full_mid_run_keeps_the_last_checkpoint_resumable(tmp_path):
    with small_disk("400k") as disk:
        out = disk / "run"
        r = run_heli("train", "--frames", "6000", "--eval-every", "300", "--out", str(out), *TINY)
        assert r.returncode == 1, r.stderr[-2000:]
        line = one_line_error(r)
        assert line.startswith("heli train: error: cannot write ") and "No space left on device" in line
        assert f"the last checkpoint in {out} is intact: resume with --resume {out}" in line
        assert leftovers(out) == []
        state = torch.load(out / "checkpoint.pt", weights_only=True)
        saved = state["counters"]["frames"]
        assert 300 <= saved < 6000 and saved % 300 == 0
        check_replay(out, state["replay"])  # the replay file the checkpoint names, intact
        best = torch.load(
            out / "policy_best.pt", weights_only=True
        )  # the policy file: whole, the checkpoint's
        assert best["actor"].keys() == state["best_actor"].keys()
        assert all(torch.equal(best["actor"][k], v) for k, v in state["best_actor"].items())
        assert sorted(p.name for p in (out / "replay").iterdir()) == [
            Path(state["replay"]["file"]).name,
            WRITTEN_NAME,
        ]
        moved = Path(shutil.copytree(out, tmp_path / "run"))
    r = run_heli("train", "--resume", str(moved), "--frames", str(saved + 300))
    assert r.returncode == 0, r.stderr[-2000:]
    assert torch.load(moved / "checkpoint.pt", weights_only=True)["counters"]["frames"] == saved + 300


@pytest.mark.slow
def test_disk_full_at_the_first_checkpoint_is_one_line():
    """Room for the logs and the policy files but not the first replay file: no SIGBUS, no partial file."""
    with small_disk("100k") as disk:
        out = disk / "run"
        r = run_heli("train", "--frames", "600", "--eval-every", "300", "--out", str(out), *TINY)
        assert r.returncode == 1, r.stderr[-2000:]
        line = one_line_error(r)
        assert line == (
            f"heli train: error: cannot write {out}/replay/replay_0000000300.pt: No space left on device; "
            "no checkpoint was written"
        )
        assert leftovers(out) == [] and not (out / "replay").exists()  # nor the folder made for it
        assert not (out / "checkpoint.pt").exists()


WRITERS = {
    "eval": ["eval", "--controller", "trim", "--duration", "0.3", "--json", "DISK/out/e.json"],
    "render": ["render", "--start", "0,0,1", "--duration", "0.3", "--width", "320", "--height", "240",
               "--out", "DISK/v.mp4"],
    "record": ["record", "--start", "0,0,1", "--duration", "1", "--out", "DISK/r.rrd"],
    "plot": ["plot", "--duration", "0.3", "--out", "DISK/figures"],
    "export": ["export", "--controller", "sac:hover_sac", "--out", "DISK/p.onnx"],
}  # fmt: skip
"""A command line for each writer the user runs directly, its output on DISK (the checkpoint, replay and
policy files: the tests above; the tuning journal: test_journal.py; the screenshot: write_atomic, below)."""


def files_under(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("part_way", [False, True], ids=["full", "fills-part-way"])
@pytest.mark.parametrize("writer", list(WRITERS))
def test_a_failed_write_is_one_line_exit_1_and_keeps_the_previous_file(capsys, writer, part_way):
    """A full disk, before the write or part-way through it: one line, exit 1, no partial or temporary file,
    the previous good output byte for byte. `heli export` exited 2, as if the user had made a mistake;
    `heli record` hung forever when the disk filled part-way (blocked in the Rerun SDK's file sink, in a
    process of its own only: so it runs as one, with a time limit; the others in this one, 4x cheaper)."""
    from helpers import heli

    def run(argv: list[str]) -> tuple[int, str]:
        if writer == "record":
            r = run_heli(*argv, timeout=60)
            return r.returncode, (one_line_error(r) if r.returncode else "")
        rc, lines, _ = heli(capsys, *argv)
        assert rc == 0 or len(lines) == 1, lines
        return rc, "".join(lines)

    with small_disk("4m") as disk:
        argv = [a.replace("DISK", str(disk)) for a in WRITERS[writer]]
        assert run(argv)[0] == 0
        good = files_under(disk)
        size = max(len(b) for b in good.values())
        room = 4096 * (size // 2 // 4096) if part_way else 0
        if part_way and room == 0:
            pytest.skip(f"the {writer} output ({size} bytes) is under two pages: it cannot fail part-way")
        fill(disk, room)
        rc, line = run(argv)
        after = files_under(disk)
        after.pop("filler")
    assert rc == 1, line
    assert line.startswith(f"heli {writer}: error: cannot write {disk}/"), line
    assert "No space left on device" in line or "the disk is full" in line, line
    assert after == good  # nothing else written, nothing torn


def test_write_atomic_on_a_full_disk_keeps_the_previous_file():
    """The one helper behind the policy, checkpoint, figure, ONNX, journal-repair and screenshot writes."""
    from heli_mj.files import write_atomic

    with small_disk("64k") as disk:
        write_atomic(disk / "f.png", b"good")
        fill(disk, 8192)
        with pytest.raises(OSError, match="No space left on device") as e:
            write_atomic(disk / "f.png", b"x" * 40_000)
        assert e.value.filename == str(disk / "f.png")
        assert sorted(p.name for p in disk.iterdir()) == ["f.png", "filler"]
        assert (disk / "f.png").read_bytes() == b"good"


@pytest.mark.parametrize(
    "argv",
    [
        ["eval", "--json", "RO/e.json"],
        ["render", "--out", "RO/sub/v.mp4"],
        ["record", "--out", "RO/r.rrd"],
        ["plot", "--out", "RO/figures"],
        ["train", "--out", "RO/run"],
        ["tune", "--out", "RO/runs"],
    ],
    ids=lambda argv: argv[0],
)
def test_read_only_output_is_refused_before_any_work(capsys, argv):
    from helpers import heli

    with small_disk("64k", ",ro") as disk:
        rc, lines, _ = heli(capsys, *[a.replace("RO", str(disk)) for a in argv])
    assert rc == 2 and len(lines) == 1, lines
    assert f"cannot write in {disk} (permission denied or read-only)" in lines[0]


def test_check_recording_beside_a_read_only_recording_is_one_line_before_the_browser(capsys):
    """Its screenshot goes beside the recording by default: a read-only folder was a traceback."""
    from helpers import heli, tool

    with small_disk("2m") as disk:
        rrd = disk / "r.rrd"
        assert heli(capsys, "record", "--start", "0,0,1", "--duration", "0.3", "--out", str(rrd))[0] == 0
        subprocess.run(["mount", "-o", "remount,ro", str(disk)], check=True)
        rc, lines, _ = tool(capsys, "tools.check_recording", str(rrd))
        assert [p.name for p in disk.iterdir()] == ["r.rrd"]
    assert rc == 2 and lines == [
        f"python -m tools.check_recording: error: the screenshot {disk}/r.png: cannot write in {disk} (permission denied or "
        "read-only)"
    ]
