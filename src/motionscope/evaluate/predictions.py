"""Reading a results folder: ``DIR/<seq>/detections.jsonl`` and/or ``DIR/<seq>/masks/<frame>.png``."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..results import FrameResult, read_jsonl

JSONL_NAME = "detections.jsonl"
MASKS_NAME = "masks"


@dataclass
class PredSequence:
    """Predictions of one sequence (either or both of a results file and a mask folder)."""

    name: str
    folder: Path
    jsonl: Path | None = None
    masks_dir: Path | None = None
    _by_name: dict[str, Path] = field(default_factory=dict, repr=False)
    _by_int: dict[int, Path] = field(default_factory=dict, repr=False)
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
        if self.masks_dir is None or self._by_name:
            return
        for p in self.masks_dir.iterdir():
            if p.suffix.lower() != ".png":
                continue
            self._by_name[p.stem] = p
            if p.stem.isdigit():
                self._by_int.setdefault(int(p.stem), p)

    def mask_path(self, frame_name: str, index: int) -> Path | None:
        """The mask file for a frame: ``masks/<frame_name>.png``, else one whose numeric name is the index."""
        self.index_masks()
        p = self._by_name.get(frame_name)
        if p is None and frame_name.isdigit():
            p = self._by_int.get(int(frame_name))
        if p is None:
            p = self._by_int.get(index)
        return p

    def frames(self) -> dict[int, FrameResult]:
        """Results by ``frame_index`` (empty when there is no results file)."""
        if self._frames is None:
            out: dict[int, FrameResult] = {}
            if self.jsonl is not None:
                for fr in read_jsonl(self.jsonl):
                    if fr.frame_index in out:
                        raise InputError(f"{self.jsonl}: frame_index {fr.frame_index} appears twice")
                    out[fr.frame_index] = fr
            self._frames = out
        return self._frames

    def boxes(self, index: int) -> tuple[np.ndarray, list[str]]:
        fr = self.frames().get(index)
        if fr is None or not fr.detections:
            return np.zeros((0, 4), dtype=np.float64), []
        return (
            np.array([d.box for d in fr.detections], dtype=np.float64).reshape(-1, 4),
            [d.label for d in fr.detections],
        )


def _as_pred(folder: Path, name: str) -> PredSequence | None:
    jsonl = folder / JSONL_NAME
    masks = folder / MASKS_NAME
    has_j = jsonl.is_file()
    has_m = masks.is_dir()
    if not (has_j or has_m):
        return None
    return PredSequence(
        name=name, folder=folder, jsonl=jsonl if has_j else None, masks_dir=masks if has_m else None
    )


def load_predictions(pred_dir) -> dict[str, PredSequence]:
    """Find every predicted sequence in a results folder.

    ``DIR/<seq>/detections.jsonl`` and/or ``DIR/<seq>/masks/*.png``; a ``DIR`` that itself holds
    ``detections.jsonl`` or ``masks/`` is one sequence named after the folder.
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
    for sub in sorted(p for p in d.iterdir() if p.is_dir()):
        ps = _as_pred(sub, sub.name)
        if ps is not None:
            out[sub.name] = ps
    if not out:
        raise InputError(f"no results found in {d}: expected <seq>/{JSONL_NAME} or <seq>/{MASKS_NAME}/*.png")
    return out
