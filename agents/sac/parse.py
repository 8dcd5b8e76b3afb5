"""The text parsers of `heli train`'s and `heli tune`'s flags: each reads one TrainConfig field's value from
the command line's text and raises ValueError, naming what it expected, on bad text."""

from __future__ import annotations

import json


def parse_int_list(text: str) -> tuple[int, ...]:
    """Comma-separated positive integers (layer sizes) like 128,128."""
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"expected comma-separated integers like 128,128, got {text!r}") from None
    if not values or min(values) <= 0:
        raise ValueError(f"layer sizes must be positive, got {text!r}")
    return values


def parse_task_list(text: str) -> tuple[str, ...]:
    """Comma-separated task names like hover,track (checked against the tasks by TrainConfig)."""
    values = tuple(v.strip() for v in text.split(",") if v.strip())
    if not values:
        raise ValueError(f"expected comma-separated task names like hover,track, got {text!r}")
    return values


def parse_auto_or_float(text: str) -> str | float:
    """ "auto" or a number."""
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise ValueError(f"expected auto or a number, got {text!r}") from None


def parse_json_object(text: str) -> dict:
    """A JSON object, e.g. {"actuators": "servo"}."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as e:
        raise ValueError(f"expected a JSON object, got {text!r} ({e.msg})") from None
    if not isinstance(value, dict):
        raise ValueError(f"expected a JSON object, got {text!r}")
    return value


def parse_bool(text: str) -> bool:
    """1, true or yes (any case) for True; anything else False."""
    return text.lower() in ("1", "true", "yes")
