"""Apply ``--set key=value`` strings onto a settings dataclass, with type checks."""

from __future__ import annotations

import dataclasses
from typing import Any, TypeVar

from ..errors import OptionError

T = TypeVar("T")


def _convert(raw: str, current: Any, key: str) -> Any:
    try:
        if isinstance(current, bool):
            low = raw.strip().lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError(raw)
        if isinstance(current, int):
            return int(raw)
        if isinstance(current, float):
            return float(raw)
        if current is None or isinstance(current, str):
            return raw
    except ValueError:
        raise OptionError(f"--set {key}: {raw!r} is not a valid {type(current).__name__}") from None
    raise OptionError(f"--set {key}: this setting cannot be set from the command line")


def setting_fields(settings: Any) -> list[dataclasses.Field]:
    """The fields ``--set`` reaches on a settings dataclass (or its class).

    Grouped settings (the default profile's :class:`~motionscope.motion.settings.DefaultSettings`) list
    the fields of every group through ``setting_fields()``; a flat dataclass its own fields.
    """
    grouped = getattr(settings, "setting_fields", None)
    return list(grouped()) if callable(grouped) else list(dataclasses.fields(settings))


def apply_overrides(settings: T, overrides: dict[str, str]) -> T:
    """Return a copy of dataclass ``settings`` with ``overrides`` applied (unknown keys are errors)."""
    names = {f.name for f in setting_fields(settings)}
    changes = {}
    for key, raw in overrides.items():
        if key not in names:
            raise OptionError(f"unknown setting {key!r} for this profile; known: {', '.join(sorted(names))}")
        changes[key] = _convert(raw, getattr(settings, key), key) if isinstance(raw, str) else raw
    return dataclasses.replace(settings, **changes)
