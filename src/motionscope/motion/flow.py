"""Dense optical flow: one interface (:class:`FlowEngine`), OpenCV DIS behind it (:class:`DenseFlow`, from
:mod:`motionscope.dis`, which the appearance cue shares).

The default profile's flow engine (the thesis's NCC keypoint flow is :mod:`motionscope.thesis.flow`).

Convention: flow is computed from the *current* frame to the *reference* frame, so ``current(x)`` looks
like ``reference(x + flow(x))``; every per-pixel array is aligned with the current frame. Besides the
engine: the pixel grid, sampling an image along a flow (:func:`warp_by_flow`) and the forward-backward
agreement of two flows (:func:`flow_consistency`, the occlusion check).
"""

from __future__ import annotations

import functools
from typing import Protocol

import cv2
import numpy as np

from ..dis import DIS_PRESETS, DenseFlow

__all__ = ["DIS_PRESETS", "DenseFlow", "FlowEngine", "flow_consistency", "pixel_grid", "warp_by_flow"]


class FlowEngine(Protocol):
    """What the detector needs of a dense flow: ``compute(current, reference) -> (H, W, 2)`` float32."""

    def compute(self, current_gray: np.ndarray, reference_gray: np.ndarray) -> np.ndarray: ...


@functools.lru_cache(maxsize=8)
def pixel_grid(h: int, w: int) -> np.ndarray:
    """``(H, W, 2)`` float32 pixel coordinates (x, y), cached per size (one or two sizes per run)."""
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    grid = np.dstack([xs, ys])
    grid.setflags(write=False)
    return grid


def warp_by_flow(
    image: np.ndarray, flow: np.ndarray, border: int = cv2.BORDER_REPLICATE, value: float = 0.0
) -> np.ndarray:
    """Sample ``image`` where ``flow`` points: ``out[y, x] = image[y + flow_y, x + flow_x]`` (bilinear).

    Parameters
    ----------
    image : ndarray
        ``(H, W)`` or ``(H, W, C)`` image to sample.
    flow : ndarray
        ``(H, W, 2)`` float32 displacement per output pixel.
    border : int
        OpenCV border mode for samples outside ``image``; ``value`` fills ``BORDER_CONSTANT``.

    Returns
    -------
    ndarray
        The sampled image, shaped like ``flow``'s first two axes (and ``image``'s channels).
    """
    h, w = flow.shape[:2]
    coords = cv2.add(pixel_grid(h, w), flow)
    return cv2.remap(image, coords, None, cv2.INTER_LINEAR, borderMode=border, borderValue=value)


def flow_consistency(
    forward: np.ndarray, backward: np.ndarray, tolerance: float = 1.0, relative: float = 0.1
) -> np.ndarray:
    """Forward-backward agreement of two flows, per current-frame pixel, in [0, 1].

    ``forward`` maps the current frame to the reference, ``backward`` the reference to the current
    frame. Where a pixel is visible in both, following one and then the other comes back to the start;
    background an object has just uncovered has no match in the reference, so it does not (this is
    where dense flow smears the object's motion into a trail behind it).

    Parameters
    ----------
    forward : ndarray
        ``(H, W, 2)`` current -> reference flow.
    backward : ndarray
        ``(H, W, 2)`` reference -> current flow.
    tolerance : float
        Round-trip error (px) that halves the agreement, plus ``relative`` times the flow length.
    relative : float
        Extra tolerance per px of flow length.

    Returns
    -------
    ndarray
        ``(H, W)`` float32, 1 = consistent, towards 0 = occluded or wrong.
    """
    back_at_target = warp_by_flow(backward, forward)
    round_trip = cv2.magnitude(
        forward[..., 0] + back_at_target[..., 0], forward[..., 1] + back_at_target[..., 1]
    )
    scale = np.float32(tolerance) + np.float32(relative) * cv2.magnitude(forward[..., 0], forward[..., 1])
    ratio = round_trip / scale
    return np.float32(1.0) / (np.float32(1.0) + ratio * ratio)
