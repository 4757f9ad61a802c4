"""Ground-truth readers: DAVIS-layout mask folders and per-sequence box files.

Two layouts are recognised under a ground-truth root ``ROOT``:

* **DAVIS**: ``ROOT/Annotations/480p/<seq>/%05d.png`` (or ``ROOT/Annotations/<seq>/*.png``), one mask per
  frame, nonzero = object; ``ROOT/JPEGImages/480p/<seq>`` holds the frames but is not needed to score.
  Frame ``k`` is the ``k``-th annotation file in name order (``00000.png`` = frame 0 in DAVIS).
* **Box files**: ``ROOT/<seq>/groundtruth.txt`` (or ``groundtruth_rect.txt``), one line per frame, frame
  ``k`` = line ``k + 1``. A line is ``x,y,w,h`` (top-left corner and size) or an 8-value polygon
  ``x1,y1,...,x4,y4`` reduced to its bounding box; commas, tabs or spaces separate the values. A line of
  NaN values, ``0,0,0,0``, zero width/height, or an empty line means "no object in this frame".
* **Corner box files** (moving-camera-boxes): ``ROOT/<clip>/gt.txt`` beside ``ROOT/<clip>/video.mp4``,
  one line per frame, frame ``k`` = line ``k + 1``: ``x1,y1,x2,y2`` in source pixels (corners, exclusive
  end as everywhere in motionscope), or ``nan,nan,nan,nan`` where the target is hidden or out of view.
  Only one target per clip is annotated; other moving things are not.

Each sequence has at most one object per frame (the whole mask is one object).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError, warn
from ..recognition.cases import LABELS
from ..sources import natural_key, read_image_file

BOX_FILE_NAMES = ("groundtruth.txt", "groundtruth_rect.txt")
#: Per-clip box file with corner coordinates ``x1,y1,x2,y2`` (the moving-camera-boxes layout).
CORNER_BOX_FILE_NAME = "gt.txt"
_SPLIT = re.compile(r"[,\s;]+")


def read_mask(path: Path, shape: tuple[int, int] | None = None) -> np.ndarray:
    """Read a mask PNG as bool (nonzero = object); :class:`InputError` if unreadable or of wrong size."""
    img = read_image_file(path, cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise InputError(f"cannot read mask image {path} (missing, unreadable or not an image)")
    if shape is not None and img.shape[:2] != tuple(shape):
        raise InputError(
            f"mask {path} is {img.shape[1]}x{img.shape[0]}, but the ground truth is {shape[1]}x{shape[0]}"
        )
    return img != 0


@dataclass
class GTSequence:
    """Ground truth of one sequence.

    Attributes
    ----------
    name : str
    kind : str
        ``"mask"`` (DAVIS) or ``"box"`` (box file, either layout).
    frame_names : list of str
        Name of each frame (the annotation file's stem for DAVIS, ``%05d`` of the index for box files).
    mask_paths : list of Path
        DAVIS only: annotation PNG per frame.
    boxes : list
        Box files only: ``[x1, y1, x2, y2]`` (float, exclusive end) or ``None`` per frame.
    source : Path
        The annotation folder or box file.
    video_size, video_frames : tuple of int, int or None
        Corner box files: the size and header frame count of the clip's ``video.mp4``, to check
        predictions against.
    """

    name: str
    kind: str
    frame_names: list[str]
    source: Path
    mask_paths: list[Path] = field(default_factory=list)
    boxes: list[np.ndarray | None] = field(default_factory=list)
    #: Corner box files: ``(width, height)`` and frame count of the ``video.mp4`` beside ``gt.txt``.
    video_size: tuple[int, int] | None = None
    video_frames: int | None = None

    def __len__(self) -> int:
        return len(self.frame_names)

    def mask(self, k: int, shape: tuple[int, int] | None = None) -> np.ndarray:
        return read_mask(self.mask_paths[k], shape)


def _line_numbers(text: str, where: str, counts: tuple[int, ...], expected: str) -> list[float] | None:
    """The numbers of one box-file line (``counts`` of them), or None for an empty line or a NaN (no box)."""
    if not text:
        return None
    try:
        vals = [float(p) for p in _SPLIT.split(text) if p]
    except ValueError:
        raise InputError(f"{where}: expected {expected}, got {text[:60]!r}") from None
    if len(vals) not in counts:
        raise InputError(f"{where}: expected {expected}, got {len(vals)}")
    if all(math.isnan(v) for v in vals):
        return None
    if any(math.isnan(v) for v in vals):
        raise InputError(f"{where}: some values NaN in {text[:60]!r} (all NaN = no object in the frame)")
    if any(math.isinf(v) for v in vals):
        raise InputError(f"{where}: infinite coordinate")
    return vals


def parse_box_line(line: str, where: str) -> np.ndarray | None:
    """One box-file line -> ``[x1, y1, x2, y2]`` or ``None`` (no object)."""
    text = line.strip()
    vals = _line_numbers(text, where, (4, 8), "4 (x,y,w,h) or 8 (polygon) numbers")
    if vals is None:
        return None
    if len(vals) == 4:
        x, y, w, h = vals
        if w <= 0 or h <= 0:
            return None
        return np.array([x, y, x + w, y + h], dtype=np.float64)
    xs, ys = vals[0::2], vals[1::2]
    box = np.array([min(xs), min(ys), max(xs), max(ys)], dtype=np.float64)
    if box[2] <= box[0] or box[3] <= box[1]:
        return None
    return box


def parse_corner_box_line(line: str, where: str) -> np.ndarray | None:
    """One ``gt.txt`` line ``x1,y1,x2,y2`` -> ``[x1, y1, x2, y2]``, or ``None`` (NaN: target not visible)."""
    text = line.strip()
    vals = _line_numbers(text, where, (4,), "4 numbers x1,y1,x2,y2")
    if vals is None:
        return None
    box = np.array(vals, dtype=np.float64)
    if box[2] <= box[0] or box[3] <= box[1]:
        raise InputError(f"{where}: x2 <= x1 or y2 <= y1 in {text[:60]!r} (expected corners x1,y1,x2,y2)")
    return box


def read_box_file(path: Path, corners: bool = False) -> list[np.ndarray | None]:
    """All boxes of a box file, one per line (``corners``: ``gt.txt`` lines, else ``x,y,w,h``/polygon)."""
    parse = parse_corner_box_line if corners else parse_box_line
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark (some editors write one) is not data
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text file") from None
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    if "\x00" in text:  # (decoded as UTF-8 all the same: the error quoted a line of escapes)
        raise InputError(f"{path}: not a text file (it holds NUL bytes)")
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if corners:
        if not lines:  # nothing to score against: the eval ran, scored nothing and exited 0
            raise InputError(f"{path}: empty (a gt.txt has one line x1,y1,x2,y2 per frame)")
        # gt.txt says "hidden" with NaN: an empty line inside it would move every later box a frame.
        for n, line in enumerate(lines, 1):
            if not line.strip():
                raise InputError(f"{path}:{n}: empty line (a frame without the target is nan,nan,nan,nan)")
    return [parse(line, f"{path}:{n}") for n, line in enumerate(lines, 1)]


def _video_header(path: Path) -> tuple[tuple[int, int] | None, int | None]:
    """``(width, height)`` and frame count a video's header gives, or Nones when it cannot be read."""
    cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)  # as the video source reads it
    try:
        if not cap.isOpened():
            return None, None
        w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
        n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT))
    finally:
        cap.release()
    return ((w, h) if w > 0 and h > 0 else None), (n if n > 0 else None)


def _davis_annotation_dir(root: Path) -> Path | None:
    ann = root / "Annotations"
    if not ann.is_dir():
        return None
    for res in ("480p", "Full-Resolution", "1080p"):
        if (ann / res).is_dir():
            return ann / res
    return ann


def load_ground_truth(root) -> dict[str, GTSequence]:
    """Find every sequence under a ground-truth root; raises :class:`InputError` if there is none."""
    root = Path(root)
    if not root.exists():
        raise InputError(f"ground-truth folder {root} does not exist")
    if not root.is_dir():
        raise InputError(f"ground truth {root} is not a folder")
    seqs: dict[str, GTSequence] = {}
    ann = _davis_annotation_dir(root)
    if ann is not None:
        for d in sorted(p for p in ann.iterdir() if p.is_dir()):
            pngs = sorted(
                # Hidden files are not masks (macOS's "._00000.png" resource forks).
                (p for p in d.iterdir() if p.suffix.lower() == ".png" and not p.name.startswith(".")),
                key=natural_key,
            )
            if pngs:
                seqs[d.name] = GTSequence(
                    name=d.name, kind="mask", frame_names=[p.stem for p in pngs], source=d, mask_paths=pngs
                )
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        if d.name in seqs:
            continue
        for fname in (CORNER_BOX_FILE_NAME, *BOX_FILE_NAMES):
            f = d / fname
            if f.is_file():
                corners = fname == CORNER_BOX_FILE_NAME
                boxes = read_box_file(f, corners=corners)
                video = d / "video.mp4"
                size, count = _video_header(video) if corners and video.is_file() else (None, None)
                seqs[d.name] = GTSequence(
                    name=d.name,
                    kind="box",
                    frame_names=[f"{k:05d}" for k in range(len(boxes))],
                    source=f,
                    boxes=boxes,
                    video_size=size,
                    video_frames=count,
                )
                break
    if not seqs:
        own = [f for f in (CORNER_BOX_FILE_NAME, *BOX_FILE_NAMES) if (root / f).is_file()]
        hint = f"; {root} is one sequence ({own[0]}): give the folder holding it" if own else ""
        raise InputError(
            f"no ground truth found in {root}: expected Annotations/480p/<seq>/*.png (DAVIS) "
            f"or <seq>/groundtruth.txt or <clip>/gt.txt (box files){hint}"
        )
    return seqs


def load_labels(path) -> dict[str, dict]:
    """Read ``labels.json``: ``{seq: {"label": ..., "accept": [...], "setting": ...}}``.

    Returns ``{seq: {"label": str, "accept": set of str, ...}}``; ``accept`` defaults to ``[label]``.
    """
    from ..jsonio import read_json_file

    return normalise_labels(read_json_file(path, "labels file"), str(path))


def normalise_labels(data, where: str = "labels") -> dict[str, dict]:
    if not isinstance(data, dict):
        raise InputError(f"{where}: expected an object {{sequence: {{label, accept}}}}")
    out: dict[str, dict] = {}
    for seq, entry in data.items():
        if isinstance(entry, str):
            entry = {"label": entry}
        if not isinstance(entry, dict) or ("label" not in entry and "accept" not in entry):
            raise InputError(f"{where}: entry for {seq!r} needs a 'label' or an 'accept' list")
        accept = entry.get("accept")
        if accept is None:
            if "label" not in entry:
                raise InputError(f"{where}: entry for {seq!r} has 'accept': null and no 'label'")
            accept = [entry["label"]]
        if isinstance(accept, str) or not isinstance(accept, (list, tuple)) or not accept:
            raise InputError(f"{where}: 'accept' for {seq!r} must be a non-empty list of labels")
        label = entry.get("label", accept[0])
        if not isinstance(label, str) or not all(isinstance(a, str) for a in accept):
            raise InputError(
                f"{where}: the label and 'accept' of {seq!r} must be strings, got {label!r}, {accept!r}"
            )
        if entry.get("setting") not in (None, "indoor", "outdoor"):
            raise InputError(
                f"{where}: 'setting' of {seq!r} must be indoor or outdoor, got {entry['setting']!r}"
            )
        named = {label, *accept}
        unknown = sorted(named - set(LABELS) - {"unknown"})
        if unknown:
            warn(
                f"{where}: {seq!r} names {', '.join(map(repr, unknown))}, which no detection is labelled "
                f"(labels: {', '.join(LABELS)})"
            )
        if "unknown" in named:  # (it was counted right where accepted, and said to be no label)
            warn(f"{where}: {seq!r} names 'unknown': a detection labelled so is never counted right")
        out[str(seq)] = {
            **entry,
            "label": label,
            "accept": {str(a) for a in accept} - {"unknown"},
        }
    return out
