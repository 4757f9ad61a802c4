"""Automatic contrast enhancement of dark frames (thesis section 3.1, "Auto Image contrast"), and the
default profile's exposure lift of underexposed video.

The thesis counts the 256-bin histogram of a grayscale frame, divides the mean count of the dark bins
``0..70`` by the mean count of the bright bins ``71..255`` and, when that dark-to-bright ratio exceeds 4,
equalises the frame with Matlab's ``histeq(im, 70)``: the cumulative histogram is mapped onto a flat target
histogram with 70 equally spaced output levels over ``0..255``. This module reproduces that mapping as a
256-entry lookup table (Matlab's ``histeq`` transformation, not OpenCV's ``equalizeHist``).

:class:`ExposureLift` is not the thesis's: it brightens video shot too dark (dusk, indoors, a closed
aperture) by one gain that varies slowly over the frames, so that the gray-level noise and texture
limits the default profile was tuned with hold; footage exposed as usual is left alone.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from .errors import OptionError

__all__ = [
    "ContrastResult",
    "ExposureLift",
    "auto_contrast",
    "dark_bright_ratio",
    "histeq",
    "histeq_lut",
    "percentile_level",
]


@dataclass
class ContrastResult:
    """Outcome of :func:`auto_contrast`.

    Attributes
    ----------
    image : ndarray
        The output image, same shape and dtype (uint8) as the input; the input itself when not equalised.
    ratio : float
        Mean dark-bin count over mean bright-bin count (``inf`` when no pixel is bright).
    equalised : bool
        Whether histogram equalisation was applied.
    """

    image: np.ndarray
    ratio: float
    equalised: bool


def _check_gray(gray: np.ndarray) -> np.ndarray:
    gray = np.asarray(gray)
    if gray.dtype != np.uint8 or gray.ndim != 2:
        raise OptionError(f"expected a 2-D uint8 image, got {gray.dtype} with shape {gray.shape}")
    return gray


def _histogram(gray: np.ndarray) -> np.ndarray:
    """256-bin histogram as float64 counts (OpenCV's is ~10x faster than ``np.bincount`` here)."""
    return cv2.calcHist([gray], [0], None, [256], [0, 256]).ravel().astype(np.float64)


def dark_bright_ratio(gray: np.ndarray, threshold: int = 70) -> float:
    """Mean histogram count of bins ``0..threshold`` over that of bins ``threshold+1..255``.

    Parameters
    ----------
    gray : ndarray
        ``(H, W)`` uint8 image.
    threshold : int
        Last intensity counted as dark (the thesis uses 70).

    Returns
    -------
    float
        The ratio; ``inf`` when no pixel is brighter than ``threshold`` (and ``0`` for an empty image).
    """
    gray = _check_gray(gray)
    if not 0 <= threshold < 255:
        raise OptionError(f"contrast threshold must be in 0..254, got {threshold}")
    counts = _histogram(gray)
    dark_mean = counts[: threshold + 1].mean()
    bright_mean = counts[threshold + 1 :].mean()
    if bright_mean == 0.0:
        # All-dark frame: the ratio is unbounded, which must trigger equalisation.
        return float("inf") if dark_mean > 0.0 else 0.0
    return float(dark_mean / bright_mean)


def histeq_lut(gray: np.ndarray, n_levels: int = 70) -> np.ndarray:
    """Lookup table of Matlab's ``histeq(gray, n_levels)`` for a uint8 image.

    Matlab builds a flat target histogram of ``n_levels`` bins spread evenly over ``[0, 1]`` and maps each
    input level ``j`` to the smallest target level ``i`` whose target cumulative count reaches
    ``cum(j) - tol(j)``, where ``cum`` is the input cumulative histogram and ``tol(j) = counts(j) / 2``
    (0 for the first and last bins) centres each input bin on the target steps.

    Parameters
    ----------
    gray : ndarray
        ``(H, W)`` uint8 image.
    n_levels : int
        Number of output levels (the thesis uses 70).

    Returns
    -------
    ndarray
        ``(256,)`` uint8 table: ``lut[gray]`` is the equalised image.
    """
    gray = _check_gray(gray)
    if not 2 <= n_levels <= 256:
        raise OptionError(f"histeq levels must be in 2..256, got {n_levels}")
    counts = _histogram(gray)
    n_pixels = counts.sum()
    if n_pixels == 0:
        return np.arange(256, dtype=np.uint8)
    source_cum = np.cumsum(counts)
    target_cum = n_pixels * np.arange(1, n_levels + 1) / n_levels
    tol = counts / 2.0
    tol[0] = tol[-1] = 0.0
    # Matlab's err(i, j) = target_cum(i) - source_cum(j) + tol(j) is increasing in i; it keeps the smallest
    # non-negative one (with a relative tolerance), i.e. the first target level at or past the source step.
    wanted = source_cum - tol - n_pixels * np.sqrt(np.finfo(np.float64).eps)
    level = np.searchsorted(target_cum, wanted, side="left")
    level = np.minimum(level, n_levels - 1)
    return np.round(255.0 * level / (n_levels - 1)).astype(np.uint8)


def histeq(gray: np.ndarray, n_levels: int = 70) -> np.ndarray:
    """Equalise a uint8 image like Matlab's ``histeq(gray, n_levels)``.

    Parameters
    ----------
    gray : ndarray
        ``(H, W)`` uint8 image.
    n_levels : int
        Number of equally spaced output levels.

    Returns
    -------
    ndarray
        ``(H, W)`` uint8 equalised image.
    """
    return histeq_lut(gray, n_levels)[gray]


def auto_contrast(
    image: np.ndarray, threshold: int = 70, ratio_limit: float = 4.0, n_levels: int = 70
) -> ContrastResult:
    """Equalise a frame when it is predominantly dark (thesis section 3.1).

    Parameters
    ----------
    image : ndarray
        ``(H, W)`` uint8 grayscale or ``(H, W, 3)`` uint8 BGR image. For colour input the decision and the
        equalisation use the luminance channel ``Y`` of YCrCb; chroma is kept, so hues are preserved.
    threshold : int
        Last intensity counted as dark (70 in the thesis).
    ratio_limit : float
        Equalise when the dark-to-bright ratio is strictly greater than this (4 in the thesis).
    n_levels : int
        Output levels of the equalisation (``histeq(im, 70)`` in the thesis).

    Returns
    -------
    ContrastResult
        The (possibly) equalised image, the measured ratio and whether equalisation ran.
    """
    image = np.asarray(image)
    if image.dtype != np.uint8:
        raise OptionError(f"auto contrast needs a uint8 image, got {image.dtype}")
    if image.ndim == 3 and image.shape[2] == 3:
        ycrcb = cv2.cvtColor(image, cv2.COLOR_BGR2YCrCb)
        luma = np.ascontiguousarray(ycrcb[:, :, 0])
        ratio = dark_bright_ratio(luma, threshold)
        if ratio <= ratio_limit:
            return ContrastResult(image, ratio, False)
        ycrcb[:, :, 0] = histeq(luma, n_levels)
        return ContrastResult(cv2.cvtColor(ycrcb, cv2.COLOR_YCrCb2BGR), ratio, True)
    if image.ndim != 2:
        raise OptionError(f"auto contrast needs a gray or BGR image, got shape {image.shape}")
    ratio = dark_bright_ratio(image, threshold)
    if ratio <= ratio_limit:
        return ContrastResult(image, ratio, False)
    return ContrastResult(histeq(image, n_levels), ratio, True)


def brightest_channel(image: np.ndarray) -> np.ndarray:
    """A uint8 image's largest channel per pixel (HSV's value); a gray image as it is."""
    if image.ndim == 2:
        return image
    blue, green, red = cv2.split(image)  # (NumPy's max over channels: 4x slower)
    return cv2.max(cv2.max(blue, green), red)


def percentile_level(gray: np.ndarray, q: float) -> int:
    """The smallest gray level at or below which ``q`` percent of the pixels of ``gray`` lie.

    Parameters
    ----------
    gray : ndarray
        ``(H, W)`` uint8 image.
    q : float
        Percentage, 0-100.

    Returns
    -------
    int
        The level, 0-255.
    """
    counts = _histogram(_check_gray(gray))
    cumulative = np.cumsum(counts)
    return int(np.searchsorted(cumulative, cumulative[-1] * q / 100.0, side="left"))


class ExposureLift:
    """Brighten underexposed video by one gain that follows the exposure slowly.

    A frame whose brightest pixels (the 99th percentile of its brightest channel, or of its gray
    levels for a gray frame: a few lamps or highlights do not count) lie below ``floor`` is
    multiplied by ``floor / level``, at most
    ``max_gain``. Frames exposed as usual (level at ``floor`` or above) are returned as they are.
    The gain is smoothed over the frames (geometric mean with weight ``smoothing`` on the new
    frame), so that it does not flicker between frames: the motion steps compare gray levels across
    frames; but it never lifts a frame's 99th percentile past 255 (it drops at once where the frame
    brightens that much, as at the end of a fade-in).

    Parameters
    ----------
    floor : float
        Gray level the brightest pixels are lifted to; 0 turns the lift off. 160 is below every
        DAVIS frame and all but two of the drone and handheld clips the default profile was
        developed on (a night and a forest clip, at 127-151).
    smoothing : float
        Weight of the current frame's gain, 0-1 (1 = no smoothing).
    max_gain : float
        Largest gain (noise is amplified with the signal).
    """

    #: Gains closer to 1 than this are not applied (below the coding noise, and they cost a pass).
    MIN_EFFECT = 0.02

    def __init__(self, floor: float = 160.0, smoothing: float = 0.1, max_gain: float = 4.0) -> None:
        if not 0.0 <= floor <= 255.0:
            raise OptionError(f"exposure floor must be in 0..255, got {floor:g}")
        if not 0.0 < smoothing <= 1.0:
            raise OptionError(f"exposure smoothing must be in (0, 1], got {smoothing:g}")
        if max_gain < 1.0:
            raise OptionError(f"exposure max_gain must be at least 1, got {max_gain:g}")
        self.floor = float(floor)
        self.smoothing = float(smoothing)
        self.max_gain = float(max_gain)
        self.gain = self._smoothed = 1.0
        self._seen = False

    def reset(self) -> None:
        """Forget the gain (a new sequence)."""
        self.gain = self._smoothed = 1.0
        self._seen = False

    def update(self, image: np.ndarray) -> float:
        """Take one frame (``(H, W)`` gray or ``(H, W, 3)`` BGR, uint8) into the gain; return the gain
        to apply now. Of a colour frame its brightest channel counts: the gain multiplies every
        channel, and a saturated red or blue lit scene clipped in that channel by a gain read on gray."""
        if self.floor <= 0.0:
            return 1.0
        # Every 4th pixel of every 4th row: the percentile of a frame does not need all of them. The
        # rows are copied whole and the channels' maximum taken before the columns are picked: NumPy's
        # strided copy of 3-byte pixels costs 0.3 ms a 854x480 frame, this a third of it.
        rows = np.ascontiguousarray(image[::4])
        level = percentile_level(np.ascontiguousarray(brightest_channel(rows)[:, ::4]), 99.0)
        wanted = min(self.max_gain, max(1.0, self.floor / max(level, 1)))
        if self._seen:
            wanted = float(
                np.exp((1.0 - self.smoothing) * np.log(self._smoothed) + self.smoothing * np.log(wanted))
            )
        self._smoothed, self._seen = wanted, True
        # Down at once where the smoothed gain would clip the frame (more than its brightest 1 % at
        # 255): a fade-in from black or the lights coming on; clipped frames lose the detail the flow
        # follows (a fade-in lifted 4x lost the object for 8 frames, 2 without the lift). The cap is
        # on the gain applied, not the smoothed one: one bright frame does not end the lift.
        self.gain = min(wanted, max(1.0, 255.0 / max(level, 1)))
        return self.gain

    def applies(self) -> bool:
        """Whether the current gain changes frames at all."""
        return self.gain > 1.0 + self.MIN_EFFECT

    def apply(self, image: np.ndarray) -> np.ndarray:
        """``image`` (uint8, any channels) times the current gain, saturated at 255; itself when 1."""
        if not self.applies():
            return image
        return cv2.convertScaleAbs(image, alpha=self.gain)
