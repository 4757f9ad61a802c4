"""Reading a results folder: ``DIR/<seq>/detections.jsonl`` and/or ``DIR/<seq>/masks/<frame>.png``.

Which ground-truth sequence a results folder belongs to (:func:`match_sequences`): the ``input`` that
``summary.json`` records (what ``motionscope detect``/``batch`` was run on) names it when its file stem,
folder name or parent folder name is a ground-truth sequence (``.../bear.mp4``, ``.../480p/bear/``,
``.../biker/video.mp4``); otherwise the results folder's own name does. So a batch over
``<clip>/video.mp4`` files, whose folders are not named after the clips, and a single ``detect`` output
folder of any name are both scored against the right sequence.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path, PurePath
from typing import TypeVar

import numpy as np

from ..errors import InputError
from ..jsonio import read_run_summary
from ..results import FrameResult, read_jsonl, results_by_frame

T = TypeVar("T")

JSONL_NAME = "detections.jsonl"
MASKS_NAME = "masks"
SUMMARY_NAME = "summary.json"


@dataclass
class PredSequence:
    """Predictions of one sequence (either or both of a results file and a mask folder)."""

    name: str
    folder: Path
    jsonl: Path | None = None
    masks_dir: Path | None = None
    input: str | None = None  # the input summary.json records, if any
    status: str | None = None  # how the run ended, as summary.json records it (done, error, interrupted)
    _by_name: dict[str, Path] = field(default_factory=dict, repr=False)
    _by_int: dict[int, Path] = field(default_factory=dict, repr=False)
    _indexed: bool = field(default=False, repr=False)
    _frames: dict[int, FrameResult] | None = field(default=None, repr=False)

    @property
    def kind(self) -> str:
        if self.jsonl and self.masks_dir:
            return "jsonl+masks"
        return "jsonl" if self.jsonl else "masks"

    @property
    def labelled(self) -> bool:
        """True when boxes carry labels (they come from a results file)."""
        return self.jsonl is not None

    def index_masks(self) -> None:
        if self.masks_dir is None or self._indexed:
            return
        self._indexed = True  # once, even for a folder without masks
        for p in self.masks_dir.iterdir():
            if p.suffix.lower() != ".png" or p.name.startswith("."):  # not "._00000.png" forks
                continue
            self._by_name[p.stem] = p
            if p.stem.isdecimal():
                self._by_int.setdefault(int(p.stem), p)

    def aligned_masks(self, frame_names: list[str]) -> dict[int, Path]:
        """Mask files by ground-truth frame (its position in ``frame_names``), as :meth:`aligned`
        matches records: ``masks/<frame name>.png`` (a number however it is padded), or, where no
        mask is named after a ground-truth frame, the mask whose numeric name is the position."""
        self.index_masks()
        out = by_frame_name(frame_names, self._by_name)
        return out if out else by_frame_number(frame_names, self._by_int)

    def frames(self) -> dict[int, FrameResult]:
        """Results by ``frame_index`` (empty when there is no results file)."""
        if self._frames is None:
            self._frames = results_by_frame(read_jsonl(self.jsonl), self.jsonl) if self.jsonl else {}
        return self._frames

    def aligned(self, frame_names: list[str]) -> dict[int, FrameResult]:
        """Results by ground-truth frame (its position in ``frame_names``).

        By the frame's name where the records' names are the ground truth's (a run over part of a
        folder or a glob of its files numbers its records from 0, but names them after the files; a
        number matches however it is padded); by ``frame_index`` where no record's name is one of
        them (frames named otherwise).
        """
        frames = self.frames()
        by_name = {PurePath(r.frame_name).stem: r for r in frames.values()}  # (a name with its suffix)
        by_name.update({r.frame_name: r for r in frames.values()})
        out = by_frame_name(frame_names, by_name)
        return out if out else by_frame_number(frame_names, frames)

    def unmatched(self, frame_names: list[str], aligned: dict[int, FrameResult]) -> int:
        """Results that belong to no frame of ``frame_names``, beyond the frames the ground truth
        leaves out: where its frames are numbered with gaps, the results past its last frame (ground
        truth of every 5th frame does not annotate the frames between); else all. ``aligned`` is
        :meth:`aligned` of ``frame_names``, as the caller has it."""
        frames = self.frames()
        matched = {id(r) for r in aligned.values()}
        left = [(k, r) for k, r in frames.items() if id(r) not in matched]
        numbers = _numbers_with_gaps(frame_names)
        if numbers is not None:
            return sum(1 for k, r in left if _frame_number(r, k) > max(numbers))
        return len(left)


def _frame_number(result: FrameResult, index: int) -> int | None:
    """The frame number a result stands for: its name's where that is a number, else its index."""
    stem = PurePath(result.frame_name).stem
    return int(stem) if stem.isdecimal() else index


def by_frame_number(frame_names: list[str], items: dict[int, T]) -> dict[int, T]:
    """``{position in frame_names: item}`` for items keyed by frame number (a record's
    ``frame_index``, a mask's numeric name).

    Where the ground truth's frames are numbered with gaps (every 5th frame: ``00000``, ``00005``),
    the frame of that number: it was paired by position (``00005`` with record 1). Where they are
    numbered without gaps or not numbered, the frame at that position: ground truth numbered from 1
    (``00001`` ...) is then the clip's first frame, not its second.
    """
    numbers = _numbers_with_gaps(frame_names)
    if numbers is not None:
        position = {n: k for k, n in enumerate(numbers)}
        return {position[n]: item for n, item in items.items() if n in position}
    return {k: item for k, item in items.items() if k < len(frame_names)}


def _numbers_with_gaps(frame_names: list[str]) -> list[int] | None:
    """The frames' numbers where all are numbered and some are left out between them, else None."""
    numbers = [int(name) for name in frame_names if name.isdecimal()]
    if not numbers or len(numbers) != len(frame_names):
        return None
    return None if numbers == list(range(numbers[0], numbers[0] + len(numbers))) else numbers


def by_frame_name(frame_names: list[str], named: dict[str, T]) -> dict[int, T]:
    """``{position in frame_names: item}`` for the frames ``named`` has an item of that name, a
    number matching however it is padded (``5`` is ``00005``); empty when it has none of them."""
    by_number = {int(n): v for n, v in named.items() if n.isdecimal()}
    out = {}
    for k, name in enumerate(frame_names):
        found = named.get(name)
        if found is None and name.isdecimal():
            found = by_number.get(int(name))
        if found is not None:
            out[k] = found
    return out


def result_boxes(result: FrameResult | None) -> tuple[np.ndarray, list[str]]:
    """``(N, 4)`` boxes and their labels of a frame's result (none for no result)."""
    if result is None or not result.detections:
        return np.zeros((0, 4), dtype=np.float64), []
    return (
        np.array([d.box for d in result.detections], dtype=np.float64).reshape(-1, 4),
        [d.label for d in result.detections],
    )


def _as_pred(folder: Path, name: str) -> PredSequence | None:
    jsonl = folder / JSONL_NAME
    masks = folder / MASKS_NAME
    has_j = jsonl.is_file()
    has_m = masks.is_dir()
    if not (has_j or has_m):
        return None
    return PredSequence(
        name=name,
        folder=folder,
        jsonl=jsonl if has_j else None,
        masks_dir=masks if has_m else None,
        **_recorded_run(folder),
    )


def _recorded_run(folder: Path) -> dict[str, str | None]:
    """The ``input`` and ``status`` of ``folder/summary.json`` (``None`` where it has none)."""
    summary = read_run_summary(folder) or {}
    spec, status = summary.get("input"), summary.get("status")
    return {
        "input": spec if isinstance(spec, str) and spec.strip() else None,
        "status": status if isinstance(status, str) else None,
    }


def input_names(spec: str) -> list[str]:
    """Sequence names an input path can stand for, most specific first.

    ``data/bear.mp4`` -> ``["bear", "data"]``; ``JPEGImages/480p/bear/`` -> ``["bear", "480p"]``;
    ``clips/biker/video.mp4`` -> ``["video", "biker"]``.
    """
    path = PurePath(spec.rstrip("/\\"))
    own = path.stem if path.suffix else path.name
    return [n for n in (own, path.parent.name) if n and n not in (".", "..")]


def match_sequences(
    preds: dict[str, PredSequence], gt_names: Iterable[str]
) -> tuple[dict[str, PredSequence], list[str]]:
    """Assign results folders to ground-truth sequences (rules in the module docstring).

    Returns ``(matched, ignored)``: ``matched`` maps a ground-truth name to its predictions (their
    ``name`` set to it), ``ignored`` lists the results folders that match no sequence. Two folders that
    match the same sequence are an :class:`InputError`, unless exactly one of them is named after it.
    """
    names = set(gt_names)
    claims: dict[str, list[PredSequence]] = {}
    ignored: list[str] = []
    for folder_name, ps in preds.items():
        candidates = input_names(ps.input) if ps.input else []
        seq = next((n for n in candidates if n in names), None)
        if seq is None and folder_name in names:
            seq = folder_name
        if seq is None:
            ignored.append(folder_name)
            continue
        claims.setdefault(seq, []).append(ps)
    matched: dict[str, PredSequence] = {}
    for seq, group in claims.items():
        if len(group) > 1:
            named = [ps for ps in group if ps.folder.name == seq]
            if len(named) != 1:
                folders = ", ".join(str(ps.folder) for ps in group)
                raise InputError(f"several results folders are for sequence {seq!r}: {folders}")
            ignored.extend(ps.name for ps in group if ps is not named[0])
            group = named
        ps = group[0]
        ps.name = seq
        matched[seq] = ps
    return matched, ignored


def load_predictions(pred_dir) -> dict[str, PredSequence]:
    """Find every predicted sequence in a results folder.

    ``DIR/<seq>/detections.jsonl`` and/or ``DIR/<seq>/masks/*.png``; a ``DIR`` that itself holds
    ``detections.jsonl`` or ``masks/`` is one sequence (the folder ``detect`` wrote). Keys and names are
    the folder names; :func:`match_sequences` then finds each one's ground-truth sequence.
    """
    d = Path(pred_dir)
    if not d.exists():
        raise InputError(f"predictions folder {d} does not exist")
    if not d.is_dir():
        raise InputError(f"predictions {d} is not a folder")
    single = _as_pred(d, d.resolve().name)
    if single is not None:
        return {single.name: single}
    out: dict[str, PredSequence] = {}
    # Not hidden folders: a batch's ".<name>.partial-<pid>" is an input it has not finished.
    for sub in sorted(p for p in d.iterdir() if p.is_dir() and not p.name.startswith(".")):
        ps = _as_pred(sub, sub.name)
        if ps is not None:
            out[sub.name] = ps
    if not out:
        raise InputError(f"no results found in {d}: expected <seq>/{JSONL_NAME} or <seq>/{MASKS_NAME}/*.png")
    return out
