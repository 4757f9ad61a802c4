"""The interface every detector (profile back end) implements.

A detector sees frames one at a time, at processing size, and returns detections in *processing*
pixel coordinates; the pipeline scales them back to source pixels, times the call and writes outputs.
A detector never reads files or parses options: its settings come in as a plain dataclass.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from .results import CameraMotion, Detection


@dataclass
class FrameInput:
    """One decoded frame handed to a detector.

    Attributes
    ----------
    index : int
        Frame index in the source.
    bgr : ndarray
        ``(H, W, 3)`` uint8 BGR image at processing size.
    gray : ndarray
        ``(H, W)`` uint8 grayscale of the same frame.
    """

    index: int
    bgr: np.ndarray
    gray: np.ndarray


@dataclass
class MotionField:
    """A detector's dense image motion of one frame, at its working size (references, not copies).

    What a second cue above the methods needs to measure any box's motion against its surroundings
    (:mod:`motionscope.recognition.motion_cue`) without knowing how the detector computed it.

    Attributes
    ----------
    flow : ndarray
        ``(h, w, 2)`` float32 flow, current -> reference, where the reference was first warped by
        ``prewarp``: pixel ``p`` of the current frame is at ``prewarp^-1 (p + flow[p])`` in the reference.
    residual : ndarray
        ``(h, w, 2)`` the part of ``flow`` the camera model does not explain (0 on the background).
    prewarp : ndarray
        ``(3, 3)`` homography the reference was warped by before the flow (identity when none).
    gray : ndarray
        ``(h, w)`` uint8 working-size gray frame (for a texture measure: flow is noise where it is flat).
    noise : float
        Spread of the background's residual (working px), for boxes whose surroundings are flat.
    scale : (sx, sy)
        Output pixels per working pixel (the engine multiplies in its own scale to source pixels).
    fixed : ndarray or None
        ``(h, w)`` bool: pixels fixed to the image (an overlay, the camera's own vehicle) and the strip
        the camera has just brought out from under them, whose motion means nothing; None when the
        detector knows of none.
    """

    flow: np.ndarray
    residual: np.ndarray
    prewarp: np.ndarray
    gray: np.ndarray
    noise: float
    scale: tuple[float, float] = (1.0, 1.0)
    fixed: np.ndarray | None = None


@dataclass
class DetectorOutput:
    """What a detector returns for one frame, in processing-size pixel coordinates.

    Attributes
    ----------
    detections : list of Detection
    camera : CameraMotion
        Camera motion (transform maps reference pixels to current pixels, processing size).
    mask : ndarray or None
        ``(H, W)`` uint8 mask, 255 = moving, at processing size (``None`` if the detector makes none).
    timings_ms : dict
        Milliseconds spent in each named stage.
    scene : dict
        Scene summary (setting, parts) when a recogniser ran.
    figures : dict
        Optional arrays for figure panels (flow vectors, clusters, ...), only when asked for.
    motion : MotionField or None
        The dense motion the detector measured (None for detectors without one).
    repeats : int or None
        Index of the earlier frame this one repeats (a low-rate clip stored at a higher frame rate):
        the output is that frame's, and what comes after the detector should be too. None otherwise.
    """

    detections: list[Detection] = field(default_factory=list)
    camera: CameraMotion = field(default_factory=CameraMotion)
    mask: np.ndarray | None = None
    timings_ms: dict[str, float] = field(default_factory=dict)
    scene: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)
    motion: MotionField | None = None
    repeats: int | None = None


class Detector(Protocol):
    """A moving-object detector over a stream of frames.

    ``process(current, reference)`` is called for every processed frame in order. ``reference`` is the
    frame ``pair_gap`` frames earlier (``None`` for the first frames, where the detector returns no
    detections). Detectors may keep state across calls (temporal evidence, tracks) but must only use
    frames up to ``current`` (online, no look-ahead). ``reset()`` clears that state between sources.
    """

    name: str

    def reset(self) -> None: ...

    def process(self, current: FrameInput, reference: FrameInput | None) -> DetectorOutput: ...
