"""Hard cuts between shots: where an edited video jumps to another scene.

Motion is measured between a frame and the one before it, so across a cut it means nothing: the
camera fit fails, the old scene's objects live on as tracks (with their ids and labels) on the new
one, and the new scene's objects inherit them. The engine starts afresh at a cut, as at a video's
first frame (:meth:`~motionscope.engine.Engine.steps`).

A cut is a jump in the frame's colour distribution that the camera model cannot follow: the
Bhattacharyya distance between histograms (8 hue x 4 saturation x 4 value bins) of a 64x36 thumbnail
of two frames, its value scaled so that its mean is mid-gray (a fade scales the values; hue and
saturation stay) and its dark pixels (value under 48) left out, over :data:`CUT_DISTANCE`, in a frame
whose camera fit is unreliable. A frame that is mostly dark (under a fifth lit) has no signature: a
fade's dim frames, a black opening; the next frame with content is compared with the last that had
some. Measured on every pair of consecutive frames of the 45 clips and the bedroom video in
``../shared/data`` (fast pans, motion blur, exposure changes, repeated frames; none has a cut): at
most 0.29 (DAVIS bmx-bumps' fastest pan; mallard-fly 0.23, everything else under 0.19); between the
last frame of one clip and the first of another, all 2 070 ordered pairs: at least 0.34, 1st
percentile 0.42, median 0.73, and all but 3 over the threshold, 0.35. The camera fit's verdict
keeps a fast pan over 0.35 on footage unlike these from being a cut. A flash of one frame is two
cuts, which costs its shot a frame or two of warm-up; cuts between two shots of one place with the
same colours are not found. The engine compares the colours only on frames whose camera fit failed
and on the first frame with content after dark ones (a fit against a black frame is no fit: a cut
through black frames is found there), 0.4 ms a time at 854x480; :func:`has_content`, on every
frame, 0.05 ms. A video whose pictures have fewer than :data:`MIN_CUT_PIXELS` pixels (32x32) has
too few for a colour histogram: it has no cuts (the picture as decoded counts, not the processing
size: ``--max-side 40`` on 320x180 footage still has its cuts found).
"""

from __future__ import annotations

import cv2
import numpy as np

from .contrast import brightest_channel

#: Bhattacharyya distance between two frames' colour histograms from which it is a cut.
CUT_DISTANCE = 0.35

_THUMBNAIL = (64, 36)
_BINS = [8, 4, 4]
_RANGES = [0, 180, 0, 256, 0, 256]
#: Value below which a thumbnail pixel is near-black (no colour to speak of), and the share of the
#: thumbnail that must be brighter for a frame to have a signature.
_DARK_VALUE = 48
_MIN_CONTENT = 0.2
#: Fewest pixels a frame must have for its colours to tell a cut: a histogram of 128 bins from fewer
#: than about 8 pixels a bin is mostly sampling noise (a 6x6 video moving by a pixel a frame measured
#: a "cut" on every frame).
MIN_CUT_PIXELS = 1024


def has_content(bgr: np.ndarray) -> bool:
    """Whether a BGR uint8 frame has content to tell a cut by: at least a fifth of it (every 8th
    line and pixel) not dark in its brightest channel (the HSV value :func:`shot_signature` tests;
    a saturated blue is dark in gray)."""
    h, w = bgr.shape[:2]
    sample = cv2.resize(bgr, (max(1, w // 8), max(1, h // 8)), interpolation=cv2.INTER_NEAREST)
    value = brightest_channel(sample)
    return np.count_nonzero(value >= _DARK_VALUE) >= _MIN_CONTENT * value.size


def shot_signature(bgr: np.ndarray) -> np.ndarray | None:
    """The colour histogram a cut is told by (L1-normalised, float32), of a BGR uint8 frame; None for
    a frame that is mostly dark."""
    # Bilinear to twice the thumbnail, then averaged 2x2: OpenCV's area reduction straight to it is
    # slow at large, odd ratios (1.9 ms for 854x480 -> 64x36 here, against 0.09 ms).
    double = cv2.resize(bgr, (2 * _THUMBNAIL[0], 2 * _THUMBNAIL[1]), interpolation=cv2.INTER_LINEAR)
    small = cv2.resize(double, _THUMBNAIL, interpolation=cv2.INTER_AREA)
    hsv = cv2.cvtColor(small, cv2.COLOR_BGR2HSV)
    value = hsv[..., 2]
    lit = value >= _DARK_VALUE
    if np.count_nonzero(lit) < _MIN_CONTENT * lit.size:
        return None
    # value relative to the frame's mean, so that a fade (all values scaled) keeps its histogram
    gain = 128.0 / float(value[lit].mean())
    hsv[..., 2] = cv2.convertScaleAbs(value, alpha=gain)
    hist = cv2.calcHist([hsv], [0, 1, 2], lit.astype(np.uint8), _BINS, _RANGES)
    return cv2.normalize(hist, None, 1.0, 0.0, cv2.NORM_L1)


def signature_distance(previous: np.ndarray, current: np.ndarray) -> float:
    """Bhattacharyya distance of two :func:`shot_signature` histograms (0 alike, 1 disjoint)."""
    return cv2.compareHist(previous, current, cv2.HISTCMP_BHATTACHARYYA)


class CutDetector:
    """Cuts over a run's frames: the last frame with content (its signature made once, when first
    needed) and whether dark frames came since; one per run.

    The colours are compared only where they can tell something the camera model cannot: on a frame
    whose camera fit failed, and on the first frame with content after dark ones (a fit against a
    black frame is no fit: zero flow passes for a good one).
    """

    def __init__(self, level: float = CUT_DISTANCE) -> None:
        self.level = level
        self._last: np.ndarray | None = None
        self._last_signature: np.ndarray | None = None
        self._dark_gap = False

    def check(self, bgr: np.ndarray, fit_reliable: bool, picture_pixels: int | None = None) -> bool:
        """Take the next frame (BGR uint8, as decoded) and whether its camera fit is reliable; return
        whether it is the first of a new shot. ``picture_pixels`` is the pixel count of the picture
        as decoded where ``bgr`` is a reduced copy of it (``--max-side``): under
        :data:`MIN_CUT_PIXELS` no frame is a cut."""
        pixels = bgr.shape[0] * bgr.shape[1] if picture_pixels is None else picture_pixels
        if pixels < MIN_CUT_PIXELS:
            return False
        lit = has_content(bgr)
        cut, signature = False, None
        if lit and self._last is not None and (self._dark_gap or not fit_reliable):
            if self._last_signature is None:
                self._last_signature = shot_signature(self._last)
            signature = shot_signature(bgr)
            cut = (
                self._last_signature is not None
                and signature is not None
                and signature_distance(self._last_signature, signature) > self.level
            )
        if lit:
            self._last, self._last_signature, self._dark_gap = bgr, signature, False
        else:
            self._dark_gap = self._last is not None
        return cut
