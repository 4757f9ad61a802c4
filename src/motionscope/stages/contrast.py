"""Moved to :mod:`motionscope.contrast` (alias kept for one release)."""

from .._aliases import alias_module

alias_module(__name__)
