"""Apply ``--set key=value`` strings onto a settings dataclass, with type checks."""

from __future__ import annotations

import dataclasses
import math
import numbers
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


def _check_value(raw: Any, current: Any, key: str) -> Any:
    """A value given as itself (the API), not as ``--set`` text, checked against the setting's type.

    NumPy numbers count as numbers and NumPy booleans as booleans; a whole-number setting takes a
    whole number only; a setting whose default is None takes what it is given.
    """
    import numpy as np  # (only when the API gives values: the package imports no NumPy up front)

    if current is None or not isinstance(current, (bool, int, float, str)):
        return raw
    is_bool = isinstance(raw, (bool, np.bool_))
    if isinstance(current, bool):
        if is_bool:
            return bool(raw)
    elif isinstance(current, (int, float)) and isinstance(raw, numbers.Real) and not is_bool:
        value = float(raw)  # (finite: checked in apply_overrides, for text too)
        if not isinstance(current, int) or not math.isfinite(value):
            return value
        if value.is_integer():
            return int(value)
    kind = {bool: "true or false", int: "a whole number", float: "a number"}.get(type(current), "text")
    raise OptionError(f"--set {key}: must be {kind}, got {raw!r}")


def setting_fields(settings: Any) -> list[dataclasses.Field]:
    """The fields ``--set`` reaches on a settings dataclass (or its class).

    Grouped settings (the default profile's :class:`~motionscope.motion.settings.DefaultSettings`) list
    the fields of every group through ``setting_fields()``; a flat dataclass its own fields.
    """
    grouped = getattr(settings, "setting_fields", None)
    return list(grouped()) if callable(grouped) else list(dataclasses.fields(settings))


#: Number settings that take negative values although their default is not negative.
SIGNED_SETTINGS = frozenset({"split_motion_px"})  # < 0: parts split by the gap alone


def apply_overrides(settings: T, overrides: dict[str, str]) -> T:
    """Return a copy of dataclass ``settings`` with ``overrides`` applied (unknown keys are errors).

    A number setting whose value in ``settings`` (its default, for every caller here) is not negative
    (sizes, counts, levels, fractions: all but a few, :data:`SIGNED_SETTINGS`) takes no negative value.
    """
    names = {f.name for f in setting_fields(settings)}
    changes = {}
    for key, raw in overrides.items():
        if key not in names:
            raise OptionError(f"unknown setting {key!r} for this profile; known: {', '.join(sorted(names))}")
        current = getattr(settings, key)
        value = _convert(raw, current, key) if isinstance(raw, str) else _check_value(raw, current, key)
        number = all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (current, value))
        if number and not math.isfinite(value):
            raise OptionError(f"--set {key}: must be a finite number, got {raw!r}")
        if number and current >= 0 and value < 0 and key not in SIGNED_SETTINGS:
            raise OptionError(f"--set {key}: must be >= 0, got {raw}")
        changes[key] = value
    return dataclasses.replace(settings, **changes)
