"""OpenCV's DIS optical flow, called safely: both methods' dense flow goes through :func:`dis_flow`.

OpenCV 4.14's DIS crashes the process (a segmentation fault, not an exception) on images whose
shorter side is under 32 px while the longer one is 96 px or more (e.g. 128 x 31): its coarsest
pyramid level is chosen from the longer side. :func:`dis_flow` pads such images to 32 px by
repeating their edge rows or columns and crops the flow back, so no frame size or crop can crash it.
"""

from __future__ import annotations

import cv2
import numpy as np

#: DIS presets by name.
DIS_PRESETS = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}

#: Shortest side DIS is given (px).
MIN_SIDE = 32


def dis_flow(dis: cv2.DISOpticalFlow, current: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``dis.calc(current, reference)``, with images under :data:`MIN_SIDE` px on a side padded first.

    Parameters
    ----------
    dis : cv2.DISOpticalFlow
    current, reference : ndarray
        ``(H, W)`` uint8 gray images of the same size.

    Returns
    -------
    ndarray
        ``(H, W, 2)`` float32 flow with ``current(x) ~ reference(x + flow(x))``.
    """
    h, w = current.shape[:2]
    pad_y, pad_x = max(MIN_SIDE - h, 0), max(MIN_SIDE - w, 0)
    if not pad_y and not pad_x:
        return dis.calc(current, reference, None)
    padded = [cv2.copyMakeBorder(i, 0, pad_y, 0, pad_x, cv2.BORDER_REPLICATE) for i in (current, reference)]
    return np.ascontiguousarray(dis.calc(padded[0], padded[1], None)[:h, :w])
