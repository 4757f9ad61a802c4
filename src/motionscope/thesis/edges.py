"""Edge pre-filter applied before keypoint detection (thesis section 3.2, "Evaluation of Edge detection
algorithms").

The thesis runs Matlab's ``edge(im, method)`` and detects SURF points on the resulting binary map (Prewitt
was chosen). Each method here returns a 0/255 uint8 map with Matlab's automatic thresholds:

* ``sobel`` / ``prewitt``: gradient of the kernel divided by 8 / 6, squared magnitude ``b``, cutoff
  ``4 * mean(b)`` (i.e. magnitude threshold ``sqrt(4 * mean(mag^2))``) and thinning: a pixel is kept when its
  magnitude is a local maximum across the dominant gradient axis.
* ``canny``: derivative of a Gaussian with sigma ``sqrt(2)``, magnitude normalised to its maximum, high
  threshold where 70 % of pixels lie below (64-bin histogram), low threshold ``0.4 * high``; non-maximum
  suppression and hysteresis come from OpenCV's Canny fed with those gradients.
* ``zerocross``: Laplacian of Gaussian (sigma 2, 13x13 as Matlab's ``'log'`` default), a pixel is an edge
  where the response changes sign towards a 4-neighbour by more than ``0.75 * mean(|LoG|)``.
* ``none``: the input unchanged.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..errors import OptionError

__all__ = ["EDGE_METHODS", "edge_filter"]

EDGE_METHODS = ("none", "sobel", "prewitt", "canny", "zerocross")

_SOBEL = np.array([[1, 2, 1], [0, 0, 0], [-1, -2, -1]], dtype=np.float32) / 8.0
_PREWITT = np.array([[1, 1, 1], [0, 0, 0], [-1, -1, -1]], dtype=np.float32) / 6.0


def _gradient_edges(gray: np.ndarray, kernel_y: np.ndarray) -> np.ndarray:
    """Matlab ``edge(..., 'sobel'|'prewitt')`` with its automatic threshold and thinning."""
    image = gray.astype(np.float32) / 255.0
    gy = cv2.filter2D(image, -1, kernel_y, borderType=cv2.BORDER_REPLICATE)
    gx = cv2.filter2D(image, -1, np.ascontiguousarray(kernel_y.T), borderType=cv2.BORDER_REPLICATE)
    mag2 = gx * gx + gy * gy
    cutoff = 4.0 * float(mag2.mean())
    padded = np.pad(mag2, 1, mode="constant")
    left, right = padded[1:-1, :-2], padded[1:-1, 2:]
    up, down = padded[:-2, 1:-1], padded[2:, 1:-1]
    # Thinning: keep ridge pixels of the magnitude across the dominant gradient direction.
    abs_gx, abs_gy = np.abs(gx), np.abs(gy)
    across_x = (abs_gx >= abs_gy) & (mag2 >= left) & (mag2 > right)
    across_y = (abs_gy >= abs_gx) & (mag2 >= up) & (mag2 > down)
    edges = (mag2 > cutoff) & (across_x | across_y)
    return edges.astype(np.uint8) * 255


def _canny_edges(gray: np.ndarray) -> np.ndarray:
    """Matlab ``edge(..., 'canny')``: sigma sqrt(2), PercentOfPixelsNotEdges 0.7, ThresholdRatio 0.4."""
    sigma = np.sqrt(2.0)
    half = int(np.ceil(4 * sigma))
    image = cv2.GaussianBlur(gray.astype(np.float32), (2 * half + 1, 2 * half + 1), sigma)
    gx = cv2.Sobel(image, cv2.CV_32F, 1, 0, ksize=1)
    gy = cv2.Sobel(image, cv2.CV_32F, 0, 1, ksize=1)
    magnitude = np.hypot(gx, gy)
    peak = float(magnitude.max())
    if peak <= 0.0:
        return np.zeros_like(gray)
    counts, _ = np.histogram(magnitude / peak, bins=64, range=(0.0, 1.0))
    high = (np.searchsorted(np.cumsum(counts), 0.7 * gray.size, side="right") + 1) / 64.0
    low = 0.4 * high
    # OpenCV's Canny takes int16 gradients; scale so the strongest gradient is ~30000 for precision.
    gain = 30000.0 / peak
    dx = np.round(gx * gain).astype(np.int16)
    dy = np.round(gy * gain).astype(np.int16)
    return cv2.Canny(dx, dy, low * peak * gain, high * peak * gain, L2gradient=True)


def _zerocross_edges(gray: np.ndarray) -> np.ndarray:
    """Matlab ``edge(..., 'log')`` / ``'zerocross'`` with a LoG filter of sigma 2."""
    image = gray.astype(np.float32) / 255.0
    blurred = cv2.GaussianBlur(image, (13, 13), 2.0, borderType=cv2.BORDER_REPLICATE)
    log = cv2.Laplacian(blurred, cv2.CV_32F, ksize=1, borderType=cv2.BORDER_REPLICATE)
    threshold = 0.75 * float(np.abs(log).mean())
    edges = np.zeros(gray.shape, dtype=bool)
    if threshold <= 0.0:
        return edges.astype(np.uint8)
    # Matlab marks the negative side of each [- +] or [+ -] pair whose jump exceeds the threshold.
    for axis in (0, 1):
        a = np.moveaxis(log, axis, 0)
        e = np.moveaxis(edges, axis, 0)
        first, second = a[:-1], a[1:]
        jump = np.abs(first - second) > threshold
        e[:-1] |= (first < 0) & (second > 0) & jump
        e[1:] |= (first > 0) & (second < 0) & jump
        # Exact zeros between opposite signs ([- 0 +] and [+ 0 -]) are edges too.
        left, mid, right = a[:-2], a[1:-1], a[2:]
        e[1:-1] |= (mid == 0) & (left * right < 0) & (np.abs(left - right) > 2 * threshold)
    return edges.astype(np.uint8) * 255


def edge_filter(gray: np.ndarray, method: str) -> np.ndarray:
    """Pre-filter a frame with an edge detector before keypoint detection (thesis section 3.2).

    Parameters
    ----------
    gray : ndarray
        ``(H, W)`` uint8 grayscale image.
    method : str
        One of ``none``, ``sobel``, ``prewitt``, ``canny``, ``zerocross``.

    Returns
    -------
    ndarray
        ``(H, W)`` uint8 image: the input for ``none``, otherwise a binary edge map with edges 255.

    Raises
    ------
    OptionError
        If ``method`` is unknown or the image is not 2-D uint8.
    """
    gray = np.asarray(gray)
    if gray.ndim != 2 or gray.dtype != np.uint8 or gray.size == 0:  # (an empty one: cv2.error)
        raise OptionError(f"edge filter needs a 2-D uint8 image, got {gray.dtype} with shape {gray.shape}")
    key = method.strip().lower()
    if key == "none":
        return gray
    if key == "sobel":
        return _gradient_edges(gray, _SOBEL)
    if key == "prewitt":
        return _gradient_edges(gray, _PREWITT)
    if key == "canny":
        return _canny_edges(gray)
    if key in ("zerocross", "log"):
        return _zerocross_edges(gray)
    raise OptionError(f"unknown edge method {method!r}; choose one of {', '.join(EDGE_METHODS)}")
