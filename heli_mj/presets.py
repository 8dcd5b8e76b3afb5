"""One way to pick a model from a task option: None (the default preset), a preset name, or an instance."""

from __future__ import annotations


def from_option(spec, presets: dict, default: str, types: tuple[type, ...], what: str, instance_hint: str):
    """presets[default] for None, presets[spec] for a known name, spec itself if it is one of `types`.

    Raises:
        ValueError: for anything else, naming the value and the choices.
    """
    if spec is None:
        return presets[default]
    if isinstance(spec, types):
        return spec
    if isinstance(spec, str) and spec in presets:
        return presets[spec]
    raise ValueError(f"unknown {what} {spec!r}; choose one of {sorted(presets)} or pass a {instance_hint}")
