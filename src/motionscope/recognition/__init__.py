"""What the moving objects are and where they are.

- ``colour``: HSV colour measurement with the thesis's Table 3-4 thresholds (3.6).
- ``scene``: scene parts (sky, grass, tree, road, water, wall, ceiling, floor, ...) and indoor/outdoor
  from the colour masks and layout rules.
- ``cases``: the thesis's case base (3.7): object class from shape, size, motion and context.
- ``learned``: optional learned models (FastestDet objects, an ADE20K scene parser) and their fusion.
- ``recogniser``: :class:`~motionscope.recognition.recogniser.Recogniser`, which labels a frame's
  detections and its scene with the above; ``figures``: its panels.

Works on any detector's boxes; imports only the ground floor, never ``motion`` or ``thesis``.
"""
