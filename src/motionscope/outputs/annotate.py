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


def _drawable(text: str) -> str:
    """``text`` as OpenCV's Hershey font draws it: ASCII, every other character a ``?`` (a frame name
    that is not valid UTF-8, as Python holds it, crashed ``cv2.putText``)."""
    return text.encode("ascii", "replace").decode("ascii")


def _text_extent(text: str, scale: float) -> tuple[int, int]:
    """(height above the baseline, depth below it) of ``text`` as :func:`_text` draws it, outline included."""
    outline = max(2, int(3 * scale))
    (_, height), baseline = cv2.getTextSize(_drawable(text), cv2.FONT_HERSHEY_SIMPLEX, scale, outline)
    return height + outline, baseline + outline


def _text(img: np.ndarray, text: str, org: tuple[int, int], colour, scale: float) -> None:
    text = _drawable(text)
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
    cam = result.camera
    header = f"frame {result.frame_name}  camera {cam.shift:.1f}px {cam.direction}"
    header_y = int(22 * scale)
    header_bottom = header_y + _text_extent(header, 0.55 * scale)[1]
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
        label = f"{tag} {det.score:.2f}"
        above, _ = _text_extent(label, 0.5 * scale)
        y = y1 - 6  # baseline just above the box
        if y - above <= header_bottom:
            # It would run into the frame header (or off the top): inside the box, below the header.
            y = max(y1, header_bottom) + above + 2
        _text(out, label, (x1, y), colour, 0.5 * scale)
    _text(out, header, (8, header_y), (255, 255, 255), 0.55 * scale)
    return out
