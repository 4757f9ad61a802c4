"""Joint colour bins of BGR pixels: the colour models of the mask refinement and of the learned objects.

Both :mod:`motionscope.motion.refine` (the motion mask's colour fill and hug) and
:mod:`motionscope.recognition.motion_cue` (the masks of cue-found objects and grown boxes) decide a
pixel by the histogram bin of its colour; this is that bin, one function for both.
"""

from __future__ import annotations

import numpy as np


def colour_codes(bgr: np.ndarray, bins: int) -> np.ndarray:
    """Joint colour bin of each pixel of a uint8 BGR image, ``bins`` (at most 32) per channel.

    ``(b * bins // 256 * bins + g * bins // 256) * bins + r * bins // 256``, as uint16: the same bins
    as ``cv2.calcHist`` with ``bins`` uniform bins over ``[0, 256)`` per channel.
    """
    q = (bgr.astype(np.uint16) * bins) >> 8
    return (q[..., 0] * bins + q[..., 1]) * bins + q[..., 2]
