"""Controllers of one's own (another library's policy) in the harness: per-observation or batched, and the
`python:MODULE:FACTORY` spec that loads one for `heli eval` and every other command that takes --controller.

A controller is an object with `act(observation) -> action`. Whether its `act` takes a batch (the batched
environment's observation dict, each entry (k, n), -> (k, a)) is its `batched` attribute: agents' own
controllers and policy files declare `batched = True`; one that does not declare it (an SB3 policy behind a
small adapter, a plain function) is flown one observation at a time (each entry (n,) -> (a,)), so any policy
scores without knowing of batches. A per-observation controller object is shared by the episodes of a batch:
hold no state across calls, or hand the harness a factory (env -> controller) to get one per environment.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from agents.errors import ControllerError

PYTHON_PREFIX = "python:"
"""The controller spec of a factory in Python: python:MODULE:FACTORY (MODULE dotted, or a .py file)."""


def takes_batches(controller, declared: bool | None = None) -> bool:
    """Whether to hand the controller a whole batch of observations: `declared` if given, else its own
    `batched` attribute (False when it declares none)."""
    if declared is not None:
        return declared
    return getattr(controller, "batched", False) is True


def per_observation(act: Callable[[dict], np.ndarray]) -> Callable[[dict], np.ndarray]:
    """A batch `act` from a per-observation one: each env's observation (entries (n,)) in turn, the actions
    stacked to (k, a)."""

    def act_batch(observation: dict) -> np.ndarray:
        count = len(next(iter(observation.values())))
        return np.stack(
            [
                np.asarray(act({key: value[i] for key, value in observation.items()}), dtype=float)
                for i in range(count)
            ]
        )

    return act_batch


@dataclass
class FunctionController:
    """A plain function observation -> action as a per-observation controller."""

    function: Callable[[dict], np.ndarray]
    name: str = "custom"
    batched = False

    def act(self, observation: dict) -> np.ndarray:
        return np.asarray(self.function(observation), dtype=float)


def as_controller(made, name: str):
    """What a factory returned, as a controller: an object with `act` as it is, a callable as a
    FunctionController."""
    if hasattr(made, "act"):
        return made
    if callable(made):
        return FunctionController(made, name)
    raise ControllerError(f"--controller {name}: the factory returned {type(made).__name__}, not a controller "
                          "(an object with act(observation) or a function observation -> action)")  # fmt: skip


def _module(source: str, spec: str):
    """The module a python: spec names: a .py file by its path, else a dotted module (the working folder first
    on the path, as `python -m` has it)."""
    try:
        if source.endswith(".py"):
            path = Path(source)
            if not path.is_file():
                raise ControllerError(f"--controller {spec}: no such file {source}")
            loader_spec = importlib.util.spec_from_file_location(path.stem, path)
            module = importlib.util.module_from_spec(loader_spec)
            loader_spec.loader.exec_module(module)
            return module
        if "" not in sys.path and str(Path.cwd()) not in sys.path:
            sys.path.insert(0, str(Path.cwd()))
        return importlib.import_module(source)
    except ImportError as e:
        raise ControllerError(f"--controller {spec}: cannot import {source}: {e}") from None


def load_factory(spec: str) -> Callable:
    """The factory a "python:MODULE:FACTORY" spec names: FACTORY(env) -> a controller (or a function
    observation -> action) for the environment it flies (a dm_control Environment or a
    heli_mj.batched_env.BatchedEnvironment; both carry `.definition`, the task's action mode and sizes).

    Raises:
        ControllerError: a spec of the wrong form, a module that does not import, no such factory.
    """
    source, _, factory_name = spec.removeprefix(PYTHON_PREFIX).rpartition(":")
    if not source or not factory_name.isidentifier():
        raise ControllerError(f"--controller must be python:MODULE:FACTORY, got {spec!r}")
    factory = getattr(_module(source, spec), factory_name, None)
    if not callable(factory):
        raise ControllerError(f"--controller {spec}: {source} has no function {factory_name}")
    return lambda env: as_controller(factory(env), spec)
