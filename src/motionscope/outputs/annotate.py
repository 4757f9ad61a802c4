"""Draw a frame's results on the image: boxes, labels, track ids, motion arrows, camera motion."""

from __future__ import annotations

import cv2
import numpy as np

from ..results import FrameResult

LABEL_COLOURS = {
    "person": (60, 200, 255),
    "vehicle": (255, 160, 40),
    "animal": (80, 220, 80),
    "other": (200, 120, 255),
    "unknown": (0, 255, 255),
}


def _text(img: np.ndarray, text: str, org: tuple[int, int], colour, scale: float) -> None:
    cv2.putText(
        img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, (0, 0, 0), max(2, int(3 * scale)), cv2.LINE_AA
    )
    cv2.putText(
        img, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, colour, max(1, int(1.5 * scale)), cv2.LINE_AA
    )


def annotate_frame(image: np.ndarray, result: FrameResult) -> np.ndarray:
    """Return a copy of ``image`` (BGR, source size) with ``result`` drawn on it."""
    out = image.copy()
    h, w = out.shape[:2]
    scale = max(0.4, min(w, h) / 720)
    thick = max(1, int(round(2 * scale)))
    for det in result.detections:
        x1, y1, x2, y2 = (int(round(v)) for v in det.box)
        colour = LABEL_COLOURS.get(det.label, LABEL_COLOURS["unknown"])
        cv2.rectangle(out, (x1, y1), (x2, y2), colour, thick, cv2.LINE_AA)
        cx, cy = (x1 + x2) // 2, (y1 + y2) // 2
        dx, dy = det.motion
        # Arrows are scaled up so a few px/frame is visible; the label says the true speed.
        gain = 4.0
        cv2.arrowedLine(
            out,
            (cx, cy),
            (int(cx + gain * dx), int(cy + gain * dy)),
            colour,
            thick,
            cv2.LINE_AA,
            tipLength=0.3,
        )
        tag = det.label if det.label != "unknown" else "moving"
        if det.track_id is not None:
            tag = f"#{det.track_id} {tag}"
        _text(out, f"{tag} {det.score:.2f}", (x1, max(12, y1 - 6)), colour, 0.5 * scale)
    cam = result.camera
    _text(
        out,
        f"frame {result.frame_name}  camera {cam.shift:.1f}px {cam.direction}",
        (8, int(22 * scale)),
        (255, 255, 255),
        0.55 * scale,
    )
    return out
