"""Moved to :mod:`motionscope.recognition.recogniser` (alias kept for one release)."""

from .._aliases import alias_module

alias_module(__name__)
