"""Moved to :mod:`motionscope.motion.ego_motion` (alias kept for one release)."""

from .._aliases import alias_module

alias_module(__name__)
