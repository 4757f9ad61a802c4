"""Moved to :mod:`motionscope.motion.motion_segmentation` (alias kept for one release)."""

from .._aliases import alias_module

alias_module(__name__)
