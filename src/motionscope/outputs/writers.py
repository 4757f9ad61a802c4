"""Result writers for ``motionscope detect``: JSON lines, mask PNGs, annotated video, summary.

Each writer is safe to interrupt and to run out of disk space: the JSONL file gets whole lines only (one
``write`` per line; a line the disk could not take is cut off again, so the file always ends with a
complete record), masks are written whole via a temporary file and renamed, and the summary is written
atomically at the end (also after an error or Ctrl-C, with its ``status`` saying so). A failed write
leaves no temporary file behind and raises :class:`~motionscope.errors.OutputError` (one line).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import sys
import time
from collections.abc import Iterator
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


def _write_error(path: Path, exc: OSError, tmp: Path | None = None) -> OutputError:
    if tmp is not None:
        try:
            tmp.unlink()
        except OSError:
            pass
    return OutputError(f"cannot write {path}: {exc.strerror or exc}")


def write_json_atomic(path: Path, data: Any) -> None:
    write_text_file(Path(path), json.dumps(data, indent=2, allow_nan=False) + "\n")


#: Paths that name a descriptor of this process (``--out /dev/stdout``): written to the descriptor.
_DESCRIPTOR_PATH = re.compile(r"/dev/(stdout|stderr)|/(?:dev|proc/self)/fd/(\d+)")


def write_text_file(path: Path, text: str, reads: tuple[Path, ...] = ()) -> Path:
    """Write ``text`` to ``path`` whole: via a temporary file renamed over it, so an interrupted write
    never leaves half a file under the final name; through a symbolic link to its target; straight
    into what is not a regular file (a pipe, a device), which cannot be renamed over; and into this
    process's own descriptor for ``/dev/stdout``, ``/dev/stderr`` and ``/dev/fd/N`` (a pipe, or a file
    opened for appending, stays what it is).

    ``reads`` are the files the command reads from: writing over one of them is an
    :class:`~motionscope.errors.OutputError` (``--out`` mistyped as the input), as is any failure.
    """
    path = Path(path)
    named = _DESCRIPTOR_PATH.fullmatch(str(path))
    if named:
        fd = {"stdout": 1, "stderr": 2}[named[1]] if named[1] else int(named[2])
        data = memoryview(text.encode("utf-8", "surrogateescape"))
        try:
            sys.stdout.flush()
            while data:
                data = data[os.write(fd, data) :]
        except BrokenPipeError:
            raise  # the reader went away (| head): quiet, as for --out -
        except OSError as exc:
            raise _write_error(path, exc) from None
        return path
    if path.is_dir():
        raise OutputError(f"cannot write {path}: it is a folder (give a file name)")
    try:
        target = path.resolve() if path.is_symlink() else path
    except (OSError, RuntimeError) as exc:  # a loop of links
        raise OutputError(f"cannot write {path}: {exc}") from None
    for source in reads:
        if target.exists() and Path(source).exists() and os.path.samefile(target, source):
            raise OutputError(f"--out {path} is the file this command reads; give another file")
    if target.exists() and not target.is_file():
        try:
            with open(target, "w", encoding="utf-8", errors="surrogateescape", newline="") as fh:
                fh.write(text)
        except OSError as exc:
            raise _write_error(path, exc) from None
        return path
    tmp = target.with_name(target.name + ".tmp")
    try:
        with open(tmp, "w", encoding="utf-8", errors="surrogateescape", newline="") as fh:
            fh.write(text)
        os.replace(tmp, target)
    except OSError as exc:
        raise _write_error(path, exc, tmp if tmp.parent.is_dir() else None) from None
    return path


def write_png_atomic(path: Path, image: np.ndarray) -> None:
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise OutputError(f"cannot encode {path}")
    tmp = path.with_name(path.name + ".tmp")
    try:
        # Not ndarray.tofile: it ignores a full disk and leaves an empty file.
        with open(tmp, "wb") as fh:
            fh.write(buf.tobytes())
        os.replace(tmp, path)
    except OSError as exc:
        raise _write_error(path, exc, tmp) from None


class JsonlWriter:
    """Writes one JSON record per line (a FrameResult, or any line of text), whole lines only.

    Each line goes to the file in one unbuffered ``os.write`` (a record is on disk when ``write``
    returns). When the disk cannot take a line (full, quota, file-size limit), whatever part of it
    was written is cut off again, so the file still ends with the last complete record, and
    :class:`~motionscope.errors.OutputError` is raised.
    """

    def __init__(self, path: Path):
        self.path = path
        try:
            self._fd: int | None = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o666)
        except OSError as exc:
            raise OutputError(f"cannot write {path}: {exc.strerror or exc}") from None
        self._size = 0  # bytes of complete lines

    def write(self, result: FrameResult) -> None:
        self.write_line(result.to_json())

    def write_line(self, line: str) -> None:
        if self._fd is None:
            raise OutputError(f"cannot write {self.path}: already closed")
        raw = (line + "\n").encode("utf-8")
        data = memoryview(raw)
        try:
            while data:
                data = data[os.write(self._fd, data) :]
        except OSError as exc:
            try:  # never leave half a line behind
                os.ftruncate(self._fd, self._size)
                os.lseek(self._fd, self._size, os.SEEK_SET)
            except OSError:
                pass
            raise OutputError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        self._size += len(raw)

    def close(self) -> None:
        if self._fd is not None:
            fd, self._fd = self._fd, None
            try:
                os.close(fd)
            except OSError as exc:
                raise OutputError(f"cannot write {self.path}: {exc.strerror or exc}") from None


#: Frame rate assumed for a source that has none (a folder of images).
DEFAULT_FPS = 25.0


class VideoWriter:
    """Annotated MP4 (H.264 when PyAV is installed, see :mod:`.video_encode`): boxes, labels, motion
    arrows. Opened lazily at the first frame's size.

    ``fps`` None (``measure=True``) plays the video at the rate its frames are written: the first
    :attr:`MEASURE_FRAMES` are held until their rate is known (a live stream, whose frame rate
    FFmpeg may not know: MJPEG over HTTP says 25, and frames dropped to keep up are not in the
    video, so the processed rate is what plays back in real time).
    """

    #: Frames written before a measured rate is taken.
    MEASURE_FRAMES = 10

    def __init__(self, path: Path, fps: float | None, measure: bool = False):
        self.path = path
        self.measure = measure
        self.fps = fps or DEFAULT_FPS
        self._writer = None
        self._size: tuple[int, int] | None = None  # the video's (w, h), set by its first frame
        self._held: list[np.ndarray] = []
        self._times: list[float] = []

    def write(self, image: np.ndarray, result: FrameResult) -> None:
        frame = annotate_frame(image, result)
        if self.measure and self._writer is None:
            self._held.append(frame)
            self._times.append(time.perf_counter())
            if len(self._held) >= self.MEASURE_FRAMES:
                self._open_measured()
            return
        self._put(frame)

    def _put(self, frame: np.ndarray) -> None:
        h, w = frame.shape[:2]
        if self._writer is None:
            self._writer = open_mp4_encoder(self.path, self.fps, (w, h))
            self._size = (w, h)
        elif (w, h) != self._size:  # a live stream that changed its size: the video keeps its own
            frame = cv2.resize(frame, self._size, interpolation=cv2.INTER_AREA)
        self._writer.write(frame)

    def _open_measured(self) -> None:
        """Take the rate of the held frames (the given one when too few to tell) and write them."""
        span = self._times[-1] - self._times[0] if len(self._times) > 1 else 0.0
        if span > 0:
            self.fps = min(120.0, max(1.0, (len(self._times) - 1) / span))
        held, self._held, self._times = self._held, [], []
        self.measure = False
        for frame in held:
            self._put(frame)

    def close(self) -> None:
        if self._held:  # a run shorter than the measurement
            self._open_measured()
        if self._writer is not None:
            self._writer.close()


@contextlib.contextmanager
def folder_lock(lock_file: Path, busy: str, remove: bool = False, required: bool = True) -> Iterator[None]:
    """Hold an exclusive lock on ``lock_file`` (made where missing) while the block runs.

    :class:`OutputError` ``busy`` at once where another process holds it. ``remove``: the file goes
    when the block ends (a results folder keeps no trace of its lock); a run that opened it just
    before locks the file then at that path instead. A lock file that cannot be made or locked
    (a read-only folder, a file system without locks) is an :class:`OutputError` where
    ``required``, else the block runs unlocked (its own writes then say what is wrong). Nothing is
    held where the platform has no POSIX locks (Windows).
    """
    try:
        import fcntl
    except ImportError:
        yield
        return
    handle = None
    for _ in range(5):
        try:
            handle = open(lock_file, "a+")  # noqa: SIM115 - held for the whole block
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if handle is not None:
                handle.close()
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES) and handle is not None:
                raise OutputError(busy) from None
            if required:
                raise OutputError(f"cannot lock {lock_file}: {exc.strerror or exc}") from None
            yield
            return
        try:  # the holder before may have removed the file it locked: the lock is on the one there
            if os.fstat(handle.fileno()).st_ino == os.stat(lock_file).st_ino:
                break
        except OSError:
            pass
        handle.close()
        handle = None
    if handle is None:
        raise OutputError(busy)
    try:
        yield
    finally:
        if remove:
            with contextlib.suppress(OSError):
                lock_file.unlink()
        handle.close()  # (closing releases the lock)


def lock_is_held(lock_file: Path) -> bool:
    """Whether another process holds ``lock_file``'s exclusive lock (False where it is missing or the
    platform has no POSIX locks)."""
    try:
        import fcntl
    except ImportError:
        return False
    try:
        with open(lock_file, "rb") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except OSError:
                return True
    except OSError:
        return False
    return False
