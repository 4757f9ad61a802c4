"""The four-panel figure of the thesis's results chapter (Figures 4-7 to 4-25, Section 4.1.2).

(a) every flow vector from keypoint cross-correlation, (b) the clustered points in colour, (c) the
vectors left after outlier elimination, (d) the detected boxes. Arrows are drawn from the frame-1
position to the frame-2 position, lengthened by a common factor (written in the legend) when the
vectors are too short to see.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError, OutputError
from ..geometry import fit_longer_side

_YELLOW = (0, 255, 255)
_GREEN = (0, 220, 0)
_GREY = (150, 150, 150)
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def _palette(k: int) -> list[tuple[int, int, int]]:
    """``k`` well-separated BGR colours (hues spread round the circle)."""
    hsv = np.zeros((1, max(k, 1), 3), np.uint8)
    hsv[0, :, 0] = (np.arange(max(k, 1)) * 180 // max(k, 1)) % 180
    hsv[0, :, 1:] = 255
    return [tuple(int(c) for c in px) for px in cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0]]


def _legend(img: np.ndarray, lines: list[str]) -> None:
    """White text on a dark strip at the top-left, one line per entry."""
    scale = max(0.4, img.shape[1] / 1100.0)
    step = int(22 * scale / 0.5)
    width = max(cv2.getTextSize(t, _FONT, scale, 1)[0][0] for t in lines) + 12
    overlay = img.copy()
    cv2.rectangle(overlay, (0, 0), (width, step * len(lines) + 8), (0, 0, 0), -1)
    cv2.addWeighted(overlay, 0.6, img, 0.4, 0, dst=img)
    for i, text in enumerate(lines):
        cv2.putText(img, text, (6, step * (i + 1)), _FONT, scale, (255, 255, 255), 1, cv2.LINE_AA)


def _arrow_scale(p1: np.ndarray, p2: np.ndarray, min_visible: float) -> float:
    if len(p1) == 0:
        return 1.0
    median = float(np.median(np.linalg.norm(p2 - p1, axis=1)))
    return 1.0 if median >= min_visible or median == 0 else float(np.ceil(min_visible / median))


def _arrows(img, p1, p2, scale, colour, thickness) -> None:
    ends = p1 + (p2 - p1) * scale
    for a, b in zip(np.round(p1).astype(int), np.round(ends).astype(int), strict=True):
        cv2.arrowedLine(img, tuple(a), tuple(b), colour, thickness, cv2.LINE_AA, tipLength=0.3)


def render_thesis_panels(frame_bgr: np.ndarray, figures: dict, panel_size: int = 640) -> np.ndarray:
    """Draw the four thesis panels as one 2x2 image.

    Parameters
    ----------
    frame_bgr : ndarray
        ``(H, W, 3)`` uint8 current frame (any size: coordinates are scaled from ``figures["frame_size"]``).
    figures : dict
        From :func:`motionscope.thesis.detector.thesis_figure_data`: ``frame_size`` [W, H],
        ``flow_points1/2``, ``kept_points1/2``, ``cluster_labels``, ``boxes``, ``counts``, ``skipped``,
        ``camera_shift``, ``camera_angle``, ``camera_direction``.
    panel_size : int
        Longer side of each panel, px (the other keeps the aspect ratio: a tall, narrow frame gets a
        tall panel of this height, not one this wide and many times taller).

    Returns
    -------
    ndarray
        ``(2h, 2w, 3)`` uint8 image.
    """
    frame = np.asarray(frame_bgr)
    if frame.size == 0:  # (ZeroDivisionError)
        raise InputError(f"no frame to draw on: an empty image of shape {frame.shape}")
    if frame.ndim == 2:
        frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    src_w, src_h = figures.get("frame_size", [frame.shape[1], frame.shape[0]])
    out_w, out_h = fit_longer_side(frame.shape[0], frame.shape[1], int(panel_size))
    base = cv2.resize(frame, (out_w, out_h), interpolation=cv2.INTER_AREA)
    factor = np.array([out_w / float(src_w), out_h / float(src_h)])

    def pts(key: str) -> np.ndarray:
        return np.asarray(figures.get(key, np.zeros((0, 2))), np.float64).reshape(-1, 2) * factor

    f1, f2, k1, k2 = pts("flow_points1"), pts("flow_points2"), pts("kept_points1"), pts("kept_points2")
    labels = np.asarray(figures.get("cluster_labels", np.full(len(k2), -1)), np.int64).reshape(-1)
    boxes = np.asarray(figures.get("boxes", np.zeros((0, 4))), np.float64).reshape(-1, 4) * np.tile(factor, 2)
    thick = max(1, out_w // 500)
    scale = _arrow_scale(f1, f2, min_visible=6.0 * out_w / 640.0)

    a = base.copy()
    _arrows(a, f1, f2, scale, _YELLOW, thick)
    _legend(a, [f"(a) optical flow: {len(f1)} vectors", f"arrows x{scale:g}"])

    b = base.copy()
    n_clusters = int(labels.max()) + 1 if len(labels) and labels.max() >= 0 else 0
    colours = _palette(n_clusters)
    for (x, y), lab in zip(np.round(k2).astype(int), labels, strict=True):
        cv2.circle(b, (int(x), int(y)), 2 * thick + 1, colours[lab] if lab >= 0 else _GREY, -1, cv2.LINE_AA)
    _legend(b, [f"(b) clustering: {n_clusters} clusters", f"{int((labels < 0).sum())} points rejected"])

    c = base.copy()
    _arrows(c, k1, k2, scale, _YELLOW, thick)
    counts = [f"{k} {v}" for k, v in figures.get("counts", {}).items() if v]
    lines = [f"(c) after elimination: {len(k1)} vectors"]
    if figures.get("skipped"):
        lines.append("elimination skipped (points bunched)")
    else:
        # Three counts per line so the legend stays inside the panel.
        lines += ["removed: " + ", ".join(counts[i : i + 3]) for i in range(0, len(counts), 3)] or [
            "removed: none"
        ]
    _legend(c, lines)

    d = base.copy()
    for x1, y1, x2, y2 in np.round(boxes).astype(int):
        cv2.rectangle(d, (x1, y1), (x2, y2), _GREEN, 2 * thick)
    shift = figures.get("camera_shift", 0.0)
    angle = figures.get("camera_angle", 0.0)
    direction = figures.get("camera_direction", "none")
    _legend(d, [f"(d) detected: {len(boxes)} objects", f"camera {shift:g} px, {angle:g} deg, {direction}"])

    return np.vstack([np.hstack([a, b]), np.hstack([c, d])])


def write_thesis_panels(
    path: str | Path, frame_bgr: np.ndarray, figures: dict, panel_size: int = 640
) -> Path:
    """Render :func:`render_thesis_panels` and write it as an image file (PNG by extension).

    Raises
    ------
    OutputError
        When the file cannot be written.
    """
    path = Path(path)
    image = render_thesis_panels(frame_bgr, figures, panel_size)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        ok = cv2.imwrite(str(path), image)
    except (OSError, cv2.error) as exc:
        raise OutputError(f"cannot write figure {path}: {exc}") from None
    if not ok:
        raise OutputError(f"cannot write figure {path} (unsupported extension or unwritable location)")
    return path
