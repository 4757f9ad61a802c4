"""Result dataclasses shared by every stage, detector and output.

Everything the engine reports is one of these plain dataclasses: a :class:`FrameResult` per frame, holding
its :class:`CameraMotion`, its :class:`Detection` list and its :class:`Scene`. This module is the one place
where they are written to and read from JSON: one :class:`FrameResult` per line of ``detections.jsonl``
(the format is described by ``schema/frame_result.schema.json`` shipped with the package) and one
:class:`Scene` record per line of ``scene.jsonl``.

Arrays (the frame's motion mask, each detection's mask, the scene's class map) travel on the same objects
for sinks and API users but are never serialised into JSON; they are written as PNG files by sinks.

Coordinates are always pixels of the *source* frame (before any ``--resize``/``--max-side``), with the
origin at the top-left corner and boxes as ``[x1, y1, x2, y2]`` (x2/y2 exclusive).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import InitVar, asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError, warn

Box = tuple[float, float, float, float]


def _finite(value: float, name: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{name} must be a finite number, got {value!r}")
    return value


def _listed(value: Any, name: str) -> list:
    """``value`` if it is a list (a record's ``detections``), else an :class:`InputError`."""
    if not isinstance(value, list):
        raise InputError(f"{name} must be a list, got {type(value).__name__}")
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
        ``(dx, dy)``: the object's own motion in px/frame after removing the camera motion (of an
        object the learned cue found: its box's motion against the ring around it, which reads lower
        than a motion box's; ``(0, 0)`` where it was not measured).
    points : int
        Number of supporting points (keypoints or pixels, per the detector).
    track_id : int or None
        Identity kept across frames by a tracker, if the detector has one.
    why : str
        Short human-readable reason for the label.
    mask : ndarray or None
        ``(h, w)`` uint8 mask of the pixels inside the box (255 = moving): rows ``y1:y2`` and columns
        ``x1:x2`` of the box rounded to whole pixels and clipped to the frame, taken from the frame's
        :attr:`FrameResult.mask` (a read-only view of it, so overlapping objects share pixels). ``None``
        when the detector makes no mask. Not serialised to JSON; see :meth:`full_mask`.
    """

    box: Box
    score: float = 1.0
    label: str = "unknown"
    label_scores: dict[str, float] = field(default_factory=dict)
    motion: tuple[float, float] = (0.0, 0.0)
    points: int = 0
    track_id: int | None = None
    why: str = ""
    mask: np.ndarray | None = field(default=None, repr=False, compare=False)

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

    def pixel_box(self, width: int, height: int) -> tuple[int, int, int, int]:
        """The box rounded to whole pixels and clipped to a ``width`` x ``height`` frame."""
        x1, y1, x2, y2 = (int(round(v)) for v in self.box)
        return (
            min(max(0, x1), width),
            min(max(0, y1), height),
            min(max(0, x2), width),
            min(max(0, y2), height),
        )

    def full_mask(self, width: int, height: int) -> np.ndarray | None:
        """This detection's mask as a bool ``(height, width)`` frame-size array (None without a mask)."""
        if self.mask is None:
            return None
        x1, y1, x2, y2 = self.pixel_box(width, height)
        out = np.zeros((height, width), bool)
        out[y1:y2, x1:x2] = self.mask[: y2 - y1, : x2 - x1] > 0
        return out

    def scaled(self, sx: float, sy: float) -> Detection:
        """Return a copy with box and motion scaled by ``(sx, sy)`` (without the mask: it is per size)."""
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


def fill_boxes(mask: np.ndarray, detections, value: int = 255) -> np.ndarray:
    """Set every detection's box (whole pixels, clipped to the mask) to ``value`` in ``mask``, in place."""
    h, w = mask.shape[:2]
    for d in detections:
        x1, y1, x2, y2 = d.pixel_box(w, h)
        mask[y1:y2, x1:x2] = value
    return mask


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


#: Keys of a scene record that :class:`Scene` holds as typed fields, in the order they are written.
SCENE_FIELDS = ("setting", "setting_confidence", "parts")


@dataclass(eq=False)
class Scene(Mapping):
    """Where a frame was taken: indoor/outdoor and the share of each scene part (thesis 3.8-3.9.1).

    Also a read-only mapping of its JSON form (``scene["setting"]``, ``scene.get("parts")``,
    ``dict(scene)``), as the scene was a plain dict before 0.2; it compares equal to that dict.

    Attributes
    ----------
    setting : str or None
        ``indoor`` or ``outdoor``; ``None`` when recognition did not run on this frame.
    setting_confidence : float or None
        Confidence in [0.5, 1] for ``setting``.
    parts : dict or None
        Area share (0-1) of each scene part present (``road``, ``sky``, ...).
    extra : dict
        Any other JSON fields (written before the typed ones, as a detector reported them).
    map : ndarray or None
        ``(H, W)`` uint8 scene-part class ids at the frame's size; not serialised (a sink writes it).
    """

    setting: str | None = None
    setting_confidence: float | None = None
    parts: dict[str, float] | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    # An array, or a function computing it on first access (the engine's maps are upsampled only if
    # a sink or user reads them); see the ``map`` property below the class.
    map: InitVar[np.ndarray | Callable[[], np.ndarray | None] | None] = None

    def __post_init__(self, map: np.ndarray | Callable[[], np.ndarray | None] | None) -> None:
        self._map = map

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``detections.jsonl``'s ``scene`` field (only the fields that are set)."""
        d = {k: v for k, v in self.extra.items() if k not in SCENE_FIELDS}
        if self.setting is not None:
            d["setting"] = self.setting
        if self.setting_confidence is not None:
            d["setting_confidence"] = self.setting_confidence
        if self.parts is not None:
            d["parts"] = dict(self.parts)
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any] | None) -> Scene:
        """Read the JSON form back. Values are kept as written (readers of old files must not fail on
        a field that later versions type more strictly); unknown fields go to ``extra``."""
        if isinstance(d, Scene):
            return d
        if d is not None and not isinstance(d, Mapping):
            raise InputError(f"a scene must be a mapping (a JSON object), got {type(d).__name__}")
        d = dict(d or {})
        parts = d.get("parts")
        if parts is not None and not isinstance(parts, Mapping):
            # (read as it was, it failed later: to_json raised TypeError, report an internal error)
            raise InputError(
                f"a scene's parts must be a mapping of part to share, got {type(parts).__name__}"
            )
        return cls(
            setting=d.get("setting"),
            setting_confidence=d.get("setting_confidence"),
            parts=dict(parts) if parts is not None else None,
            extra={k: v for k, v in d.items() if k not in SCENE_FIELDS},
        )

    def to_record(self, name: str) -> str:
        """One line of ``scene.jsonl`` (``motionscope scene``): name, setting, confidence, part shares."""
        record = {
            "name": name,
            "setting": self.setting,
            "setting_confidence": round(float(self.setting_confidence or 0.0), 3),
            "parts": {k: round(float(v), 4) for k, v in (self.parts or {}).items()},
        }
        return json.dumps(record)

    # Mapping interface over the JSON form, for code written against the pre-0.2 dict.
    def __getitem__(self, key: str) -> Any:
        return self.to_dict()[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self.to_dict())

    def __len__(self) -> int:
        return len(self.to_dict())

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Mapping):
            return self.to_dict() == dict(other)
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]


def _scene_map(self: Scene) -> np.ndarray | None:
    if callable(self._map):
        self._map = self._map()
    return self._map


def _set_scene_map(self: Scene, value: np.ndarray | Callable[[], np.ndarray | None] | None) -> None:
    self._map = value


# Set after the dataclass is made, so that the property is not taken for the field's default.
Scene.map = property(_scene_map, _set_scene_map, doc="Scene-part class ids at frame size, or None.")  # type: ignore[assignment,method-assign]


@dataclass
class FrameResult:
    """Everything reported for one processed frame.

    ``mask`` (the frame's motion mask at source size, uint8, 255 = moving, or ``None``) and ``figures``
    (figure-panel data, filled when figures were asked for) are for sinks and API users and are not
    serialised. The frame mask can hold moving pixels outside every box, so it is kept whole here
    rather than composed from the detections' masks.

    Attributes
    ----------
    frame_index : int
        The frame's position in its source (a video's frame number; a folder's image number, from 0).
    frame_name : str
        The frame's name: an image's file stem, a video frame's zero-padded number.
    width, height : int
        The frame's size in pixels; boxes are in its pixels.
    camera : CameraMotion
        How the camera moved from the reference frame to this one.
    detections : list of Detection
        The moving objects found, each with its box, label, track and why.
    scene : Scene
        Setting (indoor/outdoor) and scene-part shares.
    timings_ms : dict of str to float
        Time of each stage, ms (``total`` is the pipeline's, decoding excluded).
    mask : ndarray or None
        ``(height, width)`` uint8 motion mask (not serialised).
    figures : dict
        Figure-panel data, when asked for (not serialised).
    """

    frame_index: int
    frame_name: str
    width: int
    height: int
    camera: CameraMotion = field(default_factory=CameraMotion)
    detections: list[Detection] = field(default_factory=list)
    scene: Scene = field(default_factory=Scene)
    timings_ms: dict[str, float] = field(default_factory=dict)
    mask: np.ndarray | None = field(default=None, repr=False, compare=False)
    figures: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.scene, Scene):
            self.scene = Scene.from_dict(self.scene)

    def to_dict(self) -> dict[str, Any]:
        return {
            "frame_index": int(self.frame_index),
            "frame_name": self.frame_name,
            "width": int(self.width),
            "height": int(self.height),
            "camera": self.camera.to_dict(),
            "detections": [d.to_dict() for d in self.detections],
            "scene": _jsonable(
                self.scene.to_dict() if isinstance(self.scene, Scene) else dict(self.scene or {})
            ),
            "timings_ms": {k: round(float(v), 3) for k, v in self.timings_ms.items()},
        }

    def to_json(self) -> str:
        """The result as one line of JSON (what ``detections.jsonl`` holds)."""
        try:
            return json.dumps(self.to_dict(), separators=(",", ":"), allow_nan=False)
        except ValueError:  # (JSON has no NaN or infinity: a result built by hand can hold them)
            raise InputError(
                f"frame {self.frame_name}: a box, score or other number is NaN or infinite, which JSON "
                "cannot hold"
            ) from None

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
                detections=[Detection.from_dict(x) for x in _listed(d["detections"], "detections")],
                scene=Scene.from_dict(d.get("scene") or {}),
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


def is_torn_line(line: str) -> bool:
    """Whether ``line`` is a JSON record cut off while it was written (not malformed in another way).

    True for an object that starts like one but where the text ends before the JSON does: no newline
    at the end, and the parser fails at the very end of the text (or inside a string left open).
    """
    if line.endswith("\n") or not line.startswith('{"'):
        return False
    try:
        json.loads(line)
    except json.JSONDecodeError as exc:
        # A cut inside a literal or number ("tru", "1.") fails a few characters before the end.
        return exc.msg.startswith("Unterminated string") or exc.pos >= len(line) - 5
    except (ValueError, RecursionError):
        return False
    return False


def as_result_list(results: Iterable[FrameResult] | FrameResult, what: str = "results") -> list[FrameResult]:
    """``results`` as a list of :class:`FrameResult` (one result alone as a list of one); an
    :class:`InputError` naming ``what`` for anything else."""
    if isinstance(results, FrameResult):
        return [results]
    if isinstance(results, (str, bytes)) or not isinstance(results, Iterable):
        raise InputError(f"{what}: expected FrameResult objects, got {type(results).__name__}")
    out = list(results)
    wrong = next((r for r in out if not isinstance(r, FrameResult)), None)
    if wrong is not None:
        raise InputError(f"{what}: expected FrameResult objects, got {type(wrong).__name__} among them")
    return out


def results_by_frame(results: Iterable[FrameResult], where: str | Path) -> dict[int, FrameResult]:
    """``results`` by ``frame_index``; :class:`InputError` naming ``where`` when a frame appears twice
    (two files concatenated, two runs appended into one)."""
    out: dict[int, FrameResult] = {}
    for r in results:
        if r.frame_index in out:
            raise InputError(f"{where}: frame_index {r.frame_index} appears twice")
        out[r.frame_index] = r
    return out


def read_jsonl(path, on_torn_line: Callable[[str], None] | None = warn) -> list[FrameResult]:
    """Read a ``detections.jsonl`` file; raises :class:`InputError` naming the bad line.

    A last line without its newline that is not valid JSON is a record cut off by a crash, a kill or
    a full disk while it was written: it is left out and reported through ``on_torn_line`` (default:
    one warning line on stderr; ``None`` makes it an error like any other bad line). Every complete
    record before it is returned.

    Parameters
    ----------
    path : str or Path
        The ``detections.jsonl`` file.
    on_torn_line : callable or None
        Called with a message for a torn last line; None makes it an error.

    Returns
    -------
    list of FrameResult
        One per line, in file order (masks are not stored, so ``mask`` is None).

    Raises
    ------
    InputError
        When the file cannot be read or a line is not a result (the message names the line).
    """
    out: list[FrameResult] = []

    def parse(n: int, raw: bytes, last: bool) -> bool:
        try:
            line = raw.decode("utf-8")
        except UnicodeDecodeError:
            if last and not raw.endswith(b"\n") and on_torn_line is not None:
                on_torn_line(f"{path}:{n}: incomplete last line left out (the run writing it was cut off)")
                return False
            raise InputError(f"{path}: not a UTF-8 text file") from None
        if not line.strip():
            return True
        try:
            out.append(FrameResult.from_json(line))
        except InputError as exc:
            if last and on_torn_line is not None and is_torn_line(line):
                on_torn_line(f"{path}:{n}: incomplete last line left out (the run writing it was cut off)")
                return False
            raise InputError(f"{path}:{n}: {exc}") from None
        return True

    try:
        with open(path, "rb") as fh:
            previous: bytes | None = None
            n = 0
            for raw in fh:  # one line of look-ahead: only the last line may be torn
                if previous is not None:
                    parse(n, previous, last=False)
                previous, n = raw, n + 1
            if previous is not None:
                parse(n, previous, last=True)
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    return out


def read_scene_records(path, on_torn_line: Callable[[str], None] | None = warn) -> dict[str, Scene]:
    """Read a ``scene.jsonl`` file (``motionscope scene``): image name -> :class:`Scene` (no map).

    Each line needs ``name`` and ``setting``; a torn last line is treated as in :func:`read_jsonl`.
    Raises :class:`InputError` naming the bad line.
    """
    out: dict[str, Scene] = {}
    try:
        lines = Path(path).read_bytes().split(b"\n")
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    for n, raw in enumerate(lines, 1):
        last = n == len(lines)  # the text after the final newline (empty for a whole file)
        try:
            line = raw.decode("utf-8")
            if not line.strip():
                continue
            record = json.loads(line)
            name, setting = str(record["name"]), str(record["setting"])
        except (ValueError, RecursionError, KeyError, TypeError):  # ValueError covers JSONDecodeError
            text = raw.decode("utf-8", "replace")
            if last and on_torn_line is not None and text.startswith('{"') and is_torn_line(text):
                on_torn_line(f"{path}:{n}: incomplete last line left out (the run writing it was cut off)")
                break
            raise InputError(f"{path}:{n}: not a scene record") from None
        out[name] = Scene.from_dict({**record, "setting": setting})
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
