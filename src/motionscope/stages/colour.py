"""Moved to :mod:`motionscope.recognition.colour` (alias kept for one release)."""

from .._aliases import alias_module

alias_module(__name__)
