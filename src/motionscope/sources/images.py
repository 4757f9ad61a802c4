"""Image-folder and glob sources: frames are image files sorted by name (natural order).

An image that cannot be read (empty, junk, cut short) is skipped and named, as an undecodable video
frame is: it is listed in ``skipped_frames`` and ``warnings`` and the run goes on. The run fails only
when more than :data:`MAX_UNREADABLE_FRACTION` of the images in the requested range cannot be read
(checked as it goes, so a folder of junk fails at once). A JPEG cut short before its end marker is
skipped unless ``partial_images=True`` (``detect --partial-images``): then whatever part of it decodes
is used, the rest grey, with a warning.
"""

from __future__ import annotations

import glob as globlib
import re
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from .base import FrameSource, SourceFrame, library_stderr_hidden, range_error, to_bgr8

#: A folder run fails when more than this share of the images in its range is unreadable. Chosen so that
#: a few broken files among many are survivable while a folder of mostly broken files is an error.
MAX_UNREADABLE_FRACTION = 0.25

IMAGE_SUFFIXES = {".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff", ".webp", ".pgm", ".ppm", ".pnm"}


def natural_key(path: Path | str) -> list:
    """Sort key of a file (or its name) so that ``frame2.png`` comes before ``frame10.png``, letters
    whatever their case.

    The split's odd tokens are the runs of decimal digits; every other character, a ``²`` too,
    is text (``str.isdigit`` took ``²`` for a number, and ``int`` refused it).
    """
    name = path if isinstance(path, str) else path.name
    return [int(tok) if i % 2 else tok.lower() for i, tok in enumerate(re.split(r"(\d+)", name))]


class UnreadableImage(InputError):
    """One image file cannot be used; ``reason`` says why in a few words (for the summary)."""

    def __init__(self, path: Path, reason: str):
        super().__init__(f"cannot decode image {path} ({reason})")
        self.path, self.reason = path, reason


def is_cut_short_jpeg(data: np.ndarray) -> bool:
    """True for JPEG bytes (``FF D8``) that do not end with the end-of-image marker (``FF D9``)."""
    if data.size < 4 or data[0] != 0xFF or data[1] != 0xD8:
        return False
    tail = np.trim_zeros(data[-64:], "b")  # some writers pad the file with zero bytes
    return not (tail.size >= 2 and tail[-2] == 0xFF and tail[-1] == 0xD9)


def read_image_file(path: Path | str, flags: int = cv2.IMREAD_COLOR) -> np.ndarray | None:
    """What ``cv2.imread(path, flags)`` gives, the file read by Python: OpenCV's own file reading
    crashed the process on a name that is not valid UTF-8. ``None`` where it cannot be read."""
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError:
        return None
    return cv2.imdecode(data, flags) if data.size else None


def read_image(path: Path, partial_images: bool = False) -> np.ndarray:
    """Read one image file as BGR uint8, converting gray/16-bit/RGBA.

    See :func:`read_image_checked` for the parameters; this returns the image only.
    """
    return read_image_checked(path, partial_images)[0]


def read_image_checked(path: Path, partial_images: bool = False) -> tuple[np.ndarray, bool]:
    """Read one image file as BGR uint8; also say whether it was a cut-short JPEG used in part.

    Parameters
    ----------
    path : Path
        The image file.
    partial_images : bool
        Use the part of a cut-short JPEG that decodes (the missing rows come out grey) instead of
        rejecting it. Whether OpenCV decodes such a file at all depends on its version, so the choice is
        made here, from the bytes, and not left to the decoder.

    Returns
    -------
    image : ndarray
        ``(H, W, 3)`` uint8 BGR.
    partial : bool
        True when only part of a cut-short JPEG decoded (only with ``partial_images``).

    Raises
    ------
    UnreadableImage
        When the file is empty, cannot be read, is not an image, or is a cut-short JPEG and
        ``partial_images`` is False.
    """
    try:
        data = np.fromfile(str(path), dtype=np.uint8)
    except OSError as exc:
        raise UnreadableImage(path, f"cannot read: {exc.strerror or exc}") from None
    if not data.size:
        raise UnreadableImage(path, "empty file")
    partial = is_cut_short_jpeg(data)
    if partial:
        if not partial_images:
            raise UnreadableImage(path, "JPEG cut short; --partial-images uses the part that decodes")
        # libjpeg decodes what is there once the end marker is present; it says so on stderr itself.
        with library_stderr_hidden():
            image = cv2.imdecode(np.concatenate([data, np.uint8([0xFF, 0xD9])]), DECODE_FLAGS)
    else:
        image = cv2.imdecode(data, DECODE_FLAGS)
    if image is None:
        raise UnreadableImage(path, "corrupt or not an image")
    return to_bgr8(image), partial


#: Any depth (16-bit kept) and colour, turned upright by the EXIF orientation (a phone's portrait
#: photo was read sideways with IMREAD_UNCHANGED, which ignores it); alpha is dropped by to_bgr8 anyway.
DECODE_FLAGS = cv2.IMREAD_ANYDEPTH | cv2.IMREAD_ANYCOLOR


class ImageFilesSource(FrameSource):
    """Frames from a list of image files; frame names are the file stems.

    Unreadable files are skipped: their indices go to ``skipped_frames``, their names and reasons to
    ``unreadable`` and a warning each. :class:`~motionscope.errors.InputError` ends the run once more
    than :data:`MAX_UNREADABLE_FRACTION` of the files in the range are unreadable.
    """

    kind = "images"

    def __init__(self, files: list[Path], description: str, partial_images: bool = False, **slicing):
        super().__init__(**slicing)
        if not files:
            raise InputError(f"no images found in {description}")
        seen: dict[str, Path] = {}
        for path in files:  # frames are named by their stems: one name, one mask and one map
            other = seen.setdefault(path.stem, path)
            if other is not path:
                raise InputError(
                    f"{description}: {other.name} and {path.name} have the same name, so their results "
                    "would be written to one file; rename one"
                )
        self.files = files
        self.description = description
        self.partial_images = partial_images
        #: (file name, reason) of each image skipped so far, in order
        self.unreadable: list[tuple[str, str]] = []

    def total_frames(self) -> int:
        return len(self.files)

    def _wanted(self) -> tuple[range, int]:
        """The indices of the files in the range, and how many of them may be unreadable."""
        stop = len(self.files) if self.end is None else min(self.end, len(self.files))
        wanted = range(self.start, stop, self.step)
        return wanted, int(MAX_UNREADABLE_FRACTION * len(wanted))

    def _frames(self) -> Iterator[SourceFrame]:
        if self.start >= len(self.files):
            raise range_error(self.description, self.start, len(self.files))
        wanted, limit = self._wanted()
        for index in wanted:
            path = self.files[index]
            try:
                image, partial = read_image_checked(path, self.partial_images)
            except UnreadableImage as exc:
                self.skipped_frames.append(index)
                self.unreadable.append((path.name, exc.reason))
                if len(self.unreadable) > limit:
                    names = ", ".join(name for name, _ in self.unreadable)
                    raise InputError(
                        f"{self.description}: cannot decode images {names} ({len(self.unreadable)} of "
                        f"{len(wanted)} in the requested range; a run stops when more than "
                        f"{MAX_UNREADABLE_FRACTION:.0%} are unreadable)"
                    ) from None
                self.warn(f"skipped {path} ({exc.reason})")
                continue
            if partial:
                self.warn(f"{path}: JPEG cut short, used the part that decodes (--partial-images)")
            yield SourceFrame(index=index, name=path.stem, image=image)
        if len(self.unreadable) > 1:  # one is named by its own warning already
            names = ", ".join(name for name, _ in self.unreadable)
            self.warn(f"{self.description}: skipped {len(self.unreadable)} unreadable image(s): {names}")

    def _iterate(self) -> Iterator[SourceFrame]:
        # Slicing is done in _frames so skipped files are never decoded.
        return self._frames()


def is_frame_file(path: Path) -> bool:
    """An image file that is a frame: not a hidden one (macOS's ``._name.jpg`` resource forks,
    editors' ``.name.png`` temporaries), as the shell's ``*`` and :func:`glob.glob` leave them out."""
    return not path.name.startswith(".") and path.suffix.lower() in IMAGE_SUFFIXES and path.is_file()


def folder_source(folder: Path, partial_images: bool = False, **slicing) -> ImageFilesSource:
    files = sorted((p for p in folder.iterdir() if is_frame_file(p)), key=natural_key)
    return ImageFilesSource(files, f"folder {folder}", partial_images, **slicing)


def glob_source(pattern: str, partial_images: bool = False, **slicing) -> ImageFilesSource:
    matches = globlib.glob(pattern)
    if not matches:  # ("no images found in pattern '*.mp4'" read as if videos were not taken)
        raise InputError(f"no file matches the pattern {pattern!r}")
    files = sorted((Path(p) for p in matches if Path(p).suffix.lower() in IMAGE_SUFFIXES), key=natural_key)
    return ImageFilesSource(files, f"pattern {pattern!r}", partial_images, **slicing)
