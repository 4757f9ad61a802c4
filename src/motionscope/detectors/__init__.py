"""Old home of the detectors, before 0.2 (aliases; see :mod:`motionscope._aliases`)."""
