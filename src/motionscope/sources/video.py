"""Video-file source (OpenCV's VideoCapture, FFmpeg back end); cameras and streams are in :mod:`.live`."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import cv2

from ..errors import InputError
from .base import FrameSource, SourceFrame, range_error, to_bgr8

# How many consecutive undecodable frames we step over before deciding the file ends there.
MAX_CORRUPT_RUN = 25

#: Suffixes of FFmpeg's text ("tty") reader, which opens a text file as a video of its text drawn in
#: white on black: such a file is not footage.
TEXT_SUFFIXES = frozenset({".txt", ".ans", ".art", ".asc", ".diz", ".ice", ".nfo", ".vt"})


def frame_name(index: int) -> str:
    return f"{index:05d}"


class VideoFileSource(FrameSource):
    """Frames decoded one at a time from a video file.

    Frames before ``start`` and between steps are grabbed but not decoded. Undecodable frames in the
    middle of a file are skipped and reported (``skipped_frames``); a file that stops decoding before the
    frame count in its header ends with a warning, keeping every frame decoded so far.
    """

    kind = "video"

    def __init__(self, path: Path, **slicing):
        super().__init__(**slicing)
        self.path = path
        if Path(path).suffix.lower() in TEXT_SUFFIXES:
            raise InputError(f"cannot open video {path} (a text file, not a video)")
        self._cap = cv2.VideoCapture(str(path), cv2.CAP_FFMPEG)
        if not self._cap.isOpened():
            raise InputError(f"cannot open video {path} (unreadable, corrupt or unsupported format)")
        fps = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if fps and fps > 0 else None
        count = int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)
        self._count = count if count > 0 else None
        self._read_from = False  # whether a pass over the frames has begun (a second one reopens)

    def total_frames(self) -> int | None:
        return self._count

    def count_frames(self, limit: int) -> int | None:
        """Frames the file has, up to ``limit``, by grabbing them (the header's count is FFmpeg's
        estimate for some containers); a second capture, so the run's own is untouched."""
        probe = cv2.VideoCapture(str(self.path), cv2.CAP_FFMPEG)
        try:
            if not probe.isOpened():
                return None
            count = 0
            while count < limit and probe.grab():
                count += 1
            return count
        finally:
            probe.release()

    def _frames(self) -> Iterator[SourceFrame]:
        if self._read_from:  # read again from the first frame, as a folder is
            self._cap.release()
            self._cap = cv2.VideoCapture(str(self.path), cv2.CAP_FFMPEG)
            if not self._cap.isOpened():
                raise InputError(f"cannot open video {self.path} again (moved or deleted?)")
        self._read_from = True
        cap = self._cap
        index = 0
        corrupt_run = 0
        decoded_any = False
        readable = 0  # frames read or grabbed successfully, wanted or not
        while self.end is None or index < self.end:
            wanted = index >= self.start and (index - self.start) % self.step == 0
            if wanted:
                ok, image = cap.read()
            else:
                ok, image = cap.grab(), None
            if not ok:
                if self._count is not None and index < self._count - 1 and corrupt_run < MAX_CORRUPT_RUN:
                    # Possibly a damaged frame mid-file: note it and try the next one.
                    corrupt_run += 1
                    if wanted:
                        self.skipped_frames.append(index)
                    index += 1
                    continue
                break
            if corrupt_run and readable:  # (frames before --start count: they were read too)
                self.warn(f"{self.path}: skipped {corrupt_run} undecodable frame(s) before frame {index}")
            elif corrupt_run:
                self.warn(f"{self.path}: could not decode the first {corrupt_run} frame(s)")
            corrupt_run = 0
            readable += 1
            if wanted:
                decoded_any = True
                yield SourceFrame(index=index, name=frame_name(index), image=to_bgr8(image))
            index += 1
        if corrupt_run:
            # Trailing frames we never decoded are not "skipped", the file simply ends there.
            self.skipped_frames = [i for i in self.skipped_frames if i < index - corrupt_run]
        if not decoded_any and readable and index - corrupt_run <= self.start:
            # The file decodes; the range simply starts after its last frame.
            raise range_error(str(self.path), self.start, index - corrupt_run)
        if not decoded_any and (self.end is None or self.start < self.end):
            raise InputError(
                f"cannot decode any frame of {self.path} in the requested range (corrupt, truncated or empty video)"
            )
        # One frame short counts too: a damaged MJPG chunk is dropped by the decoder without a word,
        # and every later frame then carries the index of the one after it.
        ended = index - corrupt_run
        if self._count is not None and ended < min(self._count, self.end or self._count):
            self.warn(
                f"{self.path}: video ended at frame {ended} but its header says {self._count} frames "
                "(truncated, or frames the decoder dropped: then later frames' indices are off by the "
                "difference)"
            )

    def _iterate(self) -> Iterator[SourceFrame]:
        return self._frames()

    def close(self) -> None:
        self._cap.release()
