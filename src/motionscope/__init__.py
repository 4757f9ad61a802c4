"""motionscope: find and name moving objects in video shot by a moving camera."""

__version__ = "0.1.0"
