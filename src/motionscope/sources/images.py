"""Image-folder and glob sources: frames are image files sorted by name (natural order)."""

from __future__ import annotations

import glob as globlib
import re
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from .base import FrameSource, SourceFrame, to_bgr8

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm", ".pnm"}


def natural_key(path: Path) -> list:
    """Sort key so that ``frame2.png`` comes before ``frame10.png``."""
    return [int(tok) if tok.isdigit() else tok.lower() for tok in re.split(r"(\d+)", path.name)]


def read_image(path: Path) -> np.ndarray:
    """Read one image file as BGR uint8, converting gray/16-bit/RGBA; InputError if unreadable."""
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError as exc:
        raise InputError(f"cannot read image {path}: {exc.strerror or exc}") from None
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise InputError(f"cannot decode image {path} (corrupt or not an image)")
    return to_bgr8(image)


class ImageFilesSource(FrameSource):
    """Frames from a list of image files; frame names are the file stems."""

    kind = "images"

    def __init__(self, files: list[Path], description: str, **slicing):
        super().__init__(**slicing)
        if not files:
            raise InputError(f"no images found in {description}")
        self.files = files
        self.description = description

    def total_frames(self) -> int:
        return len(self.files)

    def _frames(self) -> Iterator[SourceFrame]:
        stop = len(self.files) if self.end is None else min(self.end, len(self.files))
        for index in range(self.start, stop, self.step):
            path = self.files[index]
            yield SourceFrame(index=index, name=path.stem, image=read_image(path))

    def __iter__(self) -> Iterator[SourceFrame]:
        # Slicing is done in _frames so skipped files are never decoded.
        return self._frames()


def folder_source(folder: Path, **slicing) -> ImageFilesSource:
    files = sorted(
        (p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES), key=natural_key
    )
    return ImageFilesSource(files, f"folder {folder}", **slicing)


def glob_source(pattern: str, **slicing) -> ImageFilesSource:
    files = sorted(
        (Path(p) for p in globlib.glob(pattern) if Path(p).suffix.lower() in IMAGE_SUFFIXES), key=natural_key
    )
    return ImageFilesSource(files, f"pattern {pattern!r}", **slicing)
