"""The compile cache trusts only this user's files (agents.sac.aot, agents.sac.trust): a planted file runs
nothing, the folders are private, and the compile lock follows no link and waits a bounded time."""

from __future__ import annotations

import fcntl
import os
import pickle
import stat
import threading
import time
from pathlib import Path

import pytest

from agents.sac import aot, trust


class Payload:
    """A pickle that touches a marker file when it is unpickled: what a planted cache file would run."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


class Compiled:
    """What aot.compile_function returns, without compiling."""

    def __call__(self) -> str:
        return "compiled"

    def save_compiled_function(self, where) -> None:
        Path(where).write_bytes(b"compiled")


def _call(path: Path, notes: list[str]):
    return aot.load_or_compile(path, Compiled, lambda fn: True, notes.append, "thing", "running plain")


def _plant(tmp_path: Path) -> tuple[Path, Path]:
    folder = tmp_path / "cache" / "compiled"
    folder.mkdir(parents=True, mode=0o700)
    os.chmod(folder, 0o700)
    marker = tmp_path / "ran"
    path = folder / "f.bin"
    path.write_bytes(pickle.dumps(Payload(marker)))
    os.chmod(path, 0o600)
    return path, marker


def _other_owner(path: Path, monkeypatch) -> None:
    if os.geteuid() == 0:
        os.chown(path, 65534, 65534)
    else:  # the owner check's uid, as another user's file would meet it
        monkeypatch.setattr(trust, "current_uid", lambda: os.getuid() + 1)


@pytest.mark.parametrize(
    "plant, why",
    [
        (lambda path, mp: os.chmod(path, 0o666), "it is writable by everyone (mode 0666)"),
        (lambda path, mp: os.chmod(path, 0o620), "it is writable by its group (mode 0620)"),
        (
            lambda path, mp: os.chmod(path.parent, 0o777),
            "its folder {folder} is writable by everyone (mode 0777)",
        ),
        (lambda path, mp: _other_owner(path, mp), "it is owned by user"),
    ],
    ids=["world-writable file", "group-writable file", "world-writable folder", "another user's file"],
)
def test_a_planted_file_is_refused_in_one_line_and_nothing_in_it_runs(tmp_path, monkeypatch, plant, why):
    path, marker = _plant(tmp_path)
    plant(path, monkeypatch)
    notes: list[str] = []
    fn = _call(path, notes)
    assert not marker.exists(), "the planted file's payload ran"
    assert fn() == "compiled"
    private = aot.private_dir() / path.name
    assert notes[0].startswith(f"refusing the compiled thing {path}: {why.format(folder=path.parent)}")
    assert notes[0].endswith(f"compiling it into a private folder instead: {private}")
    assert "\n" not in notes[0]
    assert private.read_bytes() == b"compiled" and stat.S_IMODE(private.parent.stat().st_mode) == 0o700
    assert path.read_bytes() == pickle.dumps(Payload(marker))  # the planted file is left as it was


def test_a_symbolic_link_in_the_cache_is_refused(tmp_path):
    path, marker = _plant(tmp_path)
    real = tmp_path / "elsewhere.bin"
    path.rename(real)
    path.symlink_to(real)
    notes: list[str] = []
    assert _call(path, notes)() == "compiled"
    assert not marker.exists() and notes[0].startswith(
        f"refusing the compiled thing {path}: it is a symbolic link"
    )


def test_this_user_s_own_file_loads(tmp_path, monkeypatch):
    path, _ = _plant(tmp_path)
    path.write_bytes(b"mine")
    monkeypatch.setattr(aot, "_load", lambda data: lambda: f"loaded {data.decode()}")
    notes: list[str] = []
    assert _call(path, notes)() == "loaded mine" and notes == []


def test_the_cache_s_folders_are_made_private_whatever_the_umask(tmp_path):
    path = tmp_path / "cache" / "compiled" / "f.bin"
    umask = os.umask(0)
    try:
        assert _call(path, [])() == "compiled"
    finally:
        os.umask(umask)
    assert [stat.S_IMODE(p.stat().st_mode) for p in (path.parent.parent, path.parent)] == [0o700, 0o700]
    assert stat.S_IMODE(path.stat().st_mode) == 0o600


def test_a_held_compile_lock_times_out_in_one_line_naming_its_holder(tmp_path, monkeypatch):
    path = tmp_path / "compiled" / "f.bin"
    path.parent.mkdir(mode=0o700)
    lock = path.parent / f".{path.name}.lock"
    fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o600)
    os.write(fd, b"4242 otherhost\n")
    fcntl.flock(fd, fcntl.LOCK_EX)  # a compiling run suspended with Ctrl-Z
    monkeypatch.setattr(aot, "COMPILE_LOCK_TIMEOUT_S", 0.5, raising=False)
    notes: list[str] = []
    result: list = []
    waiter = threading.Thread(target=lambda: result.append(_call(path, notes)), daemon=True)
    start = time.monotonic()
    waiter.start()
    waiter.join(20)
    try:
        assert not waiter.is_alive(), "still waiting for the held lock"
        assert time.monotonic() - start < 10 and result[0]() == "compiled"
        assert notes[-2] == (
            f"the compile lock {lock} is still held by pid 4242 on otherhost after 0.5 s (COMPILE_LOCK_TIMEOUT_S); "
            "compiling the thing without waiting"
        )
        assert os.pread(fd, 100, 0) == b"4242 otherhost\n"  # the holder's lock file is not taken over
    finally:
        os.close(fd)


def test_the_lock_names_its_holder_while_held(tmp_path):
    path = tmp_path / "compiled" / "f.bin"
    seen: list[str] = []

    class Peek(Compiled):
        def save_compiled_function(self, where) -> None:
            seen.append((path.parent / f".{path.name}.lock").read_text())
            super().save_compiled_function(where)

    aot.load_or_compile(path, Peek, lambda fn: True, [].append, "thing", "plain")
    assert seen == [f"{os.getpid()} {os.uname().nodename}\n"]
    assert sorted(p.name for p in path.parent.iterdir()) == ["f.bin"]


def test_a_dangling_symbolic_link_as_the_lock_is_refused_and_creates_nothing(tmp_path):
    path = tmp_path / "compiled" / "f.bin"
    path.parent.mkdir(mode=0o700)
    target = tmp_path / "anywhere" / "created"
    target.parent.mkdir()
    (path.parent / f".{path.name}.lock").symlink_to(target)
    notes: list[str] = []
    assert _call(path, notes)() == "compiled"
    assert not target.exists()
    assert any(n.startswith("refusing the compile lock: ") and "is a symbolic link" in n for n in notes)


def test_the_cache_is_pruned_to_its_size_limit_least_recently_used_first(tmp_path, monkeypatch):
    folder = tmp_path / "compiled"
    folder.mkdir(mode=0o700)
    old = [folder / f"sac_loss-{i:032x}.bin" for i in range(4)]
    for i, p in enumerate(old):
        p.write_bytes(b"x" * 1000)
        os.utime(p, ns=(10**18 + i, 10**18 + i))  # old[0] the least recently used
    (folder / "notes.txt").write_bytes(b"y" * 5000)  # not a compiled file: never pruned
    monkeypatch.setattr(aot, "CACHE_MAX_BYTES", 2500)
    notes: list[str] = []
    path = folder / f"aero_step-{'f' * 32}.bin"
    assert _call(path, notes)() == "compiled"
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        ["notes.txt", old[2].name, old[3].name, path.name]
    )
    assert notes[-1].startswith(f"removed 2 least recently used compiled files from {folder}")
