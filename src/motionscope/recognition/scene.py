"""Scene parts and indoor/outdoor setting from colour regions and position (thesis 3.9, Figure 3-33, 4.2).

The thesis first decides the *setting* (indoor or outdoor) from the colours in the frame, then names
the parts of the scene (sky, grass, trees, road, ...; ceiling, walls, floor indoors) from colour regions
and where they lie. Section 4.2 corrects the indoor rule: the ceiling is at the top, then the wall, then
the floor, and when one of the three is not found by colour but the other two are, it is filled in
between or beside them. This module restates those rules over colour masks (:mod:`.colour`), a small
texture measure and the row position, at a reduced working width (default 160 px) for speed; the map is
upsampled to the frame size with nearest-neighbour.

Class ids follow ``scene-parts/index.json`` (0-12) plus 13 wall, 14 ceiling, 15 floor.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..errors import InputError, OptionError
from .colour import ColourThresholds, colour_masks, load_colour_thresholds, to_hsv

SCENE_CLASSES: dict[int, str] = {
    0: "unlabelled",
    1: "sky",
    2: "grass",
    3: "tree",
    4: "road",
    5: "pavement",
    6: "building",
    7: "water",
    8: "mountain",
    9: "person",
    10: "vehicle",
    11: "animal",
    12: "other",
    13: "wall",
    14: "ceiling",
    15: "floor",
}
CLASS_IDS: dict[str, int] = {name: cid for cid, name in SCENE_CLASSES.items()}

#: BGR preview colour per class id (used by the legend writer and figures).
CLASS_COLOURS_BGR: dict[int, tuple[int, int, int]] = {
    0: (0, 0, 0),
    1: (235, 206, 135),
    2: (60, 200, 60),
    3: (20, 110, 20),
    4: (128, 64, 128),
    5: (180, 180, 200),
    6: (70, 70, 160),
    7: (200, 90, 20),
    8: (90, 120, 140),
    9: (60, 20, 220),
    10: (142, 0, 0),
    11: (0, 160, 255),
    12: (120, 120, 120),
    13: (170, 220, 240),
    14: (255, 255, 200),
    15: (40, 90, 150),
}

OUTDOOR_PARTS = ("sky", "grass", "tree", "road", "pavement", "building", "water", "mountain")
INDOOR_PARTS = ("wall", "ceiling", "floor")


@dataclass(frozen=True)
class SceneRules:
    """Tunable limits of the scene-part rules.

    The defaults were chosen by a coordinate search for mean IoU on the even-numbered images (sorted by
    name) of the scene-parts set; the odd-numbered half is kept for checking (see docs/recognition.md).

    Row limits are fractions of the image height (0 = top); texture is the mean absolute gradient of V
    (:func:`texture_map`, 0-255 units); saturation and value limits are OpenCV 8-bit units (0-255).
    """

    work_width: int = 160
    smooth_max: float = 14.0  # water and general "smooth surface" limit
    sky_smooth_max: float = 12.0
    sky_min_value: int = 120
    sky_top_rows: float = 0.12  # a sky region must reach into this top band
    sky_max_row: float = 0.50
    sky_max_warm_share: float = 0.10
    sky_blue_max_b: float = -6.0  # a warm-flagged region this blue (mean CIELab b*) is still sky
    ground_row: float = 0.45  # water lies below this row
    grass_texture_max: float = 22.0
    grass_min_saturation: int = 60
    grass_min_value: int = 70
    grass_min_row: float = 0.0
    dull_foliage_min_texture: float = 10.0
    dull_foliage_max_row: float = 0.65
    water_min_saturation: int = 70
    road_max_saturation: int = 110
    road_texture_max: float = 18.0
    road_min_row: float = 0.60
    building_max_row: float = 0.60
    building_top_reach: float = 0.25  # a building region must reach into this top band
    indoor_threshold: float = 0.15  # outdoor evidence below this means indoor
    setting_green_weight: float = 1.0
    setting_brown_weight: float = 1.0
    indoor_wall_max_texture: float = 14.0
    setting_vertical_edge_floor: float = 0.12  # above the outdoor 90th percentile (0.09-0.10)
    setting_vertical_edge_weight: float = 2.0
    crown_min_texture: float = 8.0  # a leafy or bare crown is textured ...
    crown_max_coherence: float = 0.5  # ... in every direction (buildings: straight edges)
    coherence_window: int = 7
    coherence_min_texture: float = 3.0  # above sensor noise (flat sky: median texture 1)
    crown_window: int = 41  # coherence and texture are averaged over this window


@dataclass
class SceneResult:
    """Scene recognition of one image.

    Attributes
    ----------
    map : ndarray
        ``(H, W)`` uint8 class ids at the input image's size.
    parts : dict
        Area share (0-1) of each class present, by class name (unlabelled left out).
    setting : str
        ``indoor`` or ``outdoor``.
    setting_confidence : float
        Confidence in [0.5, 1] for ``setting``.
    colour_shares : dict
        Area share of each colour mask, by colour name (working resolution).
    colour_masks : dict
        The colour masks at working resolution (uint8, 255 = colour), for figures.
    work_map : ndarray or None
        The class map at working resolution (cheaper for per-box context look-ups).
    texture : ndarray or None
        The texture measure (:func:`texture_map`) at working resolution, for the combination with a
        scene model (:func:`~motionscope.recognition.learned.textured_sky_to_tree`).
    outdoor_evidence : float or None
        The frame's :func:`outdoor_evidence` (None when a scene model decided), for accumulating the
        setting over a video (:class:`SequenceSetting`).
    """

    map: np.ndarray
    parts: dict[str, float]
    setting: str
    setting_confidence: float
    colour_shares: dict[str, float] = field(default_factory=dict)
    colour_masks: dict[str, np.ndarray] = field(default_factory=dict)
    work_map: np.ndarray | None = None
    texture: np.ndarray | None = None
    outdoor_evidence: float | None = None

    def summary(self) -> dict:
        """JSON-able summary: setting, confidence and part shares (rounded)."""
        return {
            "setting": self.setting,
            "setting_confidence": round(float(self.setting_confidence), 3),
            "parts": {k: round(float(v), 4) for k, v in self.parts.items()},
        }


def texture_map(value: np.ndarray) -> np.ndarray:
    """Local texture: 5x5 mean of the absolute Sobel gradient of V (float32, ~0-255 units)."""
    v = value.astype(np.float32)
    gx = cv2.Sobel(v, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(v, cv2.CV_32F, 0, 1, ksize=3)
    return cv2.blur((np.abs(gx) + np.abs(gy)) * 0.125, (5, 5))


def orientation_coherence(value: np.ndarray, window: int = 7) -> np.ndarray:
    """Structure-tensor coherence of V over ``window`` x ``window`` pixels (float32, 0-1).

    1 where the local gradients share one direction (an edge, a window frame, a lane marking), near 0
    where they point every way (leaves, twigs against the sky, gravel). Flat areas give noise-level
    values; use it together with :func:`texture_map`.
    """
    v = value.astype(np.float32)
    gx = cv2.Sobel(v, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(v, cv2.CV_32F, 0, 1, ksize=3)
    k = (int(window), int(window))
    jxx = cv2.blur(gx * gx, k)
    jyy = cv2.blur(gy * gy, k)
    jxy = cv2.blur(gx * gy, k)
    return np.sqrt((jxx - jyy) ** 2 + 4.0 * jxy * jxy) / (jxx + jyy + 1e-3)


def vertical_edge_share(gray: np.ndarray, min_gradient: float = 60.0, max_angle_deg: float = 10.0) -> float:
    """Share of pixels on a strong, near-vertical edge (gradient within ``max_angle_deg`` of horizontal).

    Shelves, door frames, furniture and book spines fill indoor frames with straight vertical edges;
    at 160 px wide outdoor street and nature frames have few (scene-parts outdoor images: 90th
    percentile 0.10 for CamVid, 0.09 for MSRC; bookshelves 0.15-0.41). ``min_gradient`` is in raw
    3x3 Sobel units of an 8-bit image.
    """
    g = gray.astype(np.float32)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    strong = gx * gx + gy * gy > min_gradient * min_gradient
    vertical = np.abs(gy) <= np.abs(gx) * np.tan(np.radians(max_angle_deg))
    return float((strong & vertical).mean())


def _components_touching_top(mask: np.ndarray, top_rows: int) -> np.ndarray:
    """Keep the 8-connected components of ``mask`` that reach into the first ``top_rows`` rows."""
    if not mask.any():
        return mask.astype(bool)
    n, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    touching = np.unique(labels[: max(top_rows, 1)])
    keep = np.zeros(n, bool)
    keep[touching] = True
    keep[0] = False
    return keep[labels]


def _split_by_share(mask: np.ndarray, flag: np.ndarray, max_share: float) -> tuple[np.ndarray, np.ndarray]:
    """Split ``mask`` into components whose share of ``flag`` pixels is <= ``max_share`` and the rest."""
    if not mask.any():
        return mask, np.zeros_like(mask)
    n, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    area = np.bincount(labels.ravel(), minlength=n)
    flagged = np.bincount(labels.ravel(), weights=flag.ravel().astype(np.float64), minlength=n)
    keep = flagged <= max_share * np.maximum(area, 1)
    keep[0] = False
    kept = keep[labels]
    return kept, mask & ~kept


def _blue_components(mask: np.ndarray, bgr: np.ndarray, max_b: float) -> np.ndarray:
    """The 8-connected components of ``mask`` whose mean CIELab b* (centred on 0) is <= ``max_b``."""
    n, labels = cv2.connectedComponents(mask.astype(np.uint8), connectivity=8)
    b_star = cv2.cvtColor(bgr, cv2.COLOR_BGR2LAB)[..., 2].astype(np.float64) - 128.0
    area = np.bincount(labels.ravel(), minlength=n)
    b_sum = np.bincount(labels.ravel(), weights=b_star.ravel(), minlength=n)
    keep = b_sum <= max_b * np.maximum(area, 1)
    keep[0] = False
    return keep[labels]


def _components_touching_bottom(mask: np.ndarray, bottom_rows: int) -> np.ndarray:
    return _components_touching_top(mask[::-1], bottom_rows)[::-1]


#: Fewest rows the colour rules work on (a 160-px-wide 8:3 image has these): the layout rules read
#: rows (the sky's top rows, the road's bottom tenth), which a strip of a few rows does not have.
MIN_WORK_HEIGHT = 60


def _resize_to_width(bgr: np.ndarray, width: int) -> np.ndarray:
    """Shrink to ``width`` (aspect kept): pixel-area averaging by an integer factor, then linear.

    OpenCV's area resampling is fast only for integer factors, hence the two steps.
    """
    h, w = bgr.shape[:2]
    if w <= width:
        return bgr
    k = min(w // width, h)  # a strip fewer rows high than the factor keeps a row
    if k >= 2:
        hk, wk = (h // k) * k, (w // k) * k
        bgr = cv2.resize(bgr[:hk, :wk], (wk // k, hk // k), interpolation=cv2.INTER_AREA)
        h, w = bgr.shape[:2]
    if w > width:
        bgr = cv2.resize(bgr, (width, max(1, round(h * width / w))), interpolation=cv2.INTER_LINEAR)
    return bgr


def outdoor_evidence(
    sky: float,
    green: float,
    road: float,
    water: float,
    brown: float = 0.0,
    green_weight: float = 1.0,
    brown_weight: float = 1.0,
    warm_surface: float = 0.0,
    vertical_edges: float = 0.0,
    vertical_edge_floor: float = 0.12,
    vertical_edge_weight: float = 2.0,
) -> float:
    """Evidence that a scene is outdoors, from area shares (0-1 each).

    Sky, greenery, road and water speak for outdoors; brown off the ground (wood, warm indoor light), bright smooth
    warm-tinted surfaces at the top (walls, ceilings) and a density of straight vertical edges above
    what outdoor frames show (``vertical_edges`` over ``vertical_edge_floor``, see
    :func:`vertical_edge_share`) against it.
    Weights were fitted for balanced indoor/outdoor accuracy on the scene-parts images whose setting is
    known (see docs/recognition.md).
    """
    return float(
        min(1.0, 1.6 * sky + green_weight * green + 0.8 * road + 1.0 * water)
        - brown_weight * brown
        - 1.5 * warm_surface
        - vertical_edge_weight * max(0.0, vertical_edges - vertical_edge_floor)
    )


def decide_setting(evidence: float, threshold: float) -> tuple[str, float]:
    """Indoor/outdoor and a confidence in [0.5, 1] from outdoor evidence and its decision threshold."""
    margin = (evidence - threshold) / max(threshold, 1e-6)
    confidence = 1.0 / (1.0 + np.exp(-4.0 * abs(margin)))
    return ("outdoor" if evidence >= threshold else "indoor"), float(confidence)


class SequenceSetting:
    """Indoor/outdoor of a video decided online from the outdoor evidence of its frames so far.

    A video's setting rarely changes, while one frame's colour evidence swings with what the camera
    points at (a wall of brown rock, a bright patch of overcast sky). The decision is taken on a running
    mean of the evidence: the plain mean of the first ``memory`` frames, then an exponential mean with
    weight ``1 / memory``, so a real change (walking out of a door) still wins after a few ``memory``
    frames.

    Parameters
    ----------
    threshold : float
        Decision threshold of :func:`decide_setting` (``SceneRules.indoor_threshold``).
    memory : int
        Frames (scene refreshes) the mean spans; 1 = every frame decides alone.
    """

    def __init__(self, threshold: float, memory: int) -> None:
        self.threshold = float(threshold)
        self.memory = max(int(memory), 1)
        self.reset()

    def reset(self) -> None:
        """Forget the evidence (a new video)."""
        self.mean: float | None = None
        self.count = 0

    def update(self, evidence: float, other: float = 0.0) -> tuple[str, float]:
        """Add one frame's outdoor evidence; the setting and confidence of the sequence so far.

        ``other`` is outdoor evidence of another source summarised over the sequence so far (the
        objects found in it, :class:`~.learned.ObjectSettingEvidence`), added to the running mean
        for the decision (not to the mean: it is a summary already).
        """
        self.count += 1
        weight = 1.0 / min(self.count, self.memory)
        self.mean = evidence if self.mean is None else self.mean + weight * (evidence - self.mean)
        return decide_setting(self.mean + other, self.threshold)


def _outdoor_layout(
    masks: dict[str, np.ndarray],
    hsv: np.ndarray,
    texture: np.ndarray,
    rows: np.ndarray,
    rules: SceneRules,
    bgr: np.ndarray | None = None,
):
    """Label sky, grass, tree, road, water and building pixels; returns the map and the raw shares.

    ``bgr`` (the working-size image) lets a clearly blue region keep its sky label even when a few of
    its pixels look warm (clouds lit by a low sun); without it only the warm-share test applies.
    """
    smooth = texture < rules.smooth_max
    h, w = smooth.shape
    out = np.zeros((h, w), np.uint8)
    m = {k: v > 0 for k, v in masks.items()}
    hue, sat, val = hsv[..., 0], hsv[..., 1], hsv[..., 2]
    r = rules
    skyish = (m["sky_blue"] | m["white"] | m["gray"] | m["blue"]) & ~m["foliage"] & (val >= r.sky_min_value)
    sky_cand = skyish & (texture < r.sky_smooth_max) & (rows < r.sky_max_row)
    sky = _components_touching_top(sky_cand, int(r.sky_top_rows * h))
    # Real sky is blue-tinted or neutral; a bright smooth region with a warm tint in more than a few
    # percent of its pixels is a wall or ceiling (measured: under 2% for 95% of labelled skies,
    # 16-21% for the bedroom wall).
    warm = ((hue <= 30) | (hue >= 140)) & (sat >= 10)
    sky, warm_surface = _split_by_share(sky, warm, r.sky_max_warm_share)
    if bgr is not None and warm_surface.any():
        # A wall or ceiling is neutral to warm; a region whose mean CIELab b* is clearly blue is sky
        # with some warm-lit clouds (msrc_20_21: b* -12.6; the bedroom wall: b* -1.1).
        blue_sky = _blue_components(warm_surface, bgr, r.sky_blue_max_b)
        sky |= blue_sky
        warm_surface &= ~blue_sky
    # Dull textured green: shaded or distant foliage has little saturation but keeps a green hue.
    dull_foliage = (
        (hue >= 25)
        & (hue <= 80)
        & (sat >= 15)
        & (texture >= r.dull_foliage_min_texture)
        & (rows < r.dull_foliage_max_row)
    )
    greenish = (m["green"] | m["foliage"] | dull_foliage) & ~sky
    # Grass is the smooth, saturated green of the ground; trees are the rest of the green.
    grass = (
        greenish
        & (texture < r.grass_texture_max)
        & (rows >= r.grass_min_row)
        & (val >= r.grass_min_value)
        & (sat >= r.grass_min_saturation)
    )
    tree = greenish & ~grass
    blue_hue = (hue >= 85) & (hue <= 125)
    water = (
        blue_hue
        & (sat >= r.water_min_saturation)
        & (val >= 80)
        & smooth
        & (rows >= r.ground_row)
        & ~sky
        & ~greenish
    )
    road_cand = (
        (sat < r.road_max_saturation)
        & (texture < r.road_texture_max)
        & (rows >= r.road_min_row)
        & ~sky
        & ~greenish
        & ~water
    )
    road = _components_touching_bottom(road_cand, max(1, int(0.1 * h)))
    if warm_surface.any():
        # A bright warm surface at the top that is one dull smooth surface with the ground at the bottom
        # is ground seen from above (paving under a drone), not a wall or a ceiling.
        # Surfaces are cut along Canny edges and joined 4-connected (as in :func:`indoor_layout`), so a
        # wall and the bed or floor below it stay apart.
        dull = (sat < r.road_max_saturation) & (texture < r.road_texture_max) & ~greenish & ~water
        dull &= cv2.Canny(val, 30, 90) == 0
        # Ground fills the bottom of the frame: the surface must cover half of the bottom band (a wall
        # that reaches the bottom edge beside the bed, bedroom frame 0, covers a few columns).
        n, labels = cv2.connectedComponents(dull.astype(np.uint8), connectivity=4)
        band = labels[h - max(1, int(0.1 * h)) :]
        reaching = np.bincount(band.ravel(), minlength=n) >= 0.5 * band.size
        reaching[0] = False
        warm_surface = warm_surface & ~reaching[labels]
    # Brown speaks for indoors as wood and warm lamp light above the floor; brown that the layout calls
    # ground (a dirt track, earth, paving seen from a drone) is outdoor ground and is not counted.
    brown_off_ground = float((m["brown"] & ~road).mean()) if "brown" in m else 0.0
    upper_rest = (rows < r.building_max_row) & ~sky & ~greenish & ~water & ~road
    # A tree crown, leafy or bare, is textured in every direction; a facade's texture is its straight
    # edges (scene-parts even half: median coherence 0.42 in trees, 0.63 in buildings).
    # Coherence is averaged over textured pixels only: in flat areas (a shadow, a plain wall) the
    # gradient is noise and points every way.
    k = (int(r.crown_window), int(r.crown_window))
    textured = (texture >= r.coherence_min_texture).astype(np.float32)
    coherence = orientation_coherence(val, r.coherence_window)
    mean_coherence = cv2.blur(coherence * textured, k) / np.maximum(cv2.blur(textured, k), 1e-3)
    crown = (mean_coherence <= r.crown_max_coherence) & (cv2.blur(texture, k) >= r.crown_min_texture)
    crown &= upper_rest
    tree |= crown
    # Dark pixels count too: a facade in shadow is still a building (scene-parts even half: building
    # IoU 0.39 -> 0.47 when they are no longer left unlabelled).
    building_cand = upper_rest & ~crown
    building = _components_touching_top(building_cand, int(r.building_top_reach * h))
    out[building] = CLASS_IDS["building"]
    out[road] = CLASS_IDS["road"]
    out[water] = CLASS_IDS["water"]
    out[tree] = CLASS_IDS["tree"]
    out[grass] = CLASS_IDS["grass"]
    out[sky] = CLASS_IDS["sky"]
    shares = {
        "warm_surface": float(warm_surface.mean()),
        "sky": float(sky.mean()),
        "green": float(greenish.mean()),
        "road": float(road.mean()),
        "water": float(water.mean()),
        "brown": brown_off_ground,
    }
    return out, shares


def indoor_layout(
    smooth_texture: np.ndarray, rows: np.ndarray, rules: SceneRules, value: np.ndarray | None = None
) -> np.ndarray:
    """Ceiling at the top, wall in the middle, floor at the bottom (thesis 4.2, corrected rule).

    Smooth surfaces (cut along Canny edges of ``value`` when given) are split into connected regions.
    A wide region that touches the top border and ends in the upper part is ceiling, one that touches
    the bottom border and starts in the lower half is floor, and other large smooth regions are wall. When exactly one of the three is missing, the
    unassigned pixels where it belongs are filled with it: wall between ceiling and floor, ceiling above
    the wall, floor below the wall. Textured pixels become ``other``.
    """
    h, w = smooth_texture.shape
    out = np.full((h, w), CLASS_IDS["other"], np.uint8)
    smooth = smooth_texture < rules.indoor_wall_max_texture
    if value is not None:
        # Cut smooth surfaces along edges so a wall and the floor or bed below it stay apart
        # (one-pixel Canny lines block 4-connected components).
        smooth &= cv2.Canny(value, 30, 90) == 0
    n, labels, stats, centroids = cv2.connectedComponentsWithStats(smooth.astype(np.uint8), connectivity=4)
    if n <= 1:
        return out
    top = stats[:, cv2.CC_STAT_TOP] / h
    bottom = (stats[:, cv2.CC_STAT_TOP] + stats[:, cv2.CC_STAT_HEIGHT]) / h
    area = stats[:, cv2.CC_STAT_AREA] / (h * w)
    cy = centroids[:, 1] / h
    big = area >= 0.01
    kind = np.zeros(n, np.uint8)
    span = stats[:, cv2.CC_STAT_WIDTH] / w
    # A ceiling spans most of the top of the frame; a narrow smooth patch up there is wall.
    is_ceiling = big & (top <= 0.02) & (bottom <= 0.45) & (span >= 0.6)
    is_floor = big & (bottom >= 0.98) & (top >= 0.5)
    is_wall = big & ~is_ceiling & ~is_floor & (cy < 0.8)
    kind[is_wall] = CLASS_IDS["wall"]
    kind[is_ceiling] = CLASS_IDS["ceiling"]
    kind[is_floor] = CLASS_IDS["floor"]
    kind[0] = 0
    labelled = kind[labels]
    labelled[labels == 0] = 0
    found = {c: bool((labelled == CLASS_IDS[c]).any()) for c in INDOOR_PARTS}
    free = labelled == 0
    if found["ceiling"] and found["floor"] and not found["wall"]:
        ceil_bottom = _lowest_row(labelled == CLASS_IDS["ceiling"]) / h
        floor_top = _highest_row(labelled == CLASS_IDS["floor"]) / h
        labelled[free & (rows >= ceil_bottom) & (rows <= floor_top)] = CLASS_IDS["wall"]
    elif found["wall"] and found["floor"] and not found["ceiling"]:
        wall_top = _highest_row(labelled == CLASS_IDS["wall"]) / h
        labelled[free & (rows < wall_top)] = CLASS_IDS["ceiling"]
    elif found["ceiling"] and found["wall"] and not found["floor"]:
        wall_bottom = _lowest_row(labelled == CLASS_IDS["wall"]) / h
        labelled[free & (rows > max(wall_bottom, 0.6))] = CLASS_IDS["floor"]
    # Close small gaps (patterned carpet or bedding) in the floor.
    floor = labelled == CLASS_IDS["floor"]
    if floor.any():
        closed = cv2.morphologyEx(floor.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)) > 0
        labelled[closed & (labelled == 0)] = CLASS_IDS["floor"]
    out[labelled > 0] = labelled[labelled > 0]
    return out


def _highest_row(mask: np.ndarray) -> int:
    rows = np.flatnonzero(mask.any(axis=1))
    return int(rows[0]) if rows.size else 0


def _lowest_row(mask: np.ndarray) -> int:
    rows = np.flatnonzero(mask.any(axis=1))
    return int(rows[-1]) + 1 if rows.size else 0


def upsample_map(scene_map: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Nearest-neighbour resize of a class map to ``shape`` = ``(height, width)``."""
    if scene_map.shape[:2] == tuple(shape):
        return scene_map
    return cv2.resize(scene_map, (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST)


def part_shares(scene_map: np.ndarray) -> dict[str, float]:
    """Area share of each class present in a scene map, by name (unlabelled left out)."""
    counts = np.bincount(scene_map.ravel(), minlength=len(SCENE_CLASSES))
    total = max(int(scene_map.size), 1)
    return {
        SCENE_CLASSES[i]: float(c) / total for i, c in enumerate(counts) if c and i in SCENE_CLASSES and i
    }


#: Colours the scene rules look at (the others are measured for figures only).
SCENE_RULE_COLOURS = ("green", "blue", "white", "gray", "sky_blue", "foliage", "dark", "brown")


def _as_bgr(image: np.ndarray) -> np.ndarray:
    """A uint8 gray (``(H, W)`` or ``(H, W, 1)``) or BGRA image as BGR; BGR as it is; an error that
    names the image as given for anything else."""
    channels = image.shape[2] if image.ndim == 3 else (1 if image.ndim == 2 else 0)
    if image.dtype != np.uint8 or channels not in (1, 3, 4) or image.size == 0:  # (empty: cv2.error)
        raise InputError(f"expected a uint8 BGR, gray or BGRA image, got {image.shape} {image.dtype}")
    if channels == 1:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2BGR)
    return cv2.cvtColor(image, cv2.COLOR_BGRA2BGR) if channels == 4 else image


def recognise_scene(
    bgr: np.ndarray,
    thresholds: ColourThresholds | None = None,
    rules: SceneRules | None = None,
    setting_hint: str | None = None,
    full_size_map: bool = True,
    all_colours: bool = True,
) -> SceneResult:
    """Scene parts and setting of a BGR uint8 image from colour rules alone.

    Parameters
    ----------
    bgr : ndarray
        ``(H, W, 3)`` uint8 BGR image.
    thresholds : ColourThresholds, optional
        Colour thresholds (default: the packaged file).
    rules : SceneRules, optional
        Rule limits (defaults documented on :class:`SceneRules`).
    setting_hint : str, optional
        Force ``indoor`` or ``outdoor`` (e.g. from a learned model); the confidence is then 1.
    full_size_map : bool
        Upsample the map to the image size (False: ``map`` is the working-size map, for speed).
    all_colours : bool
        Measure every colour of ``thresholds`` (False: only those the rules use, for speed).

    Returns
    -------
    SceneResult
    """
    if setting_hint not in (None, "indoor", "outdoor"):
        raise OptionError(f"setting_hint must be indoor, outdoor or None, got {setting_hint!r}")
    thresholds = thresholds or _default_thresholds()
    rules = rules or SceneRules()
    image = _as_bgr(bgr)
    # A panorama keeps MIN_WORK_HEIGHT rows (8000x500 at 160 px wide was 10 rows, and lost its
    # sky); an image of usual shape (up to 8:3) is worked at work_width as before.
    width = max(rules.work_width, math.ceil(MIN_WORK_HEIGHT * image.shape[1] / image.shape[0]))
    small = _resize_to_width(image, width)
    h, w = small.shape[:2]
    names = None if all_colours else [c for c in SCENE_RULE_COLOURS if c in thresholds.colours]
    masks = colour_masks(small, thresholds, names)
    hsv = to_hsv(small)
    texture = texture_map(hsv[..., 2])
    rows = ((np.arange(h, dtype=np.float32) + 0.5) / h)[:, None] * np.ones((1, w), np.float32)
    outdoor_map, shares = _outdoor_layout(masks, hsv, texture, rows, rules, small)
    evidence = outdoor_evidence(
        shares["sky"],
        shares["green"],
        shares["road"],
        shares["water"],
        shares["brown"],
        rules.setting_green_weight,
        rules.setting_brown_weight,
        shares["warm_surface"],
        vertical_edge_share(hsv[..., 2]),
        rules.setting_vertical_edge_floor,
        rules.setting_vertical_edge_weight,
    )
    if setting_hint in ("indoor", "outdoor"):
        setting, confidence = setting_hint, 1.0
    else:
        setting, confidence = decide_setting(evidence, rules.indoor_threshold)
    small_map = outdoor_map if setting == "outdoor" else indoor_layout(texture, rows, rules, hsv[..., 2])
    small_map = cv2.medianBlur(small_map, 3)
    full = upsample_map(small_map, bgr.shape[:2]) if full_size_map else small_map
    return SceneResult(
        map=full,
        parts=part_shares(small_map),
        setting=setting,
        setting_confidence=confidence,
        colour_shares={k: float((v > 0).mean()) for k, v in masks.items()},
        colour_masks=masks,
        work_map=small_map,
        texture=texture,
        outdoor_evidence=evidence,
    )


_THRESHOLDS_CACHE: list[ColourThresholds] = []


def _default_thresholds() -> ColourThresholds:
    """The packaged thresholds, loaded once (it is a read-only constant of the package)."""
    if not _THRESHOLDS_CACHE:
        _THRESHOLDS_CACHE.append(load_colour_thresholds())
    return _THRESHOLDS_CACHE[0]
