"""Functions compiled ahead of time by torch once per machine, kept on disk and checked each time they load.

`torch.compile(fullgraph=True).aot_compile` traces a function into one Inductor graph; torch's
`save_compiled_function` / `torch.compiler.load_compiled_function` keep it in a file, so a later process loads
it in a few seconds instead of tracing and compiling it again (tens of seconds). The saved functions check no
guards (torch cannot save guards on every object the traced code reads), so two things stand in for them:

- the file's name is a digest of what the graph was traced from: this module's FORMAT, the versions, the
  machine (`machine_key`), and what the caller adds (shapes, constants, the source files it traces);
- before a process uses a loaded or freshly compiled function, the caller's `check` compares it with the
  plain Python function on the process's first input; a file that fails is compiled again, and a compile
  that fails (no C++ compiler, say) or does not agree leaves the caller on its plain path, with one line
  saying so (`note`).

What torch loads from such a file runs as code, so a file is loaded only where it and its folder belong to
this user and no one else may write them (ssh's rule for its keys; `agents.sac.trust`); the cache's folders
are made 0700. A refused file is named in one line, nothing in it is read, and the function is compiled into
a private folder of the process's own instead.

Files are written to a temporary name and renamed, so a process beside (an evaluation worker) never reads a
half-written one; a process that finds another compiling the same file waits for it (at most
COMPILE_LOCK_TIMEOUT_S, then the lock's holder is named and it compiles on its own) and loads the result
instead of compiling it a second time (two `heli train` runs started together, pytest's workers). Users:
`agents.sac.compiled` (TorchRL's SAC loss) and `agents.sac.compiled_aero` (the batched aero, a kernel for
`heli_mj.batched.BatchedHelicopter`).
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import importlib
import io
import os
import platform
import re
import shutil
import socket
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path

import torch

from agents.errors import UnsafePath
from agents.sac import trust

FORMAT = 3
"""Bumped when what a compiled file holds changes: a new format never loads an old file."""


def cache_dir() -> Path:
    """Where compiled functions are kept: $HELI_MJ_CACHE, else $XDG_CACHE_HOME/heli-mj, else ~/.cache/heli-mj;
    the files go in its `compiled` folder."""
    root = os.environ.get("HELI_MJ_CACHE")
    if not root:
        root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "heli-mj"
    return Path(root) / "compiled"


def machine_key() -> list:
    """What every compiled graph depends on besides its own inputs: the versions of Python and torch, the
    machine's architecture, the instruction set torch compiles for, and torch's thread count."""
    return [FORMAT, sys.version, torch.__version__, platform.machine(),
            torch.backends.cpu.get_cpu_capability(), torch.get_num_threads()]  # fmt: skip


def source_key(files: Iterable[Path]) -> str:
    """A digest of these source files: a traced graph holds their arithmetic, and no guard would notice an
    edit."""
    h = hashlib.blake2b(digest_size=16)
    for path in files:
        h.update(Path(path).read_bytes())
    return h.hexdigest()


def digest(parts: list) -> str:
    """The file name's digest of `parts` (their repr)."""
    return hashlib.blake2b(repr(parts).encode(), digest_size=16).hexdigest()


def compile_function(fn: Callable, args: tuple, kwargs: dict | None = None, **inductor) -> Callable:
    """fn traced on (args, kwargs) into one graph with no guards and compiled ahead of time by Inductor;
    `inductor` patches torch._inductor.config while it compiles."""
    with (
        torch._dynamo.config.patch(enable_aot_compile=True),
        torch._inductor.config.patch(**inductor),
        warnings.catch_warnings(),
    ):
        # tensordict reads a torch setting that torch now calls deprecated: not the user's concern
        warnings.filterwarnings("ignore", "torch._dynamo.config.inline_inbuilt_nn_modules", FutureWarning)
        options = {"guard_filter_fn": torch.compiler.skip_all_guards_unsafe}
        return torch.compile(fn, fullgraph=True, options=options).aot_compile((args, kwargs or {}))


def load_or_compile(
    path: Path, compile: Callable[[], Callable], check: Callable[[Callable], bool], note: Callable[[str], None],
    what: str, fallback: str,
) -> Callable | None:  # fmt: skip
    """The compiled function kept at `path` if it is trusted, loads and passes `check`, else `compile()`'s if
    that passes (then saved at `path`); None where the compile fails or does not pass, the caller's cue to run
    plain.

    A file is trusted only where it and its folder are this user's and no one else may write them
    (`agents.sac.trust`); otherwise nothing in it is read, one line names it and why, and the function is
    compiled into a private folder of this process's instead (`private_dir`).

    Args:
        path: the file (`cache_dir() / f"{name}-{digest(...)}.bin"`).
        compile: makes the function (`compile_function(...)`).
        check: whether a function agrees with the plain one on this process's first input.
        note: where the one-line messages go (stderr, with the caller's prefix).
        what: what it is, for the messages ("SAC loss").
        fallback: what the caller does instead, ending the message of a failure ("training with the eager
            loss").
    """
    why = trust.folder_problem(path.parent)
    if why is not None:
        path = _refused(path, f"its folder {path.parent} is {why}", note, what)
    fn, path = _load_checked(path, check, note, what)
    if fn is not None:
        return fn
    with _compile_lock(path, note, what) as waited:
        if waited:  # another process compiled it meanwhile
            fn, path = _load_checked(path, check, note, what)
            if fn is not None:
                return fn
        note(f"compiling the {what} for this machine, once (tens of seconds; later runs load it): {path}")
        try:
            fn = compile()
        except Exception as e:  # no C++ compiler, an unsupported torch
            note(f"torch.compile of the {what} failed ({first_line(e)}); {fallback}")
            return None
        if not check(fn):
            note(f"the compiled {what} differs from the plain one; {fallback}")
            return None
        try:
            _save(fn, path)
        except OSError as e:
            note(f"could not save the compiled {what} ({e}); the next run compiles it again")
            return fn
        with contextlib.suppress(OSError):  # a file another process pruned meanwhile
            prune_cache(path, note)
        return fn


CACHE_MAX_BYTES = 256 * 2**20
"""The most the compiled files of one cache folder may take [bytes] (a SAC loss is about 2.5 MB, an aero
kernel less); beyond it the least recently used go (prune_cache)."""

CACHED_FILE = re.compile(r"[a-z_]+-[0-9a-f]{32}\.bin")
"""The names of the compiled files (`NAME-DIGEST.bin`): pruning deletes no other file."""


def prune_cache(kept: Path, note: Callable[[str], None]) -> list[str]:
    """Delete the least recently used compiled files (by modification time, which a load refreshes) beside
    `kept` until they take at most CACHE_MAX_BYTES, never `kept` itself nor a file not of CACHED_FILE's name
    or a link; says so in one line where it deleted any. Returns their names."""
    entries = [
        e
        for e in os.scandir(kept.parent)
        if CACHED_FILE.fullmatch(e.name) and e.is_file(follow_symlinks=False)
    ]
    files = sorted((e.stat(follow_symlinks=False).st_mtime_ns, e.stat(follow_symlinks=False).st_size, e.name)
                   for e in entries)  # fmt: skip
    total, removed = sum(size for _, size, _ in files), []
    for _, size, name in files:  # oldest first
        if total <= CACHE_MAX_BYTES:
            break
        if name != kept.name:
            (kept.parent / name).unlink(missing_ok=True)
            total -= size
            removed.append(name)
    if removed:
        note(f"removed {len(removed)} least recently used compiled files from {kept.parent} to keep it under "
             f"{CACHE_MAX_BYTES / 2**20:g} MiB (CACHE_MAX_BYTES)")  # fmt: skip
    return removed


def _refused(path: Path, why: str, note: Callable[[str], None], what: str) -> Path:
    """Say in one line that path is not loaded and why; the path to compile into instead (private_dir)."""
    private = private_dir() / path.name
    note(f"refusing the compiled {what} {path}: {why}; compiling it into a private folder instead: {private}")
    return private


def _load_checked(path: Path, check: Callable[[Callable], bool], note: Callable[[str], None],
                  what: str) -> tuple[Callable | None, Path]:  # fmt: skip
    """The function in path if there is one, it is trusted, loads and passes check, else None (saying why);
    and the path to compile into (a private one where path was refused)."""
    try:
        data = trust.read_trusted(path)
    except FileNotFoundError:  # no folder yet
        return None, path
    except UnsafePath as e:
        return None, _refused(path, str(e), note, what)
    if data is None:
        return None, path
    try:
        fn = _load(data)
    except Exception as e:  # a file torch cannot read is compiled again
        note(f"could not load the compiled {what} {path} ({first_line(e)}); compiling it again")
        return None, path
    if not check(fn):
        note(f"the compiled {what} {path} differs from the plain one; compiling it again")
        return None, path
    with contextlib.suppress(OSError):
        os.utime(path)  # used now: the last to be pruned
    return fn, path


_PRIVATE: list[Path] = []
"""This process's private folder for compiled files, once made (private_dir)."""


def private_dir() -> Path:
    """A folder of this process's own (mkdtemp: 0700, a name no one can guess), removed at exit: where a
    function is compiled when the cache's file or folder is refused."""
    if not _PRIVATE:
        _PRIVATE.append(Path(tempfile.mkdtemp(prefix="heli-mj-compiled-")))
        atexit.register(shutil.rmtree, _PRIVATE[0], ignore_errors=True)
    return _PRIVATE[0]


COMPILE_LOCK_TIMEOUT_S = 300.0
"""The longest a process waits for another's compile lock [s] (a compile takes tens of seconds); then it
says who holds it and compiles on its own."""

LOCK_POLL_S = 0.1
"""How often a waiting process tries the compile lock again [s]."""


@contextmanager
def _compile_lock(path: Path, note: Callable[[str], None], what: str) -> Iterator[bool]:
    """Held while path is compiled: an exclusive lock on `.NAME.lock` beside it (opened without following a
    link; it holds the holder's pid and host). Where another process holds it, says so and waits, at most
    COMPILE_LOCK_TIMEOUT_S, then names the holder and goes on unlocked; yields whether it waited and got the
    lock (the caller then looks for that process's file).

    The lock file is removed once the compiled file is in place, and the folders too where it made them and
    nothing was saved, so nothing is left behind. Where locks are unavailable (no fcntl, a folder that
    cannot be written) it yields False and processes compile side by side, as they would without it."""
    lock = path.parent / f".{path.name}.lock"
    try:
        import fcntl

        made = trust.make_private_dirs(path.parent)
        fd = trust.open_no_follow(lock, os.O_RDWR | os.O_CREAT)
    except UnsafePath as e:
        note(f"refusing the compile lock: {e}; compiling the {what} without it")
        yield False
        return
    except (ImportError, OSError):
        yield False
        return
    waited = None
    try:
        waited = _acquire(fd, fcntl, path, note, what)
        if waited is not None:
            with contextlib.suppress(OSError):  # the holder's name is for messages only
                os.ftruncate(fd, 0)
                os.pwrite(fd, f"{os.getpid()} {socket.gethostname()}\n".encode(), 0)
        yield bool(waited)
    finally:
        with contextlib.suppress(OSError):
            if waited is not None:
                lock.unlink()  # before the unlock: a process arriving later finds the compiled file first
            for folder in made:  # a compile that saved nothing leaves no empty folder (only empty ones go)
                folder.rmdir()
        os.close(fd)


def _acquire(fd: int, fcntl, path: Path, note: Callable[[str], None], what: str) -> bool | None:
    """Take the lock on fd: False where it was free, True after waiting for its holder, None where the holder
    kept it past COMPILE_LOCK_TIMEOUT_S (said in one line naming the holder)."""
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return False
    except BlockingIOError:
        pass
    note(f"another process is compiling the {what}; waiting for it: {path}")
    deadline = time.monotonic() + COMPILE_LOCK_TIMEOUT_S
    while time.monotonic() < deadline:
        time.sleep(LOCK_POLL_S)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return True
        except BlockingIOError:
            continue
    holder = os.pread(fd, 200, 0).decode(errors="replace").split()
    who = f"pid {holder[0]} on {holder[1]}" if len(holder) >= 2 else "a process that did not say which"
    note(
        f"the compile lock {path.parent / ('.' + path.name + '.lock')} is still held by {who} after "
        f"{COMPILE_LOCK_TIMEOUT_S:g} s (COMPILE_LOCK_TIMEOUT_S); compiling the {what} without waiting"
    )
    return None


_MODULE_GLOBAL = re.compile(r"'(___module_([A-Za-z0-9_]+?)_\d+_c\d+)'")
"""A module Dynamo installed as a global of the traced code (torch, for numpy code), named by the module and
its id in the compiling process: `load_compiled_function` asks for it by that name."""


def _load(data: bytes) -> Callable:
    """The compiled function in a file's content (a trusted one: loading it runs code it holds). Where its code reads modules Dynamo installed as globals
    (`___module_torch_<id>_c0` for traced numpy code), torch names them in its refusal and they are passed
    in as `f_globals`."""
    try:
        return torch.compiler.load_compiled_function(io.BytesIO(data))
    except RuntimeError as e:
        modules = _MODULE_GLOBAL.findall(str(e))
        if not modules:
            raise
    f_globals = {name: importlib.import_module(module) for name, module in modules}
    return torch.compiler.load_compiled_function(io.BytesIO(data), f_globals=f_globals)


def _save(fn, path: Path) -> None:
    """fn's compiled file at path, written under a temporary name in its folder (0600: mkstemp's) and renamed
    into place."""
    trust.make_private_dirs(path.parent)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        fn.save_compiled_function(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


@contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """torch at this many intra-op threads inside the block (Inductor writes the count into its kernels)."""
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(before)


def first_line(e: BaseException) -> str:
    """The first line of an exception's message, or its type's name where it has none."""
    text = str(e).strip()
    return text.splitlines()[0] if text else type(e).__name__
