"""One process per run folder: a second `heli train` on a folder in use is refused in one line, and the lock
of a process that died is taken over (agents.sac.io.folder_lock)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest
from helpers import TRAIN_TINY, heli

from agents.sac.io import LOCK_NAME, FolderInUse, folder_lock

HOLD = "import sys, time; from agents.sac.io import folder_lock\nwith folder_lock(sys.argv[1]):\n print('held', flush=True); time.sleep(300)"


@pytest.mark.slow
def test_a_second_train_on_a_folder_in_use_is_refused_and_a_dead_holders_lock_is_taken_over(tmp_path, capsys):
    out = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        before = sorted(p.name for p in out.iterdir())
        rc, lines, _ = heli(capsys, "train", "--frames", "200", "--out", str(out), *TRAIN_TINY)
        assert rc == 2 and lines == [f"heli train: error: {out} is in use by another process (pid {holder.pid}); "
                                     "wait for it to finish, or pick another --out"]  # fmt: skip
        assert sorted(p.name for p in out.iterdir()) == before == [LOCK_NAME]  # nothing written
        with pytest.raises(FolderInUse, match=f"pid {holder.pid}"):
            with folder_lock(out):
                pass
    finally:
        os.kill(holder.pid, signal.SIGKILL)  # dies holding it: the kernel drops the lock, the file stays
        holder.wait()
    assert (out / LOCK_NAME).read_text().strip() == str(holder.pid)
    with folder_lock(out):
        assert (out / LOCK_NAME).read_text().strip() == str(os.getpid())
