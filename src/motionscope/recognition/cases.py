"""Case-based reasoning over a detection's shape, motion and scene context (thesis 3.9, Figure 3-33).

The thesis names an object from common-sense cases: tall narrow shapes are people, short wide fast
ones are vehicles, and the scene (road, grass, sky, indoor or outdoor) narrows the choice. A *case* is
a block of conditions with a conclusion; following the thesis, a case fires when *two or more* of its
conditions hold (``min_satisfied``, default 2). Fired cases add their weight, scaled by the fraction of
their conditions that hold, to their conclusion's score; the scores are normalised into
``label_scores`` and the best label wins. ``why`` names the cases that fired for it.

The cases live in ``data/case_base.json`` (format documented in ``docs/recognition.md``); this module
computes the features the conditions refer to, evaluates the case base, keeps the box shape over track
ids (:class:`TrackAspectHistory`, feature ``track_aspect``) and smooths labels over them
(:class:`TrackLabelSmoother`).
"""

from __future__ import annotations

import math
import operator
from collections import defaultdict, deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..jsonio import read_json_file
from ..results import CameraMotion, Detection
from .scene import CLASS_IDS, SCENE_CLASSES

DATA_DIR = Path(__file__).resolve().parent.parent / "data"
LABELS = ("person", "vehicle", "animal", "other")
OPERATORS = ("<", "<=", ">", ">=", "==", "between")
#: Scene parts whose shares under, around and inside a box are offered as features.
CONTEXT_PARTS = ("sky", "grass", "tree", "road", "pavement", "building", "water", "wall", "floor")


#: The comparison of each operator but ``between`` (looked up, not all five evaluated per condition).
_COMPARE = {"<": operator.lt, "<=": operator.le, ">": operator.gt, ">=": operator.ge, "==": operator.eq}


@dataclass(frozen=True)
class Condition:
    """``feature op value``; for ``between``, ``value`` is ``(low, high)`` inclusive."""

    feature: str
    op: str
    value: float | tuple[float, float]

    def holds(self, features: dict[str, float]) -> bool | None:
        """True/False, or None when the feature is not available (it then counts as not holding)."""
        x = features.get(self.feature)
        if x is None or not math.isfinite(x):
            return None
        v = self.value
        if self.op == "between":
            return v[0] <= x <= v[1]  # type: ignore[index]
        return _COMPARE[self.op](x, v)

    def describe(self) -> str:
        if self.op == "between":
            return f"{self.feature} in [{self.value[0]:g}, {self.value[1]:g}]"  # type: ignore[index]
        return f"{self.feature} {self.op} {self.value:g}"


@dataclass(frozen=True)
class Case:
    """A block of conditions concluding a label.

    It fires when ``min_satisfied`` of ``conditions`` hold, every feature in ``requires`` is known and
    none of the ``unless`` conditions holds.
    """

    name: str
    conclusion: str
    conditions: tuple[Condition, ...]
    weight: float = 1.0
    min_satisfied: int = 2
    requires: tuple[str, ...] = ()
    unless: tuple[Condition, ...] = ()
    note: str = ""


@dataclass(frozen=True)
class CaseBase:
    """The loaded case base: labels, prior score per label and the cases."""

    labels: tuple[str, ...]
    prior: dict[str, float]
    cases: tuple[Case, ...]


@dataclass
class CaseDecision:
    """Outcome of evaluating the case base for one detection."""

    label: str
    scores: dict[str, float]
    fired: list[tuple[str, str, float]] = field(default_factory=list)  # (case, conclusion, strength)

    @property
    def why(self) -> str:
        """Names of the cases that supported the winning label, strongest first."""
        names = [name for name, concl, _ in sorted(self.fired, key=lambda f: -f[2]) if concl == self.label]
        return f"{self.label}: " + (", ".join(names) if names else "prior only")


def _number(raw, where: str) -> float:
    if isinstance(raw, bool) or not isinstance(raw, (int, float)) or not math.isfinite(raw):
        raise InputError(f"{where}: expected a finite number, got {raw!r}")
    return float(raw)


def _parse_conditions(raw: list, where: str) -> list[Condition]:
    conds = []
    for cond in raw:
        if not isinstance(cond, dict) or not isinstance(cond.get("feature"), str):
            raise InputError(f"{where}: each condition needs a 'feature' name")
        op = cond.get("op")
        if op not in OPERATORS:
            raise InputError(f"{where}: operator {op!r} is not one of {', '.join(OPERATORS)}")
        if op == "between":
            v = cond.get("value")
            if not isinstance(v, list) or len(v) != 2:
                raise InputError(f"{where}: 'between' needs a [low, high] value")
            value: float | tuple[float, float] = (_number(v[0], where), _number(v[1], where))
        else:
            value = _number(cond.get("value"), f"{where}: {cond['feature']}")
        conds.append(Condition(cond["feature"], op, value))
    return conds


def parse_case_base(doc: object, source: str = "case base") -> CaseBase:
    """Validate a decoded case-base document; raises :class:`InputError` naming the problem."""
    if not isinstance(doc, dict):
        raise InputError(f"{source}: expected a JSON object")
    labels = doc.get("labels", list(LABELS))
    if not isinstance(labels, list) or not labels or not all(isinstance(x, str) for x in labels):
        raise InputError(f"{source}: 'labels' must be a non-empty list of names")
    prior_raw = doc.get("prior", {})
    if not isinstance(prior_raw, dict):
        raise InputError(f"{source}: 'prior' must be an object label -> number")
    prior = {lab: _number(prior_raw.get(lab, 0.0), f"{source}: prior.{lab}") for lab in labels}
    cases_raw = doc.get("cases")
    if not isinstance(cases_raw, list) or not cases_raw:
        raise InputError(f"{source}: 'cases' must be a non-empty list")
    default_min = doc.get("min_satisfied", 2)
    cases = []
    for i, c in enumerate(cases_raw):
        where = f"{source}: case {i + 1}"
        if not isinstance(c, dict):
            raise InputError(f"{where}: must be an object")
        name = c.get("name")
        if not isinstance(name, str) or not name:
            raise InputError(f"{where}: needs a 'name'")
        where = f"{source}: case {name!r}"
        conclusion = c.get("conclusion")
        if conclusion not in labels:
            raise InputError(f"{where}: conclusion {conclusion!r} is not one of {labels}")
        conds_raw = c.get("conditions")
        if not isinstance(conds_raw, list) or not conds_raw:
            raise InputError(f"{where}: 'conditions' must be a non-empty list")
        conds = _parse_conditions(conds_raw, where)
        unless_raw = c.get("unless", [])
        if not isinstance(unless_raw, list):
            raise InputError(f"{where}: 'unless' must be a list of conditions")
        unless = _parse_conditions(unless_raw, where) if unless_raw else []
        min_sat = c.get("min_satisfied", default_min)
        if not isinstance(min_sat, int) or isinstance(min_sat, bool) or not 1 <= min_sat <= len(conds):
            raise InputError(f"{where}: min_satisfied must be an integer from 1 to {len(conds)}")
        requires = c.get("requires", [])
        if not isinstance(requires, list) or not all(isinstance(x, str) for x in requires):
            raise InputError(f"{where}: 'requires' must be a list of feature names")
        cases.append(
            Case(
                name=name,
                conclusion=conclusion,
                conditions=tuple(conds),
                weight=_number(c.get("weight", 1.0), f"{where}: weight"),
                min_satisfied=min_sat,
                requires=tuple(requires),
                unless=tuple(unless),
                note=str(c.get("note", "")),
            )
        )
    return CaseBase(tuple(labels), prior, tuple(cases))


def load_case_base(path: str | Path | None = None) -> CaseBase:
    """Load a case base (default: the packaged ``data/case_base.json``).

    Parameters
    ----------
    path : str or Path, optional
        A case-base JSON file in the packaged file's layout.

    Returns
    -------
    CaseBase

    Raises
    ------
    InputError
        When the file is missing or malformed (the message says where).
    """
    target = Path(path) if path is not None else DATA_DIR / "case_base.json"
    doc = read_json_file(target, "case base")
    return parse_case_base(doc, str(target) if path is not None else "case_base.json")


def evaluate_cases(case_base: CaseBase, features: dict[str, float]) -> CaseDecision:
    """Fire the cases whose ``min_satisfied`` conditions hold and score every label.

    Parameters
    ----------
    case_base : CaseBase
        From :func:`load_case_base`.
    features : dict of str to float
        The object's shape, size, motion and context features (:func:`detection_features`); a case
        that needs a feature that is missing (None) does not fire.

    Returns
    -------
    CaseDecision
        The label with the highest score, every label's score and the cases that fired.
    """
    scores = dict(case_base.prior)
    fired = []
    for case in case_base.cases:
        if any(features.get(f) is None for f in case.requires):
            continue
        if any(cond.holds(features) for cond in case.unless):
            continue
        held = sum(bool(cond.holds(features)) for cond in case.conditions)
        if held >= case.min_satisfied:
            strength = case.weight * held / len(case.conditions)
            scores[case.conclusion] = scores.get(case.conclusion, 0.0) + strength
            fired.append((case.name, case.conclusion, strength))
    total = sum(max(v, 0.0) for v in scores.values())
    norm = {k: (max(v, 0.0) / total if total > 0 else 1.0 / len(scores)) for k, v in scores.items()}
    label = max(case_base.labels, key=lambda lab: (norm.get(lab, 0.0), -case_base.labels.index(lab)))
    return CaseDecision(label, norm, fired)


def _box_pixels(box, width: int, height: int) -> tuple[int, int, int, int]:
    # Python's min/max: np.clip on scalars costs ~20 us a call (four per detection and frame).
    x1, y1, x2, y2 = box
    return (
        min(max(math.floor(x1), 0), width),
        min(max(math.floor(y1), 0), height),
        min(max(math.ceil(x2), 0), width),
        min(max(math.ceil(y2), 0), height),
    )


def _counts(region: np.ndarray) -> np.ndarray:
    """Pixel count of each class id (0-15) in a block of a scene map."""
    return np.bincount(region.ravel(), minlength=len(SCENE_CLASSES))[: len(SCENE_CLASSES)]


def _shares(counts: np.ndarray, size: int) -> np.ndarray:
    """Share of each class id from :func:`_counts` of ``size`` pixels (zeros when empty)."""
    if size == 0:
        return np.zeros(len(SCENE_CLASSES))
    return counts / size


def context_features(
    scene_map: np.ndarray, box, map_scale: tuple[float, float] = (1.0, 1.0)
) -> dict[str, float]:
    """Shares of scene parts under, around and inside a box.

    ``under_*``: the strip below the box (a quarter of its height, at least 3 px) together with the
    bottom eighth of the box itself, since the object hides the ground it stands on. ``around_*``: a
    ring half the box size wide around it, the box excluded. ``inside_*``: the box.
    ``map_scale`` converts box coordinates to map pixels.
    """
    mh, mw = scene_map.shape[:2]
    sx, sy = map_scale
    bx = (box[0] * sx, box[1] * sy, box[2] * sx, box[3] * sy)
    x1, y1, x2, y2 = _box_pixels(bx, mw, mh)
    bw, bh = max(x2 - x1, 1), max(y2 - y1, 1)
    strip = max(3, bh // 4)
    below = scene_map[min(y2, mh) : min(mh, y2 + strip), x1:x2]
    bottom = scene_map[max(y1, y2 - max(1, bh // 8)) : y2, x1:x2]
    inside = scene_map[y1:y2, x1:x2]
    inside_counts = _counts(inside)
    mx, my = max(2, bw // 2), max(2, bh // 2)
    ox1, oy1, ox2, oy2 = max(0, x1 - mx), max(0, y1 - my), min(mw, x2 + mx), min(mh, y2 + my)
    ring_counts = _counts(scene_map[oy1:oy2, ox1:ox2]) - inside_counts
    ring_total = max(int(ring_counts.sum()), 1)
    under_s = _shares(_counts(below) + _counts(bottom), below.size + bottom.size)
    inside_s = _shares(inside_counts, inside.size)
    out: dict[str, float] = {}
    for part in CONTEXT_PARTS:
        cid = CLASS_IDS[part]
        out[f"under_{part}"] = float(under_s[cid])
        out[f"around_{part}"] = float(ring_counts[cid]) / ring_total
        out[f"inside_{part}"] = float(inside_s[cid])
    out["around_green"] = out["around_grass"] + out["around_tree"]
    out["under_ground"] = out["under_road"] + out["under_pavement"] + out["under_floor"]
    return out


def detection_features(
    detection: Detection,
    frame_size: tuple[int, int],
    camera: CameraMotion | None = None,
    others: list[Detection] | None = None,
    scene_map: np.ndarray | None = None,
    setting: str | None = None,
    learned: dict[str, float] | None = None,
    track_aspect: float | None = None,
) -> dict[str, float]:
    """The features the case base refers to, for one detection.

    Parameters
    ----------
    detection : Detection
        Box and own motion in frame pixels.
    frame_size : tuple of int
        ``(width, height)`` of the frame the box is in.
    camera : CameraMotion, optional
        Camera shift of the frame (same pixel units).
    others : list of Detection, optional
        The other detections of the frame (for relative speed).
    scene_map : ndarray, optional
        Scene class map; its size may differ from the frame (boxes are scaled).
    setting : str, optional
        ``indoor`` or ``outdoor``.
    learned : dict, optional
        ``label -> score`` from a learned detector (features ``learned_<label>``).
    track_aspect : float, optional
        Median box aspect over the detection's track (:class:`TrackAspectHistory`); the feature is
        absent without it.
    """
    width, height = frame_size
    diag = math.hypot(width, height)
    w, h = max(detection.width, 1e-6), max(detection.height, 1e-6)
    speed = math.hypot(*detection.motion)
    others = [o for o in (others or []) if o is not detection]
    other_speeds = [math.hypot(*o.motion) for o in others]
    f: dict[str, float] = {
        "aspect": h / w,
        "rel_area": (w * h) / max(width * height, 1),
        "rel_width": w / max(width, 1),
        "rel_height": h / max(height, 1),
        "centre_y": detection.centre[1] / max(height, 1),
        "bottom_y": detection.box[3] / max(height, 1),
        "speed_pct": 100.0 * speed / max(diag, 1e-6),
        "speed_vs_camera": speed / max(camera.shift if camera else 0.0, 1.0),
        "speed_vs_others": speed / max(float(np.median(other_speeds)), 1e-3) if other_speeds else 1.0,
        "n_others": float(len(others)),
    }
    if setting in ("indoor", "outdoor"):
        f["indoor"] = 1.0 if setting == "indoor" else 0.0
    if scene_map is not None:
        mh, mw = scene_map.shape[:2]
        f.update(context_features(scene_map, detection.box, (mw / max(width, 1), mh / max(height, 1))))
    along = motion_along_length(detection, diag)
    if along is not None:
        f["motion_along"] = along
    if track_aspect is not None:
        f["track_aspect"] = float(track_aspect)
    for label, score in (learned or {}).items():
        f[f"learned_{label}"] = float(score)
    return f


def motion_along_length(
    detection: Detection, diag: float, min_speed_pct: float = 0.1, min_elongation: float = 1.3
) -> float | None:
    """How far a detection moves along its box's longer side: ``|cos|`` of the angle between them.

    A car or an animal moves along its length, whatever the view (a car seen from a drone is a tall
    box moving up the image); an upright person walks across it (a tall box moving sideways). Only
    for a box at least ``min_elongation`` times as long as it is wide whose own motion is at least
    ``min_speed_pct`` % of the frame diagonal per frame (else None: no direction to compare).
    """
    w, h = max(detection.width, 1e-6), max(detection.height, 1e-6)
    mx, my = detection.motion
    speed = math.hypot(mx, my)
    if max(w, h) < min_elongation * min(w, h) or 100.0 * speed < min_speed_pct * diag:
        return None
    return abs(my if h > w else mx) / speed


class _TrackWindows:
    """The last ``window`` values of each track id; the oldest id is forgotten past ``max_tracks``."""

    def __init__(self, window: int, max_tracks: int = 1000) -> None:
        self.window = int(window)
        self.max_tracks = int(max_tracks)
        self._history: dict[int, deque] = defaultdict(lambda: deque(maxlen=self.window))

    def reset(self) -> None:
        self._history.clear()

    def _record(self, track_id: int, value: object) -> deque:
        """Append ``value`` to ``track_id``'s window and return the window."""
        if track_id not in self._history and len(self._history) >= self.max_tracks:
            self._history.pop(next(iter(self._history)))
        hist = self._history[track_id]
        hist.append(value)
        return hist


class TrackAspectHistory(_TrackWindows):
    """Median box aspect (height / width) over the last ``window`` frames of each track id.

    One frame can catch a person squat (arms out, bending, swinging a racket) or a duck turned
    end-on; over a second of its track the shape is more telling than in any one frame. Detections
    without a track id have no history (None). Old tracks are forgotten after ``max_tracks`` ids.
    """

    def __init__(self, window: int = 25, max_tracks: int = 1000) -> None:
        super().__init__(max(int(window), 1), max_tracks)

    def update(self, track_id: int | None, aspect: float) -> float | None:
        """Record ``aspect`` for ``track_id`` and return the median over its window (None: no id)."""
        if track_id is None:
            return None
        return float(np.median(self._record(track_id, float(aspect))))


class TrackLabelSmoother(_TrackWindows):
    """Average label scores over the last ``window`` frames of each track id.

    Detections without a track id pass through unchanged. Old tracks are forgotten after ``max_tracks``
    distinct ids to bound memory.
    """

    def __init__(self, window: int = 15, max_tracks: int = 1000) -> None:
        super().__init__(window, max_tracks)

    def update(self, track_id: int | None, scores: dict[str, float]) -> dict[str, float]:
        """Record ``scores`` for ``track_id`` and return the mean over its window."""
        if track_id is None or self.window <= 1:
            return dict(scores)
        hist = self._record(track_id, dict(scores))
        labels = sorted({k for s in hist for k in s})
        if not labels:
            return {}
        # One row per label: numpy's mean along a row adds in the same order as over a 1-D array.
        means = np.array([[s.get(k, 0.0) for s in hist] for k in labels], np.float64).mean(axis=1)
        return {k: float(m) for k, m in zip(labels, means, strict=True)}
