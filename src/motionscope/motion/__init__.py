"""The ``default`` profile's method: moving objects from dense motion against a fitted camera.

Steps, in the order the detector (:mod:`motionscope.motion.detector`) runs them:

- ``flow``: the dense flow engine (one interface, OpenCV DIS behind it), flow warping and the
  forward-backward check.
- ``camera``: the camera model: a robust homography (plus an optional second plane) fitted to the flow,
  the residual flow it leaves, and the transform helpers.
- ``evidence``: per-pixel motion probability from the residual, texture, photometric and long-baseline
  checks, and the temporal evidence accumulator.
- ``regions``: the thresholded evidence split into regions and their boxes (tightened, shrunk to the core).
- ``refine``: colour fill of the mask and the reported mask's refinement (hug, levels, holes, weak parts,
  upsampling).
- ``tracking``: a box tracker that keeps identities and suppresses one-frame flickers.

``motionscope.stages.ego_motion`` and ``motionscope.stages.motion_segmentation`` (0.1) are re-exports of
the modules they were split into, for one release.

Imports only the ground floor (``results``, ``boxes``, ``contrast``, ``geometry``, ``detector``, ``errors``),
never ``thesis`` or ``recognition``.
"""
