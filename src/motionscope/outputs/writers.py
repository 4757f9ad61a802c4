"""Result writers for ``motionscope detect``: JSON lines, mask PNGs, annotated video, summary.

Each writer is safe to interrupt: the JSONL file is flushed after every frame, masks are written whole
via a temporary file and renamed, and the summary is written atomically at the end (also after an
error or Ctrl-C, with its ``status`` saying so).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..errors import OutputError
from ..results import FrameResult
from .annotate import annotate_frame
from .video_encode import open_mp4_encoder


def ensure_dir(path: Path) -> Path:
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputError(f"cannot create output folder {path}: {exc.strerror or exc}") from None
    if not os.access(path, os.W_OK):
        raise OutputError(f"output folder {path} is not writable")
    return path


def write_json_atomic(path: Path, data: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(data, fh, indent=2, allow_nan=False)
            fh.write("\n")
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None


def write_png_atomic(path: Path, image: np.ndarray) -> None:
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise OutputError(f"cannot encode {path}")
    tmp = path.with_name(path.name + ".tmp")
    try:
        buf.tofile(str(tmp))
        os.replace(tmp, path)
    except OSError as exc:
        raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None


class JsonlWriter:
    """Appends one FrameResult per line, flushed as it goes."""

    def __init__(self, path: Path):
        self.path = path
        try:
            self._fh = open(path, "w", encoding="utf-8")
        except OSError as exc:
            raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None

    def write(self, result: FrameResult) -> None:
        try:
            self._fh.write(result.to_json() + "\n")
            self._fh.flush()
        except OSError as exc:
            raise OutputError(f"cannot write {self.path}: {exc.strerror or exc}") from None

    def close(self) -> None:
        self._fh.close()


class VideoWriter:
    """Annotated MP4 (H.264 when PyAV is installed, see :mod:`.video_encode`): boxes, labels, motion
    arrows. Opened lazily at the first frame's size."""

    def __init__(self, path: Path, fps: float | None):
        self.path = path
        self.fps = fps or 25.0
        self._writer = None

    def write(self, image: np.ndarray, result: FrameResult) -> None:
        frame = annotate_frame(image, result)
        if self._writer is None:
            h, w = frame.shape[:2]
            self._writer = open_mp4_encoder(self.path, self.fps, (w, h))
        self._writer.write(frame)

    def close(self) -> None:
        if self._writer is not None:
            self._writer.close()
