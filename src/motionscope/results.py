"""Result dataclasses shared by every stage, detector and output.

Everything the pipeline reports is one of these plain dataclasses. They convert to and from the JSON
objects written to ``detections.jsonl`` (one :class:`FrameResult` per line); the file format is described
by ``schema/frame_result.schema.json`` shipped with the package.

Coordinates are always pixels of the *source* frame (before any ``--resize``/``--max-side``), with the
origin at the top-left corner and boxes as ``[x1, y1, x2, y2]`` (x2/y2 exclusive).
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .errors import InputError

Box = tuple[float, float, float, float]


def _finite(value: float, name: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    return value


@dataclass
class Detection:
    """One moving object in one frame.

    Attributes
    ----------
    box : tuple of float
        ``(x1, y1, x2, y2)`` in source-frame pixels.
    score : float
        Confidence in [0, 1] that this is a real moving object.
    label : str
        ``person``, ``vehicle``, ``animal``, ``other`` or ``unknown`` (not recognised yet).
    label_scores : dict
        Score per candidate label.
    motion : tuple of float
        ``(dx, dy)``: the object's own motion in px/frame after removing the camera motion.
    points : int
        Number of supporting points (keypoints or pixels, per the detector).
    track_id : int or None
        Identity kept across frames by a tracker, if the detector has one.
    why : str
        Short human-readable reason for the label.
    """

    box: Box
    score: float = 1.0
    label: str = "unknown"
    label_scores: dict[str, float] = field(default_factory=dict)
    motion: tuple[float, float] = (0.0, 0.0)
    points: int = 0
    track_id: int | None = None
    why: str = ""

    def __post_init__(self) -> None:
        # Plain Python numbers, whatever the detector computed with, so that printing a result shows
        # 71.25 and not np.float64(71.25).
        self.box = tuple(float(v) for v in self.box)  # type: ignore[assignment]
        self.score = float(self.score)
        self.motion = tuple(float(v) for v in self.motion)  # type: ignore[assignment]
        self.points = int(self.points)
        self.track_id = None if self.track_id is None else int(self.track_id)
        self.label_scores = {str(k): float(v) for k, v in self.label_scores.items()}

    @property
    def width(self) -> float:
        return self.box[2] - self.box[0]

    @property
    def height(self) -> float:
        return self.box[3] - self.box[1]

    @property
    def area(self) -> float:
        return max(0.0, self.width) * max(0.0, self.height)

    @property
    def centre(self) -> tuple[float, float]:
        return ((self.box[0] + self.box[2]) / 2, (self.box[1] + self.box[3]) / 2)

    def scaled(self, sx: float, sy: float) -> Detection:
        """Return a copy with box and motion scaled by ``(sx, sy)``."""
        x1, y1, x2, y2 = self.box
        return Detection(
            box=(x1 * sx, y1 * sy, x2 * sx, y2 * sy),
            score=self.score,
            label=self.label,
            label_scores=dict(self.label_scores),
            motion=(self.motion[0] * sx, self.motion[1] * sy),
            points=self.points,
            track_id=self.track_id,
            why=self.why,
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "box": [round(float(v), 2) for v in self.box],
            "score": round(float(self.score), 4),
            "label": self.label,
            "label_scores": {k: round(float(v), 4) for k, v in self.label_scores.items()},
            "motion": [round(float(v), 3) for v in self.motion],
            "points": int(self.points),
            "track_id": None if self.track_id is None else int(self.track_id),
            "why": self.why,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Detection:
        try:
            box = tuple(_finite(v, "box") for v in d["box"])
            if len(box) != 4:
                raise InputError(f"box must have 4 numbers, got {len(box)}")
            motion = tuple(_finite(v, "motion") for v in d.get("motion", (0.0, 0.0)))
            if len(motion) != 2:
                raise InputError("motion must have 2 numbers")
            track = d.get("track_id")
            return cls(
                box=box,  # type: ignore[arg-type]
                score=_finite(d.get("score", 1.0), "score"),
                label=str(d.get("label", "unknown")),
                label_scores={
                    str(k): _finite(v, "label_scores") for k, v in dict(d.get("label_scores") or {}).items()
                },
                motion=motion,  # type: ignore[arg-type]
                points=int(d.get("points", 0)),
                track_id=None if track is None else int(track),
                why=str(d.get("why", "")),
            )
        except InputError:
            raise
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise InputError(f"malformed detection: {exc!s}") from None


def identity_transform() -> list[list[float]]:
    return np.eye(3).tolist()


@dataclass
class CameraMotion:
    """Estimated camera (background) motion between the reference frame and this frame.

    Attributes
    ----------
    shift : float
        Dominant displacement length in source pixels (the thesis's "camera shift").
    angle : float
        Direction of that displacement in degrees, ``atan2(dy, dx)`` in image coordinates (y down).
    direction : str
        Human word for the direction the image content moves: left, right, up, down, up-left, ..., none.
    transform : list of list of float
        Full 3x3 transform mapping reference-frame pixels to current-frame pixels (source coordinates).
    model : str
        Which model was fitted: ``translation``, ``similarity``, ``affine``, ``homography`` or ``none``.
    inliers : int
        Number of correspondences that agreed with the fit.
    reliable : bool
        False when the fit is doubtful (too few inliers, degenerate).
    diagnostics : dict
        Per-detector extra figures (the thesis profile records its Table 4-1 fields here).
    """

    shift: float = 0.0
    angle: float = 0.0
    direction: str = "none"
    transform: list[list[float]] = field(default_factory=identity_transform)
    model: str = "none"
    inliers: int = 0
    reliable: bool = False
    diagnostics: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        # Plain Python numbers, as for Detection.
        self.shift = float(self.shift)
        self.angle = float(self.angle)
        self.inliers = int(self.inliers)
        self.reliable = bool(self.reliable)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["shift"] = round(float(self.shift), 3)
        d["angle"] = round(float(self.angle), 3)
        d["transform"] = [[float(v) for v in row] for row in np.asarray(self.transform, dtype=float)]
        d["diagnostics"] = _jsonable(self.diagnostics)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CameraMotion:
        try:
            t = np.asarray(d.get("transform", identity_transform()), dtype=float)
            if t.shape != (3, 3) or not np.all(np.isfinite(t)):
                raise InputError("camera transform must be a finite 3x3 matrix")
            return cls(
                shift=_finite(d.get("shift", 0.0), "shift"),
                angle=_finite(d.get("angle", 0.0), "angle"),
                direction=str(d.get("direction", "none")),
                transform=t.tolist(),
                model=str(d.get("model", "none")),
                inliers=int(d.get("inliers", 0)),
                reliable=bool(d.get("reliable", False)),
                diagnostics=dict(d.get("diagnostics") or {}),
            )
        except InputError:
            raise
        except (TypeError, ValueError, OverflowError) as exc:
            raise InputError(f"malformed camera motion: {exc!s}") from None


@dataclass
class FrameResult:
    """Everything reported for one processed frame."""

    frame_index: int
    frame_name: str
    width: int
    height: int
    camera: CameraMotion = field(default_factory=CameraMotion)
    detections: list[Detection] = field(default_factory=list)
    scene: dict[str, Any] = field(default_factory=dict)
    timings_ms: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "frame_index": int(self.frame_index),
            "frame_name": self.frame_name,
            "width": int(self.width),
            "height": int(self.height),
            "camera": self.camera.to_dict(),
            "detections": [d.to_dict() for d in self.detections],
            "scene": _jsonable(self.scene),
            "timings_ms": {k: round(float(v), 3) for k, v in self.timings_ms.items()},
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), separators=(",", ":"), allow_nan=False)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FrameResult:
        if not isinstance(d, dict):
            raise InputError("a frame result must be a JSON object")
        try:
            return cls(
                frame_index=int(d["frame_index"]),
                frame_name=str(d["frame_name"]),
                width=int(d["width"]),
                height=int(d["height"]),
                camera=CameraMotion.from_dict(dict(d.get("camera") or {})),
                detections=[Detection.from_dict(x) for x in d.get("detections") or []],
                scene=dict(d.get("scene") or {}),
                timings_ms={str(k): _finite(v, "timing") for k, v in dict(d.get("timings_ms") or {}).items()},
            )
        except InputError:
            raise
        except (KeyError, TypeError, ValueError, OverflowError) as exc:
            raise InputError(f"malformed frame result: missing or bad field {exc!s}") from None

    @classmethod
    def from_json(cls, line: str) -> FrameResult:
        try:
            d = json.loads(line)
        except (ValueError, RecursionError) as exc:  # JSONDecodeError, over-long integers, deep nesting
            raise InputError(f"not valid JSON: {exc!s}") from None
        return cls.from_dict(d)


def read_jsonl(path) -> list[FrameResult]:
    """Read a ``detections.jsonl`` file; raises :class:`InputError` naming the bad line."""
    out: list[FrameResult] = []
    try:
        with open(path, encoding="utf-8") as fh:
            for n, line in enumerate(fh, 1):
                if not line.strip():
                    continue
                try:
                    out.append(FrameResult.from_json(line))
                except InputError as exc:
                    raise InputError(f"{path}:{n}: {exc}") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text file") from None
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    return out


def _jsonable(obj: Any) -> Any:
    """Convert NumPy scalars/arrays (and nested containers of them) into plain JSON types."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float):
        return round(obj, 4) if math.isfinite(obj) else None
    return obj
