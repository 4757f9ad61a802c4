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
    """

    detections: list[Detection] = field(default_factory=list)
    camera: CameraMotion = field(default_factory=CameraMotion)
    mask: np.ndarray | None = None
    timings_ms: dict[str, float] = field(default_factory=dict)
    scene: dict[str, Any] = field(default_factory=dict)
    figures: dict[str, Any] = field(default_factory=dict)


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
