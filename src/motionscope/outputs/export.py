"""Export results to other tools' formats: MOTChallenge text, COCO detection JSON and flat CSV.

All three read :class:`~motionscope.results.FrameResult` objects (as read from ``detections.jsonl``) and
keep boxes in source-frame pixels, exactly as motionscope reports them (0-based, top-left origin).

MOTChallenge (``mot``)
    One line per detection, ``frame,id,x,y,w,h,conf,-1,-1,-1`` (the MOT15 2-D ``gt.txt`` / ``det.txt``
    layout): ``frame`` is ``frame_index + 1`` and ``x, y`` the top-left corner plus 1, because MOT
    frames and pixel coordinates are 1-based (readers such as ``motmetrics.io.loadtxt`` subtract 1
    again); ``w, h`` are the box size and ``conf`` the score. ``id`` is the detection's track id. Detections without a track
    id each get a fresh, unique id above the largest track id in the file (so they are never merged
    into one trajectory); a track id that appears twice in one frame keeps it for the first detection
    and the others get fresh ids too, because MOT tools index rows by ``(frame, id)``.
COCO (``coco``)
    A detection dataset: ``images`` (``id = frame_index + 1``, ``file_name``, ``width``, ``height``,
    ``frame_index``), ``annotations`` (``id`` from 1, ``image_id``, ``category_id``,
    ``bbox = [x, y, w, h]``, ``area``, ``score``, ``iscrowd = 0``, ``track_id`` or ``null``, ``label``) and
    ``categories`` (``id = class id + 1`` over :data:`~motionscope.convert.CLASS_NAMES`, then any other
    label found, in sorted order). ``annotations`` is also a valid COCO *results* list for
    ``COCO.loadRes``. ``file_name`` is the image file of the frame when the caller knows it (``motionscope
    export`` looks in the input folder named in ``summary.json``), else ``<frame_name>.jpg``: for a video,
    the name the frame gets when extracted with ``ffmpeg -i clip.mp4 -start_number 0 %05d.jpg``.
CSV (``csv``)
    A header line then one row per detection (frames without detections have no row), columns
    :data:`CSV_COLUMNS`: ``frame_index`` (0-based), ``frame_name``, ``width``, ``height``, ``track_id``
    (empty when none), ``x1, y1, x2, y2`` (box corners, x2/y2 exclusive), ``w, h``, ``score``,
    ``label``, ``motion_dx, motion_dy`` (own motion, px/frame), ``points``, ``why``,
    ``camera_shift``, ``camera_direction`` and ``label_scores`` (a JSON object).
"""

from __future__ import annotations

import csv
import io
import json
import sys
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from ..convert import CLASS_NAMES
from ..errors import OptionError, OutputError
from ..results import Detection, FrameResult, as_result_list
from .writers import write_text_file

#: Export formats and the file name each is written to inside the results folder by default.
EXPORT_FORMATS: dict[str, str] = {"mot": "mot.txt", "coco": "coco.json", "csv": "detections.csv"}

#: Columns of the CSV export, in order.
CSV_COLUMNS: tuple[str, ...] = (
    "frame_index",
    "frame_name",
    "width",
    "height",
    "track_id",
    "x1",
    "y1",
    "x2",
    "y2",
    "w",
    "h",
    "score",
    "label",
    "motion_dx",
    "motion_dy",
    "points",
    "why",
    "camera_shift",
    "camera_direction",
    "label_scores",
)


def _xywh(d: Detection) -> tuple[float, float, float, float]:
    x1, y1, x2, y2 = (float(v) for v in d.box)
    return x1, y1, x2 - x1, y2 - y1


def _num(value: float, digits: int) -> str:
    """Fixed-point text without trailing zeros (``12.5``, ``3``), never exponent notation."""
    text = f"{value:.{digits}f}".rstrip("0").rstrip(".")
    return "0" if text in ("", "-0") else text


# ---------------------------------------------------------------------------------------------- MOT


def mot_rows(results: Iterable[FrameResult]) -> list[tuple[int, int, float, float, float, float, float]]:
    """MOTChallenge rows ``(frame, id, x, y, w, h, conf)``, 1-based; see the module notes for ids.

    Parameters
    ----------
    results : iterable of FrameResult

    Returns
    -------
    list of tuple
        One row per detection, in file order; ``frame``, ``x`` and ``y`` are 1-based.
    """
    results = list(results)
    track_ids = [d.track_id for r in results for d in r.detections if d.track_id is not None]
    next_id = max(track_ids, default=0) + 1
    rows = []
    for r in results:
        used: set[int] = set()
        for d in r.detections:
            ident = d.track_id
            if ident is None or ident in used:
                ident, next_id = next_id, next_id + 1
            used.add(ident)
            x, y, w, h = _xywh(d)
            rows.append((r.frame_index + 1, ident, x + 1.0, y + 1.0, w, h, float(d.score)))
    return rows


def mot_text(results: Iterable[FrameResult]) -> str:
    """The MOT file text: ``frame,id,x,y,w,h,conf,-1,-1,-1`` per line."""
    lines = [
        f"{frame},{ident},{_num(x, 2)},{_num(y, 2)},{_num(w, 2)},{_num(h, 2)},{_num(conf, 4)},-1,-1,-1\n"
        for frame, ident, x, y, w, h, conf in mot_rows(results)
    ]
    return "".join(lines)


# --------------------------------------------------------------------------------------------- COCO


def coco_categories(results: Sequence[FrameResult]) -> list[dict[str, Any]]:
    """COCO categories: :data:`CLASS_NAMES` (id = class id + 1), then other labels found, sorted."""
    names = list(CLASS_NAMES)
    extra = sorted({d.label for r in results for d in r.detections} - set(names))
    return [{"id": i + 1, "name": n, "supercategory": "object"} for i, n in enumerate(names + extra)]


#: Extension given to ``file_name`` in COCO exports when the frame's image file is not known.
COCO_DEFAULT_SUFFIX = ".jpg"


def coco_document(
    results: Iterable[FrameResult], file_names: Mapping[str, str] | None = None
) -> dict[str, Any]:
    """A COCO detection dataset (``info``, ``images``, ``annotations``, ``categories``) for the results.

    Parameters
    ----------
    results : iterable of FrameResult
        The frames.
    file_names : mapping, optional
        Frame name -> image file name (with its extension); frames not in it get
        ``frame_name + ".jpg"``.

    Returns
    -------
    dict
        Loadable by ``pycocotools.coco.COCO``; its ``annotations`` also load with ``COCO.loadRes``.
    """
    from .. import __version__

    results = list(results)
    file_names = file_names or {}
    categories = coco_categories(results)
    category_of = {c["name"]: c["id"] for c in categories}
    images, annotations = [], []
    for r in results:
        image_id = r.frame_index + 1  # COCO ids are positive by convention; frame 0 -> image 1
        images.append(
            {
                "id": image_id,
                "file_name": file_names.get(r.frame_name, r.frame_name + COCO_DEFAULT_SUFFIX),
                "width": r.width,
                "height": r.height,
                "frame_index": r.frame_index,
            }
        )
        for d in r.detections:
            x, y, w, h = _xywh(d)
            annotations.append(
                {
                    "id": len(annotations) + 1,
                    "image_id": image_id,
                    "category_id": category_of[d.label],
                    "bbox": [round(x, 2), round(y, 2), round(w, 2), round(h, 2)],
                    "area": round(max(w, 0.0) * max(h, 0.0), 2),
                    "score": round(float(d.score), 4),
                    "iscrowd": 0,
                    "track_id": d.track_id,
                    "label": d.label,
                }
            )
    return {
        "info": {"description": "motionscope detections", "version": __version__},
        "images": images,
        "annotations": annotations,
        "categories": categories,
    }


def coco_text(results: Iterable[FrameResult], file_names: Mapping[str, str] | None = None) -> str:
    """:func:`coco_document` as JSON text."""
    return json.dumps(coco_document(results, file_names), allow_nan=False) + "\n"


# ---------------------------------------------------------------------------------------------- CSV


def csv_rows(results: Iterable[FrameResult]) -> list[dict[str, Any]]:
    """One dict per detection with the :data:`CSV_COLUMNS` keys (values not yet formatted as text)."""
    rows = []
    for r in results:
        for d in r.detections:
            x, y, w, h = _xywh(d)
            rows.append(
                {
                    "frame_index": r.frame_index,
                    "frame_name": r.frame_name,
                    "width": r.width,
                    "height": r.height,
                    "track_id": "" if d.track_id is None else d.track_id,
                    "x1": d.box[0],
                    "y1": d.box[1],
                    "x2": d.box[2],
                    "y2": d.box[3],
                    "w": round(w, 2),
                    "h": round(h, 2),
                    "score": d.score,
                    "label": d.label,
                    "motion_dx": d.motion[0],
                    "motion_dy": d.motion[1],
                    "points": d.points,
                    "why": d.why,
                    "camera_shift": r.camera.shift,
                    "camera_direction": r.camera.direction,
                    "label_scores": json.dumps(d.label_scores, sort_keys=True),
                }
            )
    return rows


def csv_text(results: Iterable[FrameResult]) -> str:
    """The CSV file text (header + :func:`csv_rows`), RFC 4180 quoting, ``\\n`` line ends."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CSV_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(csv_rows(results))
    return buffer.getvalue()


# ------------------------------------------------------------------------------------------ writing

_RENDERERS: dict[str, Callable[[Iterable[FrameResult]], str]] = {
    "mot": mot_text,
    "coco": coco_text,
    "csv": csv_text,
}


def export_text(results: Iterable[FrameResult], fmt: str, file_names: Mapping[str, str] | None = None) -> str:
    """Render ``results`` in format ``fmt`` (one of :data:`EXPORT_FORMATS`); ``file_names`` as for
    :func:`coco_document` (COCO only)."""
    if fmt not in _RENDERERS:
        raise OptionError(f"unknown export format {fmt!r}; choose one of: {', '.join(EXPORT_FORMATS)}")
    results = as_result_list(results, f"export to {fmt}")
    if fmt == "coco":
        return coco_text(results, file_names)
    return _RENDERERS[fmt](results)


def export_results(
    results: Iterable[FrameResult],
    fmt: str,
    out: Path | str,
    file_names: Mapping[str, str] | None = None,
    reads: tuple[Path, ...] = (),
) -> Path | None:
    """Write ``results`` in format ``fmt`` to ``out`` (``"-"`` = standard output).

    The file is written whole (:func:`~.writers.write_text_file`: an interrupted export never leaves a
    half-written file under the final name); ``reads`` are the files the results came from, which
    ``out`` must not be.

    Returns
    -------
    Path or None
        The file written, or None for standard output.

    Raises
    ------
    OptionError
        For an unknown format.
    OutputError
        When the file cannot be written.
    """
    text = export_text(results, fmt, file_names)
    if str(out) == "-":
        try:
            sys.stdout.write(text)
            sys.stdout.flush()
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise OutputError(f"cannot write to standard output: {exc.strerror or exc}") from None
        return None
    return write_text_file(Path(out), text, reads)
