"""Figures of the recognition stages (thesis 4.2, Figures 4-26 to 4-35).

The thesis shows, per test frame, the white, green and gray colour areas and then the frame with the
scene attributes written at region centroids and the recognised object labelled on top. These
functions draw the same panels from the stage outputs; they only draw, they never read or write files.
"""

from __future__ import annotations

import cv2
import numpy as np

from ..geometry import fit_longer_side
from ..results import Detection
from .scene import CLASS_COLOURS_BGR, SCENE_CLASSES

PANEL_COLOURS = ("white", "green", "gray", "sky_blue", "brown", "red")
_FONT = cv2.FONT_HERSHEY_SIMPLEX


def colour_lut() -> np.ndarray:
    """``(256, 3)`` uint8 BGR look-up table from class id to preview colour."""
    lut = np.zeros((256, 3), np.uint8)
    for cid, bgr in CLASS_COLOURS_BGR.items():
        lut[cid] = bgr
    return lut


def colourise_scene(scene_map: np.ndarray) -> np.ndarray:
    """BGR preview of a class-id map."""
    return colour_lut()[scene_map]


def _label(
    img: np.ndarray, text: str, org: tuple[int, int], scale: float = 0.45, colour=(255, 255, 255)
) -> None:
    """Text with a dark outline so it reads on any background."""
    x, y = int(org[0]), int(org[1])
    cv2.putText(img, text, (x, y), _FONT, scale, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, (x, y), _FONT, scale, colour, 1, cv2.LINE_AA)


def _title(panel: np.ndarray, text: str) -> np.ndarray:
    bar = np.zeros((22, panel.shape[1], 3), np.uint8)
    _label(bar, text, (6, 16), 0.5)
    return np.vstack([bar, panel])


def scene_overlay(
    frame_bgr: np.ndarray, scene_map: np.ndarray, alpha: float = 0.55, names: bool = True
) -> np.ndarray:
    """The frame blended with the class colours, each part's name at the centroid of its regions."""
    h, w = frame_bgr.shape[:2]
    if scene_map.shape[:2] != (h, w):
        scene_map = cv2.resize(scene_map, (w, h), interpolation=cv2.INTER_NEAREST)
    out = cv2.addWeighted(frame_bgr, 1 - alpha, colourise_scene(scene_map), alpha, 0)
    if not names:
        return out
    min_area = 0.01 * h * w
    for cid in np.unique(scene_map):
        if cid == 0 or cid not in SCENE_CLASSES:
            continue
        n, _, stats, cents = cv2.connectedComponentsWithStats(
            (scene_map == cid).astype(np.uint8), connectivity=8
        )
        big = [i for i in range(1, n) if stats[i, cv2.CC_STAT_AREA] >= min_area]
        for i in sorted(big, key=lambda i: -stats[i, cv2.CC_STAT_AREA])[:2]:
            cx, cy = cents[i]
            cv2.circle(out, (int(cx), int(cy)), 3, (255, 0, 0), -1)
            _label(out, SCENE_CLASSES[int(cid)], (cx + 5, cy + 4), 0.45, (255, 140, 255))
    return out


def draw_detections(img: np.ndarray, detections: list[Detection]) -> np.ndarray:
    """Boxes with the final label and its reason (``why``) written on them."""
    out = img.copy()
    for det in detections:
        x1, y1, x2, y2 = (int(round(v)) for v in det.box)
        cv2.rectangle(out, (x1, y1), (x2, y2), (255, 0, 255), 2)
        score = det.label_scores.get(det.label)
        head = det.label + (f" {score:.2f}" if score is not None else "")
        inside = y1 < 18  # no room above the box: write the label inside it
        _label(out, head, (x1 + 2, y1 + 16 if inside else y1 - 6), 0.5, (255, 120, 255))
        reason = det.why.split(":", 1)[-1].strip()
        first = y1 + (30 if inside else 14)
        for k, chunk in enumerate(reason.split(", ")[:3]):
            _label(out, chunk, (x1 + 3, first + 13 * k), 0.38)
    return out


def render_recognition_panels(
    frame_bgr: np.ndarray,
    colour_masks: dict[str, np.ndarray],
    scene_map: np.ndarray,
    parts: dict[str, float],
    detections: list[Detection],
    panel_size: int = 320,
) -> np.ndarray:
    """One image: colour-mask panels, the scene parts with names, and the labelled detections.

    Parameters
    ----------
    frame_bgr : ndarray
        The frame (BGR uint8); detection boxes are in its pixels.
    colour_masks : dict
        Colour name -> mask (any size; 255 = colour), e.g. ``SceneResult.colour_masks``.
    scene_map : ndarray
        Class-id map (any size).
    parts : dict
        Part name -> area share, listed under the scene panel.
    detections : list of Detection
        Labelled detections.
    panel_size : int
        Longer side of each small panel (a portrait frame's panels are this tall and narrower).

    Returns
    -------
    ndarray
        BGR uint8 figure: a top row of up to four colour masks and a bottom row with the scene parts
        and the labels.
    """
    h, w = frame_bgr.shape[:2]
    pw, ph = fit_longer_side(h, w, panel_size)

    def fit(img: np.ndarray, interp=cv2.INTER_AREA) -> np.ndarray:
        return cv2.resize(img, (pw, ph), interpolation=interp)

    mask_panels = []
    for name in [c for c in PANEL_COLOURS if c in colour_masks][:4]:
        m = fit(colour_masks[name], cv2.INTER_NEAREST)
        mask_panels.append(_title(cv2.cvtColor(m, cv2.COLOR_GRAY2BGR), f"{name} areas"))
    while len(mask_panels) < 4:
        mask_panels.append(_title(np.zeros((ph, pw, 3), np.uint8), ""))
    top = np.hstack(mask_panels)

    big_w, big_h = 2 * pw, 2 * ph  # the two bottom panels span the four top ones
    frame_big = cv2.resize(frame_bgr, (big_w, big_h), interpolation=cv2.INTER_AREA)
    scene_panel = scene_overlay(frame_big, scene_map)
    shares = sorted(parts.items(), key=lambda kv: -kv[1])[:6]
    for k, (name, share) in enumerate(shares):
        _label(scene_panel, f"{name} {100 * share:.0f}%", (6, big_h - 8 - 15 * k), 0.45)
    scale = big_w / w
    scaled = [d.scaled(scale, scale) for d in detections]
    label_panel = draw_detections(frame_big, scaled)
    bottom = np.hstack([_title(scene_panel, "scene parts"), _title(label_panel, "labels and reasons")])
    return np.vstack([top, bottom])


def render_scene_legend(
    frame_bgr: np.ndarray, scene_map: np.ndarray, setting: str = "", confidence: float = 0.0
) -> np.ndarray:
    """Preview for ``motionscope scene --legend``: overlay with names plus a colour key of the classes present."""
    overlay = scene_overlay(frame_bgr, scene_map)
    present = [int(c) for c in np.unique(scene_map) if int(c) in SCENE_CLASSES and c != 0]
    key = np.zeros((18 * max(len(present), 1) + 26, 150, 3), np.uint8)
    if setting:
        _label(key, f"{setting} {confidence:.2f}", (4, 16), 0.45)
    for k, cid in enumerate(present):
        y = 26 + 18 * k
        cv2.rectangle(key, (4, y), (18, y + 12), CLASS_COLOURS_BGR[cid], -1)
        _label(key, SCENE_CLASSES[cid], (24, y + 11), 0.42)
    if key.shape[0] < overlay.shape[0]:
        key = np.vstack([key, np.zeros((overlay.shape[0] - key.shape[0], key.shape[1], 3), np.uint8)])
    else:
        overlay = np.vstack(
            [overlay, np.zeros((key.shape[0] - overlay.shape[0], overlay.shape[1], 3), np.uint8)]
        )
    return np.hstack([overlay, key])
