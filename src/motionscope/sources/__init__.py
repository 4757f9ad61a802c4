"""Frame sources. :func:`open_source` picks the right one for a path, pattern, camera index or URL."""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from .base import FrameSource, SourceFrame, library_stderr_hidden, set_library_logging, to_bgr8
from .images import (
    IMAGE_SUFFIXES,
    ImageFilesSource,
    folder_source,
    glob_source,
    natural_key,
    read_image,
    read_image_file,
)
from .live import LiveSource
from .video import VideoFileSource

STREAM_SCHEMES = ("rtsp://", "rtsps://", "rtmp://", "http://", "https://", "udp://", "tcp://", "srt://")
#: Suffixes of video files (any other non-image file is still tried as a video by :func:`open_source`).
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".webm", ".m4v", ".mpg", ".mpeg", ".wmv", ".ts", ".mts")
GLOB_CHARACTERS = "*?["


def is_pattern(spec: str) -> bool:
    """Whether ``spec`` is a glob pattern: it has ``*``, ``?`` or ``[`` and names no existing file or
    folder (``clip[1].mp4`` that exists is that file)."""
    return any(ch in spec for ch in GLOB_CHARACTERS) and not Path(spec).exists()


__all__ = [
    "natural_key",
    "read_image_file",
    "FrameSource",
    "ImageFilesSource",
    "LiveSource",
    "SourceFrame",
    "VideoFileSource",
    "open_source",
    "library_stderr_hidden",
    "read_image",
    "set_library_logging",
    "to_bgr8",
]


def open_source(
    spec: str | int | Path,
    *,
    start: int = 0,
    end: int | None = None,
    step: int = 1,
    partial_images: bool = False,
) -> FrameSource:
    """Open a frame source.

    Parameters
    ----------
    spec : str, int or Path
        A video file, a folder of images, a glob pattern (``"frames/*.png"``), a camera index (``0`` or
        ``"camera:0"``) or a stream URL (``rtsp://…``, ``http://…``).
    start, end, step : int
        Frame slicing: yield frames ``start, start+step, …`` before ``end``.
    partial_images : bool
        For image folders and globs: use the decodable part of a JPEG that is cut short instead of
        skipping it (see :mod:`motionscope.sources.images`).

    Returns
    -------
    FrameSource
        A :class:`~motionscope.sources.video.VideoFileSource`, an image-files source, or a
        :class:`~motionscope.sources.live.LiveSource`; iterate it for its frames, close it (or use it
        as a context manager) to release the file or stream.

    Raises
    ------
    InputError
        When the input does not exist, cannot be opened, or holds no frames.
    OptionError
        For slicing out of range (``start`` < 0, ``step`` < 1, ``end`` <= ``start``).
    """
    slicing = {"start": start, "end": end, "step": step}
    if isinstance(spec, int):
        return LiveSource(spec, **slicing)
    text = str(spec)
    if not text.strip():
        raise InputError("no input given (an empty path)")
    if text.startswith("camera:"):
        try:
            index = int(text.split(":", 1)[1])
        except ValueError:
            raise InputError(f"bad camera spec {text!r}; use camera:N") from None
        return LiveSource(index, **slicing)
    if text.lower().startswith(STREAM_SCHEMES):
        return LiveSource(text, **slicing)
    if is_pattern(text):
        return glob_source(text, partial_images, **slicing)
    path = Path(text)
    if not path.exists():
        raise InputError(f"input not found: {text}")
    if path.is_dir():
        return folder_source(path, partial_images, **slicing)
    suffix = path.suffix.lower()
    if suffix in IMAGE_SUFFIXES:
        return ImageFilesSource([path], f"image {path}", partial_images, **slicing)
    return VideoFileSource(path, **slicing)
