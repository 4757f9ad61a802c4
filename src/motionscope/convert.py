"""Conversions between motionscope results and other libraries' types (supervision, pandas).

Both libraries are optional: install them with ``pip install "motionscope[interop]"``. Each converter
imports its library only when called and raises an :class:`ImportError` that says what to install when
it is missing, so ``import motionscope.convert`` itself never fails.

Class ids
---------
Labels map to integer class ids through the fixed list :data:`CLASS_NAMES`
(``person=0, vehicle=1, animal=2, other=3, unknown=4``); a label outside that list gets class id ``-1``
and keeps its text in ``data["label"]``.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Iterable, Sequence
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import InputError
from .results import CameraMotion, Detection, FrameResult, as_result_list

if TYPE_CHECKING:  # imported for annotations only: both are optional dependencies
    import pandas
    import supervision

#: Label of each class id (index = class id) used by :func:`to_supervision` and the exporters.
CLASS_NAMES: tuple[str, ...] = ("person", "vehicle", "animal", "other", "unknown")

#: ``tracker_id`` written for detections that have no track (supervision needs an integer per row).
NO_TRACK = -1

#: Columns of :func:`to_dataframe`, in order: frame fields first, then detection fields.
FRAME_COLUMNS: tuple[str, ...] = (
    "frame_index",
    "frame_name",
    "width",
    "height",
    "camera_shift",
    "camera_angle",
    "camera_direction",
    "camera_model",
    "camera_inliers",
    "camera_reliable",
    "camera_transform",
    "camera_diagnostics",
    "scene",
    "timings_ms",
)
DETECTION_COLUMNS: tuple[str, ...] = (
    "det_index",
    "x1",
    "y1",
    "x2",
    "y2",
    "score",
    "label",
    "label_scores",
    "motion_dx",
    "motion_dy",
    "points",
    "track_id",
    "why",
)


def _require(module: str, extra: str = "interop") -> ModuleType:
    """Import an optional dependency or raise an ImportError saying how to install it."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise ImportError(
            f"this conversion needs the optional package {module!r}: "
            f'pip install {module} (or pip install "motionscope[{extra}]")'
        ) from exc


def class_id_of(label: str, class_names: Sequence[str] = CLASS_NAMES) -> int:
    """Class id of ``label`` in ``class_names``, or ``-1`` when it is not listed."""
    try:
        return list(class_names).index(label)
    except ValueError:
        return -1


# --------------------------------------------------------------------------------------- supervision


def to_supervision(
    frame_result: FrameResult | Sequence[Detection], class_names: Sequence[str] = CLASS_NAMES
) -> supervision.Detections:
    """Convert one frame's detections into a ``supervision.Detections``.

    Parameters
    ----------
    frame_result : FrameResult or sequence of Detection
        The frame (its detections are converted) or the detections themselves.
    class_names : sequence of str
        Label of each class id; ``class_id`` is the label's index here, ``-1`` when not listed.

    Returns
    -------
    supervision.Detections
        ``xyxy`` (float64, source pixels), ``confidence`` (the score), ``class_id``, ``tracker_id``
        (``-1`` for detections without a track, or ``None`` when no detection has one) and
        ``data`` with per-row ``label``, ``why``, ``motion`` (``(n, 2)``), ``points`` and
        ``label_scores`` (object array of dicts). For a :class:`FrameResult`, ``metadata`` holds its
        ``frame_index``, ``frame_name``, ``width`` and ``height``, and ``mask`` is the detections'
        ``(n, height, width)`` boolean masks when every detection has one (results straight from
        the engine; results read back from JSON have none).

    Raises
    ------
    ImportError
        When supervision is not installed.
    """
    sv = _require("supervision")
    if isinstance(frame_result, FrameResult):
        detections = list(frame_result.detections)
        metadata: dict[str, Any] = {
            "frame_index": frame_result.frame_index,
            "frame_name": frame_result.frame_name,
            "width": frame_result.width,
            "height": frame_result.height,
        }
    else:
        detections = list(frame_result)
        metadata = {}
        if any(isinstance(d, FrameResult) for d in detections):
            raise InputError(
                "to_supervision converts one frame: give it a FrameResult "
                "([to_supervision(r) for r in results] for several)"
            )
        if any(not isinstance(d, Detection) for d in detections):
            raise InputError("to_supervision takes a FrameResult or a sequence of Detection")
    n = len(detections)
    # float64 everywhere: supervision keeps the dtype it is given, so the round trip stays exact.
    xyxy = np.array([d.box for d in detections], dtype=np.float64).reshape(n, 4)
    confidence = np.array([d.score for d in detections], dtype=np.float64)
    class_id = np.array([class_id_of(d.label, class_names) for d in detections], dtype=np.int64)
    tracked = any(d.track_id is not None for d in detections)
    tracker_id = (
        np.array([NO_TRACK if d.track_id is None else d.track_id for d in detections], dtype=np.int64)
        if tracked
        else None
    )
    label_scores = np.empty(n, dtype=object)
    for i, d in enumerate(detections):
        label_scores[i] = dict(d.label_scores)
    data = {
        "label": np.array([d.label for d in detections], dtype=object),
        "why": np.array([d.why for d in detections], dtype=object),
        "motion": np.array([d.motion for d in detections], dtype=np.float64).reshape(n, 2),
        "points": np.array([d.points for d in detections], dtype=np.int64),
        "label_scores": label_scores,
    }
    mask = None
    if metadata and n and all(d.mask is not None for d in detections):
        w, h = metadata["width"], metadata["height"]
        mask = np.stack([d.full_mask(w, h) for d in detections])
    return sv.Detections(
        xyxy=xyxy,
        mask=mask,
        confidence=confidence,
        class_id=class_id,
        tracker_id=tracker_id,
        data=data,
        metadata=metadata,
    )


def _row_value(data: dict[str, Any], key: str, i: int, default: Any) -> Any:
    values = data.get(key)
    if values is None or len(values) <= i:
        return default
    return values[i]


def from_supervision(
    detections: supervision.Detections, class_names: Sequence[str] = CLASS_NAMES
) -> list[Detection]:
    """Convert a ``supervision.Detections`` back into :class:`Detection` objects.

    Works on the output of :func:`to_supervision` (lossless round trip) and on detections from any
    other supervision source (a model, a tracker): the label comes from ``data["label"]``, else
    ``data["class_name"]`` (what supervision's model connectors fill in), else ``class_names[class_id]``,
    else ``"unknown"``; a missing confidence is 1.0; a ``tracker_id`` of ``-1`` means no track; a
    ``mask`` becomes each detection's :attr:`~motionscope.results.Detection.mask`.

    Parameters
    ----------
    detections : supervision.Detections
    class_names : sequence of str
        Label of each class id, used when the rows carry no label text.

    Returns
    -------
    list of Detection
    """
    data = dict(detections.data or {})
    out: list[Detection] = []
    for i in range(len(detections)):
        class_id = None if detections.class_id is None else int(detections.class_id[i])
        label = _row_value(data, "label", i, None)
        if label is None:
            label = _row_value(data, "class_name", i, None)
        if label is None:
            known = class_id is not None and 0 <= class_id < len(class_names)
            label = class_names[class_id] if known else "unknown"
        track = None if detections.tracker_id is None else int(detections.tracker_id[i])
        motion = _row_value(data, "motion", i, (0.0, 0.0))
        det = Detection(
            box=tuple(float(v) for v in detections.xyxy[i]),  # type: ignore[arg-type]
            score=1.0 if detections.confidence is None else float(detections.confidence[i]),
            label=str(label),
            label_scores={
                str(k): float(v) for k, v in dict(_row_value(data, "label_scores", i, {}) or {}).items()
            },
            motion=(float(motion[0]), float(motion[1])),
            points=int(_row_value(data, "points", i, 0)),
            track_id=None if track is None or track == NO_TRACK else track,
            why=str(_row_value(data, "why", i, "")),
        )
        if detections.mask is not None:  # back to the box's part of the mask, 255 = moving
            height, width = detections.mask.shape[1:3]
            x1, y1, x2, y2 = det.pixel_box(width, height)
            det.mask = np.where(detections.mask[i, y1:y2, x1:x2], 255, 0).astype(np.uint8)
        out.append(det)
    return out


# ------------------------------------------------------------------------------------------- pandas


def _frame_record(result: FrameResult) -> dict[str, Any]:
    cam = result.camera
    return {
        "frame_index": result.frame_index,
        "frame_name": result.frame_name,
        "width": result.width,
        "height": result.height,
        "camera_shift": cam.shift,
        "camera_angle": cam.angle,
        "camera_direction": cam.direction,
        "camera_model": cam.model,
        "camera_inliers": cam.inliers,
        "camera_reliable": cam.reliable,
        "camera_transform": [list(map(float, row)) for row in cam.transform],
        "camera_diagnostics": dict(cam.diagnostics),
        "scene": dict(result.scene),
        "timings_ms": dict(result.timings_ms),
    }


def _detection_record(index: int, d: Detection) -> dict[str, Any]:
    return {
        "det_index": index,
        "x1": d.box[0],
        "y1": d.box[1],
        "x2": d.box[2],
        "y2": d.box[3],
        "score": d.score,
        "label": d.label,
        "label_scores": dict(d.label_scores),
        "motion_dx": d.motion[0],
        "motion_dy": d.motion[1],
        "points": d.points,
        "track_id": d.track_id,
        "why": d.why,
    }


_EMPTY_DETECTION: dict[str, Any] = dict.fromkeys(DETECTION_COLUMNS)


def records(results: Iterable[FrameResult]) -> list[dict[str, Any]]:
    """Flatten results into one plain dict per detection (the rows of :func:`to_dataframe`).

    A frame without detections becomes one row whose detection fields are all ``None``, so that
    every frame (and its camera motion) survives the flattening.
    """
    rows: list[dict[str, Any]] = []
    for result in as_result_list(results, "to_dataframe"):
        frame = _frame_record(result)
        if not result.detections:
            rows.append({**frame, **_EMPTY_DETECTION})
        for i, d in enumerate(result.detections):
            rows.append({**frame, **_detection_record(i, d)})
    return rows


def to_dataframe(results: Iterable[FrameResult]) -> pandas.DataFrame:
    """One row per detection, each with its frame's fields; the inverse of :func:`from_dataframe`.

    Parameters
    ----------
    results : iterable of FrameResult

    Returns
    -------
    pandas.DataFrame
        Columns :data:`FRAME_COLUMNS` then :data:`DETECTION_COLUMNS`. ``det_index`` is the detection's
        position in its frame; a frame with no detections has one row with ``det_index`` (and every
        other detection column) missing. ``track_id``, ``det_index`` and ``points`` are nullable
        ``Int64``. Dict- and matrix-valued fields (``label_scores``, ``camera_transform``,
        ``camera_diagnostics``, ``scene``, ``timings_ms``) are kept as Python objects.

    Raises
    ------
    ImportError
        When pandas is not installed.
    """
    pd = _require("pandas")
    df = pd.DataFrame(records(results), columns=[*FRAME_COLUMNS, *DETECTION_COLUMNS])
    for col in ("det_index", "points", "track_id"):
        df[col] = df[col].astype("Int64")
    return df


def _missing(value: Any) -> bool:
    """True for ``None``, NaN and ``pandas.NA`` (what a table holds where a value is absent)."""
    if value is None:
        return True
    if isinstance(value, (float, np.floating)):
        return math.isnan(value)
    # pandas.NA without importing pandas here: its type is pandas._libs.missing.NAType
    return type(value).__name__ == "NAType"


def _plain(value: Any) -> Any:
    """NumPy / pandas scalars -> plain Python values (dataclass equality and JSON need them)."""
    return value.item() if isinstance(value, np.generic) else value


def _plain_dict(value: Any) -> dict[str, Any]:
    if _missing(value):
        return {}
    return {str(k): _plain(v) for k, v in dict(value).items()}


def from_dataframe(df: pandas.DataFrame) -> list[FrameResult]:
    """Rebuild :class:`FrameResult` objects from a :func:`to_dataframe` table.

    Rows are grouped by ``frame_index`` in order of first appearance; the frame fields are taken from
    the group's first row; rows with a missing ``det_index`` carry no detection.

    Parameters
    ----------
    df : pandas.DataFrame
        A table with the :func:`to_dataframe` columns.

    Returns
    -------
    list of FrameResult
    """
    missing = [c for c in (*FRAME_COLUMNS, *DETECTION_COLUMNS) if c not in df.columns]
    if missing:
        raise InputError(f"not a motionscope results table: missing columns {', '.join(missing)}")
    try:
        return _results_from_rows(df.to_dict("records"))
    except (TypeError, ValueError) as exc:
        raise InputError(
            f"not a motionscope results table as to_dataframe makes it ({exc}); its dict and matrix "
            "columns do not survive a CSV file (pickle or parquet keep them; 'motionscope export --to "
            "csv' writes a flat CSV)"
        ) from None


def _results_from_rows(rows: list[dict[str, Any]]) -> list[FrameResult]:
    """:func:`from_dataframe` on its table's rows."""
    frames: dict[int, FrameResult] = {}
    for row in rows:
        index = int(row["frame_index"])
        result = frames.get(index)
        if result is None:
            result = frames[index] = FrameResult(
                frame_index=index,
                frame_name=str(row["frame_name"]),
                width=int(row["width"]),
                height=int(row["height"]),
                camera=CameraMotion(
                    shift=float(row["camera_shift"]),
                    angle=float(row["camera_angle"]),
                    direction=str(row["camera_direction"]),
                    transform=[[float(v) for v in r] for r in row["camera_transform"]],
                    model=str(row["camera_model"]),
                    inliers=int(row["camera_inliers"]),
                    reliable=bool(row["camera_reliable"]),
                    diagnostics=_plain_dict(row["camera_diagnostics"]),
                ),
                scene=_plain_dict(row["scene"]),
                timings_ms={k: float(v) for k, v in _plain_dict(row["timings_ms"]).items()},
            )
        if _missing(row["det_index"]):
            continue
        track = row["track_id"]
        result.detections.append(
            Detection(
                box=(float(row["x1"]), float(row["y1"]), float(row["x2"]), float(row["y2"])),
                score=float(row["score"]),
                label=str(row["label"]),
                label_scores={k: float(v) for k, v in _plain_dict(row["label_scores"]).items()},
                motion=(float(row["motion_dx"]), float(row["motion_dy"])),
                points=int(row["points"]),
                track_id=None if _missing(track) else int(track),
                why="" if _missing(row["why"]) else str(row["why"]),
            )
        )
    return list(frames.values())
