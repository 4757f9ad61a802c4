"""Colour measurement in HSV space (thesis section 3.8, Table 3-4, Code snippets 3-19 to 3-24).

A colour is a box in HSV space: a pixel has the colour when its hue, saturation and value all lie in
the colour's ranges (``hueMask & saturationMask & valueMask``); connected specks smaller than 6 pixels
are then removed (Matlab's ``bwareaopen``). The thresholds are kept in the thesis's Matlab ``rgb2hsv``
units (each channel in [0, 1]) in ``data/colour_thresholds.json`` and converted here to OpenCV's 8-bit
HSV (H in 0-179 = degrees / 2, S and V in 0-255).

Hue is circular: a range whose low end is above its high end wraps through 0, and a high end of 1.00
includes hue 0 (pure red), because 1.00 and 0.00 are the same angle. Matlab's ``rgb2hsv`` never returns
exactly 1.00, so the thesis's literal red range 0.80-1.00 would miss pure red; closing the circle is the
evident intent.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ..jsonio import read_json_file

#: Folder of the packaged data files.
DATA_DIR = Path(__file__).resolve().parent.parent / "data"

#: Colours of thesis Table 3-4, in the order its figures show them.
THESIS_COLOURS = ("red", "green", "blue", "white", "gray")


@dataclass(frozen=True)
class ColourThreshold:
    """Low/high HSV limits of one colour in Matlab ``rgb2hsv`` units (all in [0, 1]).

    Attributes
    ----------
    name : str
    hue, saturation, value : tuple of float
        ``(low, high)``; for hue, ``low > high`` wraps through 0.
    origin : str
        Where the numbers come from (``thesis Table 3-4`` or a documented extension).
    """

    name: str
    hue: tuple[float, float]
    saturation: tuple[float, float]
    value: tuple[float, float]
    origin: str = ""


@dataclass(frozen=True)
class ColourThresholds:
    """A loaded threshold file: the colours by name and the speck size limit."""

    colours: dict[str, ColourThreshold]
    min_area_px: int = 6


@dataclass(frozen=True)
class ColourRegion:
    """One connected region of a colour mask.

    Attributes
    ----------
    colour : str
    box : tuple of int
        ``(x1, y1, x2, y2)``, x2/y2 exclusive, in the mask's pixels.
    centroid : tuple of float
        ``(x, y)``.
    area : int
        Pixels in the region.
    position : str
        ``"<top|middle|bottom>-<left|centre|right>"`` of the centroid in thirds of the frame.
    """

    colour: str
    box: tuple[int, int, int, int]
    centroid: tuple[float, float]
    area: int
    position: str


def _pair(raw, what: str) -> tuple[float, float]:
    if not isinstance(raw, (list, tuple)) or len(raw) != 2:
        raise InputError(f"colour thresholds: {what} must be a [low, high] pair")
    try:
        lo, hi = float(raw[0]), float(raw[1])
    except (TypeError, ValueError):
        raise InputError(f"colour thresholds: {what} must hold two numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= 1.0 and 0.0 <= hi <= 1.0):
        raise InputError(f"colour thresholds: {what} must lie in [0, 1] (Matlab units), got {raw!r}")
    return lo, hi


def parse_colour_thresholds(doc: object, source: str = "colour thresholds") -> ColourThresholds:
    """Validate a decoded threshold document; raises :class:`InputError` naming the problem."""
    if not isinstance(doc, dict) or not isinstance(doc.get("colours"), dict) or not doc["colours"]:
        raise InputError(f"{source}: expected an object with a non-empty 'colours' object")
    colours: dict[str, ColourThreshold] = {}
    for name, spec in doc["colours"].items():
        if not isinstance(spec, dict):
            raise InputError(f"{source}: colour {name!r} must be an object with h, s, v pairs")
        missing = [k for k in ("h", "s", "v") if k not in spec]
        if missing:
            raise InputError(f"{source}: colour {name!r} lacks {', '.join(missing)}")
        s = _pair(spec["s"], f"{name}.s")
        v = _pair(spec["v"], f"{name}.v")
        if s[0] > s[1] or v[0] > v[1]:
            raise InputError(f"{source}: colour {name!r} has a saturation or value low above its high")
        colours[str(name)] = ColourThreshold(
            str(name), _pair(spec["h"], f"{name}.h"), s, v, str(spec.get("origin", ""))
        )
    min_area = doc.get("min_area_px", 6)
    if not isinstance(min_area, int) or isinstance(min_area, bool) or min_area < 0:
        raise InputError(f"{source}: min_area_px must be a non-negative integer")
    return ColourThresholds(colours, min_area)


def load_colour_thresholds(path: str | Path | None = None) -> ColourThresholds:
    """Load colour thresholds from ``path`` (default: the packaged ``data/colour_thresholds.json``).

    Raises
    ------
    InputError
        When the file cannot be read, is not JSON, or a colour entry is malformed.
    """
    target = DATA_DIR / "colour_thresholds.json" if path is None else Path(path)
    doc = read_json_file(target, "colour thresholds")
    return parse_colour_thresholds(doc, "colour_thresholds.json" if path is None else str(path))


@functools.lru_cache(maxsize=256)
def opencv_ranges(th: ColourThreshold) -> list[tuple[np.ndarray, np.ndarray]]:
    """Convert Matlab-unit limits into ``cv2.inRange`` bounds for 8-bit OpenCV HSV.

    Returns one ``(low, high)`` pair of uint8 triplets, or two when the hue range wraps through 0.
    OpenCV's 8-bit hue is degrees / 2 (0-179), so Matlab hue ``h`` maps to ``h * 180``.
    """
    s_lo, s_hi = (round(x * 255) for x in th.saturation)
    v_lo, v_hi = (round(x * 255) for x in th.value)
    h_lo, h_hi = th.hue
    lo_cv, hi_cv = round(h_lo * 180), round(h_hi * 180)

    def pair(a: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        return np.array([a, s_lo, v_lo], np.uint8), np.array([b, s_hi, v_hi], np.uint8)

    if h_lo <= h_hi:
        if h_hi >= 1.0:  # closing the circle: hue 1.00 is hue 0
            return [pair(lo_cv, 179), pair(0, 0)] if lo_cv > 0 else [pair(0, 179)]
        return [pair(lo_cv, min(hi_cv, 179))]
    # wrap through 0: [low, 1) and [0, high]
    return [pair(min(lo_cv, 179), 179), pair(0, hi_cv)]


def to_hsv(bgr: np.ndarray) -> np.ndarray:
    """8-bit OpenCV HSV of a BGR uint8 image (raises InputError for other shapes)."""
    if bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.dtype != np.uint8:
        raise InputError(f"expected an (H, W, 3) uint8 BGR image, got {bgr.shape} {bgr.dtype}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)


def remove_specks(mask: np.ndarray, min_area: int) -> np.ndarray:
    """Drop 8-connected components smaller than ``min_area`` pixels (Matlab ``bwareaopen``)."""
    if min_area <= 1 or not mask.any():
        return mask
    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask, connectivity=8)
    keep = stats[:, cv2.CC_STAT_AREA] >= min_area
    if keep[1:].all():
        return mask
    lut = np.where(keep, np.uint8(255), np.uint8(0))
    lut[0] = 0
    return lut[labels]


def colour_mask(hsv: np.ndarray, th: ColourThreshold, min_area: int = 6) -> np.ndarray:
    """Mask (uint8, 255 = has the colour) of one colour over an 8-bit OpenCV HSV image."""
    mask = None
    for lo, hi in opencv_ranges(th):
        part = cv2.inRange(hsv, lo, hi)
        mask = part if mask is None else cv2.bitwise_or(mask, part)
    return remove_specks(mask, min_area)


def colour_masks(
    bgr: np.ndarray, thresholds: ColourThresholds, names: list[str] | tuple[str, ...] | None = None
) -> dict[str, np.ndarray]:
    """Masks of the named colours (default: all in ``thresholds``) for a BGR uint8 image.

    Parameters
    ----------
    bgr : ndarray
        ``(H, W, 3)`` uint8 BGR image.
    thresholds : ColourThresholds
        The HSV ranges of each colour (thesis Table 3-4, :func:`load_colour_thresholds`).
    names : sequence of str, optional
        The colours to measure (default: every colour of ``thresholds``).

    Returns
    -------
    dict of str to ndarray
        ``(H, W)`` bool mask per colour, specks under the thresholds' ``min_area_px`` removed (6 px).

    Raises
    ------
    InputError
        For an image of another shape or type, or a colour ``thresholds`` does not have.
    """
    hsv = to_hsv(bgr)
    names = list(thresholds.colours) if names is None else list(names)
    unknown = [n for n in names if n not in thresholds.colours]
    if unknown:
        raise InputError(f"unknown colour(s) {', '.join(unknown)}; known: {', '.join(thresholds.colours)}")
    return {n: colour_mask(hsv, thresholds.colours[n], thresholds.min_area_px) for n in names}


def position_word(x: float, y: float, width: int, height: int) -> str:
    """Name the third of the frame a point lies in, e.g. ``"top-left"`` or ``"bottom-centre"``."""
    rows = ("top", "middle", "bottom")
    cols = ("left", "centre", "right")
    r = rows[min(2, int(3 * y / max(height, 1)))]
    c = cols[min(2, int(3 * x / max(width, 1)))]
    return f"{r}-{c}"


def colour_regions(mask: np.ndarray, colour: str, min_area: int = 6) -> list[ColourRegion]:
    """Connected regions of a colour mask with box, centroid, area and position, largest first."""
    if not mask.any():
        return []
    n, _, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
    h, w = mask.shape[:2]
    out = []
    for i in np.flatnonzero(stats[1:, cv2.CC_STAT_AREA] >= max(min_area, 1)) + 1:
        x, y, bw, bh, area = (int(v) for v in stats[i])
        cx, cy = float(centroids[i][0]), float(centroids[i][1])
        out.append(ColourRegion(colour, (x, y, x + bw, y + bh), (cx, cy), area, position_word(cx, cy, w, h)))
    out.sort(key=lambda r: -r.area)
    return out


def matlab_rgb2hsv(rgb: np.ndarray) -> np.ndarray:
    """Reference HSV in Matlab ``rgb2hsv`` units (float, each channel in [0, 1]) for checking.

    Vectorised re-statement of Matlab's formula: V = max, S = (max - min) / max, H = hue angle / 360.
    """
    x = rgb.astype(np.float64) / 255.0
    r, g, b = x[..., 0], x[..., 1], x[..., 2]
    v = x.max(axis=-1)
    delta = v - x.min(axis=-1)
    s = np.divide(delta, v, out=np.zeros_like(v), where=v > 0)
    safe = np.where(delta > 0, delta, 1.0)
    h = np.where(v == r, ((g - b) / safe) % 6.0, np.where(v == g, (b - r) / safe + 2.0, (r - g) / safe + 4.0))
    h = np.where(delta > 0, h / 6.0, 0.0)
    return np.stack([h, s, v], axis=-1)
