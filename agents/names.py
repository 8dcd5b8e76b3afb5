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


def display_name(spec: str) -> str:
    """A controller's name for a title or a file name, never a path: a built-in as it is, a policy file by its
    stem ("sac:policies/heli_sac.pt" -> "heli_sac"), a run's policy_best/policy_last with its run folder
    ("sac:runs/minute_seed3/policy_best.pt" -> "minute_seed3-policy_best"), python:MODULE:FACTORY by the
    module's last name and the factory."""
    if spec in BUILT_IN:
        return spec
    kind, _, rest = spec.partition(":")
    if kind == "python":
        module, _, factory = rest.rpartition(":")
        stem = module.replace("\\", "/").rsplit("/", 1)[-1].removesuffix(".py").rsplit(".", 1)[-1]
        return f"{stem}-{factory}"
    parts = rest.replace("\\", "/").rstrip("/").split("/")
    stem = parts[-1].rsplit(".", 1)[0] if "." in parts[-1] else parts[-1]
    if stem.startswith("policy_") and len(parts) > 1:
        return f"{parts[-2]}-{stem}"
    return stem


def controller_choices() -> str:
    """The controllers as a help text says them: \"trim, lqr, ... or onnx:PATH\"."""
    return f"{', '.join(CONTROLLERS[:-1])} or {CONTROLLERS[-1]}"
