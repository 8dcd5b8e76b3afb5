"""The controllers a command line names, in a module that imports nothing (the parser's help reads them;
agents.controllers builds them)."""

from __future__ import annotations

BUILT_IN = ("trim", "lqr", "lqi", "lqr_oracle")
"""The controllers without a file, named as they are."""
CONTROLLERS = (*BUILT_IN, "sac:PATH", "onnx:PATH", "python:MODULE:FACTORY")
"""The controllers a command line names: action zero, the LQR, the LQR with integral action, the LQR told
each episode's airframe and steady wind (a ceiling, not a flyable controller), a `heli train` policy file (or a shipped
policy's name, `sac:hover_sac`: agents/policies), an ONNX export, a factory of one's own controller (agents.custom)."""


def spec_of(name: str) -> str:
    """The --controller of a controller a table or a claim names: a built-in as it is, a shipped policy
    (its file name, with or without .pt) as sac:policies/NAME.pt."""
    return name if name in BUILT_IN else f"sac:policies/{name.removesuffix('.pt')}.pt"


def controller_choices() -> str:
    """The controllers as a help text says them: \"trim, lqr, ... or onnx:PATH\"."""
    return f"{', '.join(CONTROLLERS[:-1])} or {CONTROLLERS[-1]}"
