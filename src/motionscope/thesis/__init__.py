"""The thesis's method (Chapter 3), one module per section, kept faithful as the ``thesis`` profile.

- 3.1 automatic contrast: :mod:`motionscope.contrast` (ground floor: the ``default`` profile uses it too)
- 3.2 edge pre-filter: ``edges``
- 3.3 keypoints: ``surf`` (our Fast-Hessian SURF), ``keypoints`` (SURF, SIFT, Harris, matching, k-means)
- 3.4 camera shift from matched keypoints: ``camera``
- 3.5 optical flow at keypoints (NCC, pyramidal LK, block matching, full-search correlation): ``flow``
- 3.5 outlier elimination: ``outliers``
- 3.6 adaptive clustering: ``clustering``
- the detector that chains them: ``detector``; the thesis's four figure panels: ``figures``

Colour measurement and the case base (3.6-3.7) are in :mod:`motionscope.recognition`, shared with the
``default`` profile. Imports only the ground floor, never ``motion`` or ``recognition``.
"""
