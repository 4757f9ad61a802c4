"""Frame sources: one abstraction over video files, image folders, globs, cameras and network streams.

A source yields :class:`SourceFrame` objects lazily (bounded memory: a one-hour video is never held
whole), each with its index in the source, a name (the file stem for images, the zero-padded index for
videos) and a BGR uint8 image. Grayscale, 16-bit, float and RGBA inputs are converted, not rejected.
"""

from __future__ import annotations

import contextlib
import itertools
import numbers
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np

from ..errors import InputError, OptionError, warn

#: False once :func:`set_library_logging` asked for quiet libraries (the CLI without ``--verbose``).
_LIBRARY_MESSAGES = True


def set_library_logging(verbose: bool) -> None:
    """Let OpenCV and FFmpeg print their own diagnostics on stderr (``verbose``) or keep them quiet.

    Quiet, a bad input is reported once, by our own one-line error, instead of after lines such as
    ``moov atom not found`` or ``[ WARN:0@1.707] global cap.cpp:212``. OpenCV's level applies at once;
    FFmpeg's (``OPENCV_FFMPEG_LOGLEVEL``) is read when OpenCV first opens a video, so call this before
    any video is opened. Both are also put in the environment (unless already set there), for worker
    processes. Verbose leaves the libraries' defaults alone.
    """
    global _LIBRARY_MESSAGES
    _LIBRARY_MESSAGES = verbose
    if verbose:  # the libraries' own defaults (or whatever the user set in the environment)
        return
    os.environ.setdefault("OPENCV_LOG_LEVEL", "SILENT")
    os.environ.setdefault("OPENCV_FFMPEG_LOGLEVEL", "-8")  # AV_LOG_QUIET
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)


@contextlib.contextmanager
def library_stderr_hidden() -> Iterator[None]:
    """Hide what C libraries write straight to file descriptor 2 (libjpeg does), unless verbose.

    Only for short calls made from the main thread: the descriptor is shared by the whole process.
    """
    if _LIBRARY_MESSAGES:
        yield
        return
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "wb") as devnull:
            os.dup2(devnull.fileno(), 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def is_whole_number(value) -> bool:
    """An ``int`` or a NumPy integer, not a ``bool``: what frame indices, counts and sizes must be."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def range_error(description: str, start: int, count: int) -> InputError:
    """The one error for a ``--start`` at or past the last frame, for videos and image folders alike."""
    return InputError(
        f"no frames in the requested range of {description}: --start {start} but it has {count} frame(s)"
    )


@dataclass
class SourceFrame:
    """One decoded frame: index in the source, a name, and a ``(H, W, 3)`` uint8 BGR image."""

    index: int
    name: str
    image: np.ndarray


def to_bgr8(image: np.ndarray, float_scale: float | None = None) -> np.ndarray:
    """Convert any decoded image (gray, 16-bit, float, BGRA) to 3-channel uint8 BGR.

    16-bit images are scaled by 1/257 (full range to full range); float images (any precision) are
    multiplied by ``float_scale``, or where it is None assumed in [0, 1] when their maximum is <= 1,
    otherwise in [0, 255]; boolean ones (masks) become 0 and 255. Alpha is dropped (composited over
    black would darken semi-transparent pixels; motion analysis wants the colour as stored).
    """
    if image is None or image.size == 0:
        raise InputError("empty image")
    img = image
    if img.dtype == np.bool_:
        img = img.astype(np.uint8) * 255
    elif img.dtype == np.uint16:
        img = (img.astype(np.uint32) // 257).astype(np.uint8)
    elif np.issubdtype(img.dtype, np.floating):
        finite = np.nan_to_num(img.astype(np.float32), nan=0.0, posinf=0.0, neginf=0.0)
        scale = float_scale if float_scale is not None else float_range_scale(finite)
        img = np.clip(finite * scale, 0, 255).astype(np.uint8)
    elif img.dtype != np.uint8:
        img = np.clip(img, 0, 255).astype(np.uint8)
    if img.ndim == 2:
        return cv2.cvtColor(img, cv2.COLOR_GRAY2BGR)
    if img.ndim == 3 and img.shape[2] == 1:
        return cv2.cvtColor(img[:, :, 0], cv2.COLOR_GRAY2BGR)
    if img.ndim == 3 and img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2BGR)
    if img.ndim == 3 and img.shape[2] == 3:
        return np.ascontiguousarray(img)
    raise InputError(f"unsupported image shape {image.shape}")


def float_range_scale(image: np.ndarray) -> float:
    """255 for a float image whose finite values lie in [0, 1], else 1 (taken to be in [0, 255])."""
    finite = image[np.isfinite(image)]
    return 255.0 if float(finite.max(initial=0.0)) <= 1.0 else 1.0


def check_slicing(start: Any, end: Any, step: Any) -> tuple[int, int | None, int]:
    """``start``, ``end``, ``step`` as whole numbers, checked: :class:`OptionError` out of range."""
    for name, value in (("start", start), ("end", end), ("step", step)):
        if not (value is None and name == "end") and not is_whole_number(value):
            raise OptionError(f"--{name} must be a whole number, got {value!r}")
    start, step = int(start), int(step)
    end = None if end is None else int(end)
    if start < 0:
        raise OptionError(f"--start must be >= 0, got {start}")
    if end is not None and end <= start:
        raise OptionError(f"--end ({end}) must be greater than --start ({start})")
    if step < 1:
        raise OptionError(f"--step must be >= 1, got {step}")
    return start, end, step


class FrameSource:
    """Base class. Subclasses implement :meth:`_frames`; slicing (start/end/step) is applied here.

    Parameters
    ----------
    start : int
        First frame index to yield.
    end : int or None
        Stop before this frame index (``None``: to the end).
    step : int
        Yield every ``step``-th frame from ``start``.
    """

    kind = "source"

    def __init__(self, start: int = 0, end: int | None = None, step: int = 1):
        self.start, self.end, self.step = check_slicing(start, end, step)
        self.warnings: list[str] = []
        self.skipped_frames: list[int] = []
        # Frames decoded ahead by :meth:`prefetch`, and the iteration they were taken from.
        self._prefetched: tuple[list[SourceFrame], Iterator[SourceFrame]] | None = None

    #: frames per second when known (videos, streams), else None
    fps: float | None = None

    def expected_count(self) -> int | None:
        """Number of frames this source will yield after slicing, if known."""
        total = self.total_frames()
        return None if total is None else self.count_in_range(total)

    def total_frames(self) -> int | None:
        return None

    def count_frames(self, limit: int) -> int | None:
        """Frames the source has, counted up to ``limit`` (``limit`` when it has more), or None where
        that cannot be told before reading it; exact where :meth:`total_frames` is an estimate."""
        total = self.total_frames()
        return None if total is None else min(total, limit)

    def count_in_range(self, total: int) -> int:
        """Frames this source yields after slicing, from ``total`` frames."""
        stop = total if self.end is None else min(total, self.end)
        return max(0, (stop - self.start + self.step - 1) // self.step)

    def _frames(self) -> Iterator[SourceFrame]:
        raise NotImplementedError

    def prefetch(self, count: int) -> int:
        """Decode the range's first ``count`` frames now; the next pass over the source yields them first.

        A command calls this before it removes an earlier run's results, so that an input which
        fails in its first frames (cut short, past its end with ``--start``, one frame only) fails
        while those results are still there. Returns how many frames there were: fewer than
        ``count`` where the range ends sooner.
        """
        frames, rest = self._prefetched if self._prefetched is not None else ([], self._iterate())
        frames.extend(itertools.islice(rest, max(0, count - len(frames))))
        self._prefetched = (frames, rest)
        return len(frames)

    def prefetched(self) -> list[SourceFrame]:
        """The frames :meth:`prefetch` decoded ahead (none before it is called)."""
        return list(self._prefetched[0]) if self._prefetched is not None else []

    def __iter__(self) -> Iterator[SourceFrame]:
        if self._prefetched is None:
            return self._iterate()
        (frames, rest), self._prefetched = self._prefetched, None
        return itertools.chain(frames, rest)

    def _iterate(self) -> Iterator[SourceFrame]:
        """One pass over the range: :meth:`_frames` with the slicing applied (a subclass that slices
        in :meth:`_frames` itself returns that)."""
        for frame in self._frames():
            if frame.index < self.start:
                continue
            if self.end is not None and frame.index >= self.end:
                break
            if (frame.index - self.start) % self.step:
                continue
            yield frame

    def warn(self, message: str) -> None:
        self.warnings.append(message)
        warn(message)

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()
