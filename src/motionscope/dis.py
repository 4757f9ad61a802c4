"""Dense optical flow with OpenCV's DIS (:class:`DenseFlow`): the one wrapper both methods' dense flow uses.

The default profile's flow engine (:mod:`motionscope.motion.flow`) and the appearance cue's crop flow
(:mod:`motionscope.recognition.motion_cue`) are both :class:`DenseFlow`. It also keeps OpenCV 4.14's
DIS from crashing the process (a segmentation fault, not an exception) on images whose shorter side
is under 32 px while the longer one is 96 px or more (e.g. 128 x 31; its coarsest pyramid level is
chosen from the longer side): such images are padded to 32 px by repeating their edge rows or
columns, and the flow is cropped back.

OpenCV's DIS also lowers its finest scale for good when an image is too small for it (a 40 x 40
crop sets it from 2 to 0), and every later image is then computed at full resolution: a 128 x 128
crop took 3.0 ms instead of 0.18 ms here, a 854 x 480 frame 86 ms instead of 8.5 ms.
:class:`DenseFlow` sets its finest scale again before every image.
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


class DenseFlow:
    """Dense optical flow (DIS) from the current frame to the reference frame.

    Parameters
    ----------
    preset : str
        DIS preset: ``ultrafast``, ``fast`` or ``medium``.
    finest_scale : int, optional
        Finest pyramid level the flow is computed at (0 = full resolution, each level halves it);
        default the preset's (2 for ``ultrafast`` and ``fast``, 1 for ``medium``).
    """

    def __init__(self, preset: str = "fast", finest_scale: int | None = None) -> None:
        if preset not in DIS_PRESETS:
            raise ValueError(f"unknown DIS preset {preset!r}; choose one of {sorted(DIS_PRESETS)}")
        self._dis = cv2.DISOpticalFlow_create(DIS_PRESETS[preset])
        if finest_scale is not None:
            self._dis.setFinestScale(int(finest_scale))
        self.finest_scale = int(self._dis.getFinestScale())

    def compute(self, current_gray: np.ndarray, reference_gray: np.ndarray) -> np.ndarray:
        """Return the ``(H, W, 2)`` float32 flow with ``current(x) ~ reference(x + flow(x))``.

        Images under :data:`MIN_SIDE` px on a side are padded first (see the module docstring).

        Parameters
        ----------
        current_gray, reference_gray : ndarray
            ``(H, W)`` uint8 grayscale frames of the same size.
        """
        if current_gray.shape != reference_gray.shape:
            raise ValueError(f"frame sizes differ: {current_gray.shape} vs {reference_gray.shape}")
        h, w = current_gray.shape[:2]
        self._dis.setFinestScale(self.finest_scale)  # DIS lowers it for a small image and keeps it low
        pad_y, pad_x = max(MIN_SIDE - h, 0), max(MIN_SIDE - w, 0)
        if not pad_y and not pad_x:
            return self._dis.calc(current_gray, reference_gray, None)
        padded = [
            cv2.copyMakeBorder(i, 0, pad_y, 0, pad_x, cv2.BORDER_REPLICATE)
            for i in (current_gray, reference_gray)
        ]
        return np.ascontiguousarray(self._dis.calc(padded[0], padded[1], None)[:h, :w])
