"""Profiles: which detector, which stages, in what order, with which settings.

Each profile is a module here exposing ``DESCRIPTION``, ``Settings`` (its settings dataclass; ``--set``
reaches the fields :func:`~motionscope.profiles._overrides.setting_fields` lists) and
``build(overrides: dict[str, str]) -> Detector``.
``overrides`` come from ``--set key=value`` on the command line; the profile validates them.
"""

from __future__ import annotations

import importlib

from ..errors import OptionError

PROFILES: dict[str, str] = {
    "default": "motionscope.profiles.default",
    "thesis": "motionscope.profiles.thesis",
}

#: The recogniser a profile uses unless ``--recogniser`` says otherwise: the thesis's method keeps the
#: thesis's colour rules and case base alone; the default profile adds the packaged learned detector.
DEFAULT_RECOGNISER: dict[str, str] = {"default": "learned", "thesis": "heuristics"}

#: The exposure lift a profile uses unless ``--exposure-floor`` says otherwise
#: (:class:`~motionscope.contrast.ExposureLift`; 0 = off): the thesis's method keeps the thesis's own
#: contrast step alone.
DEFAULT_EXPOSURE_FLOOR: dict[str, float] = {"default": 160.0, "thesis": 0.0}


def profile_names() -> list[str]:
    return sorted(PROFILES)


def build_detector(name: str, overrides: dict[str, str] | None = None):
    """Return a fresh detector for profile ``name``; raises :class:`OptionError` for unknown names."""
    if name not in PROFILES:
        raise OptionError(f"unknown profile {name!r}; choose one of: {', '.join(profile_names())}")
    module = importlib.import_module(PROFILES[name])
    return module.build(dict(overrides or {}))


def describe(name: str) -> str:
    if name not in PROFILES:
        raise OptionError(f"unknown profile {name!r}; choose one of: {', '.join(profile_names())}")
    return importlib.import_module(PROFILES[name]).DESCRIPTION


def setting_names(name: str) -> set[str]:
    """The ``--set`` keys of profile ``name``'s settings."""
    if name not in PROFILES:
        raise OptionError(f"unknown profile {name!r}; choose one of: {', '.join(profile_names())}")
    from ._overrides import setting_fields

    return {f.name for f in setting_fields(importlib.import_module(PROFILES[name]).Settings)}


def has_setting(name: str, key: str) -> bool:
    """Whether profile ``name``'s settings have a field ``key`` (e.g. ``figures``)."""
    return key in setting_names(name)
