"""The ``default`` profile's method: moving objects from dense motion against a fitted camera.

Steps, in the order the detector (:mod:`motionscope.motion.detector`) runs them:

- ``ego_motion``: dense optical flow (OpenCV DIS) and the camera model: a robust homography (plus an
  optional second plane) fitted to the flow, and the residual flow it leaves.
- ``motion_segmentation``: evidence and regions: per-pixel motion probability from the residual,
  long-baseline and photometric checks, temporal evidence, colour refinement of the mask, regions and
  their boxes.
- ``tracking``: a box tracker that keeps identities and suppresses one-frame flickers.

Imports only the ground floor (``results``, ``boxes``, ``contrast``, ``geometry``, ``detector``, ``errors``),
never ``thesis`` or ``recognition``.
"""
