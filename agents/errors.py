"""The agents' typed errors, in a module that imports nothing heavy (no torch, no optuna).

Each is raised where the decision is made and caught by its type: the command line (heli/cli.py) reports
them in one line without loading torch just to name one.
"""

from __future__ import annotations


def cause_of(error: BaseException | None, kind: type[BaseException]) -> BaseException | None:
    """The first error of `kind` in the error's chain of causes and contexts (what a library made of a Ctrl-C,
    a full disk or a lost database connection), or None."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, kind):
            return error
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return None


class ControllerError(ValueError):
    """A controller spec that names no controller, or a controller that does not fit the environment (the
    LQR in the gains action mode)."""


class CheckpointError(ValueError):
    """A policy or training checkpoint that is missing, unreadable, or of the wrong kind."""


class StorageError(Exception):
    """An Optuna storage that cannot be opened or reached, or that fails mid-study: reported in one line
    (the URL's password hidden)."""


class UnsafePath(ValueError):
    """A file or folder that may have been planted or redirected by someone else: a symbolic link where heli
    writes its own file, or a cached file another user owns or may write (agents.sac.trust)."""


class TrainingInterrupted(KeyboardInterrupt):
    """Training stopped at a signal (SIGINT or SIGTERM) after saving its checkpoint; `signum` says which (the
    command line exits 128 + signum: 130 for Ctrl-C, 143 for SIGTERM)."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


class TrainingDiverged(Exception):
    """A training whose losses or weights became NaN or infinite: stopped, its last checkpoint kept."""
