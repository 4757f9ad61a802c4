"""Video encoders for ``annotated.mp4``: H.264 in MP4 through PyAV, or OpenCV's MPEG-4 Part 2 as a fallback.

Browsers play H.264 in MP4 but not MPEG-4 Part 2 (OpenCV's ``mp4v``, FourCC ``FMP4``: Chromium reports
``DEMUXER_ERROR_NO_SUPPORTED_STREAMS``), and OpenCV's pip wheels bring no H.264 encoder. PyAV (the
``video`` extra) ships FFmpeg with one, and writes the MP4 itself (no hand-made muxing). Without it the
file is still written, with OpenCV, and a one-line warning says it will not play in a browser.
"""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import cv2
import numpy as np

from ..errors import OutputError, warn

#: H.264 encoders tried in order (FFmpeg names); the first one PyAV has is used.
H264_ENCODERS = ("libx264", "libopenh264", "h264")


def _reason(exc: Exception) -> str:
    """An FFmpeg or OS error without the path PyAV appends (the message names the file already)."""
    return getattr(exc, "strerror", None) or str(exc)


def h264_encoder_name() -> str | None:
    """The first H.264 encoder PyAV offers, or None when PyAV or every H.264 encoder is missing."""
    try:
        import av
    except ImportError:
        return None
    for name in H264_ENCODERS:
        try:
            av.codec.Codec(name, "w")
        except Exception:  # noqa: BLE001 - PyAV raises different errors for unknown and decode-only codecs
            continue
        return name
    return None


class H264Mp4Encoder:
    """BGR frames -> H.264 (yuv420p) in an MP4 with the index at the front (``+faststart``), via PyAV.

    yuv420p needs even sizes, so a frame with an odd width or height gets one replicated column or row.
    """

    codec_name = "h264"

    def __init__(self, path: Path, fps: float, size: tuple[int, int], encoder: str):
        import av

        self.path = path
        w, h = size
        self.size = size
        self.padded = (w + w % 2, h + h % 2)
        try:
            self._container = av.open(str(path), mode="w", format="mp4", options={"movflags": "+faststart"})
        except (OSError, av.FFmpegError) as exc:
            raise OutputError(f"cannot open a video writer for {path}: {_reason(exc)}") from None
        try:
            self._stream = self._container.add_stream(encoder, rate=Fraction(fps).limit_denominator(1001))
        except (OSError, av.FFmpegError) as exc:
            self._container.close()
            raise OutputError(f"cannot open a video writer for {path}: {_reason(exc)}") from None
        self._stream.width, self._stream.height = self.padded
        self._stream.pix_fmt = "yuv420p"
        if encoder == "libx264":
            self._stream.options = {"preset": "veryfast", "crf": "23"}

    def write(self, frame: np.ndarray) -> None:
        import av

        if self.padded != self.size:
            w, h = self.size
            frame = cv2.copyMakeBorder(
                frame, 0, self.padded[1] - h, 0, self.padded[0] - w, cv2.BORDER_REPLICATE
            )
        try:
            for packet in self._stream.encode(av.VideoFrame.from_ndarray(frame, format="bgr24")):
                self._container.mux(packet)
        except (OSError, av.FFmpegError) as exc:
            raise OutputError(f"cannot write {self.path}: {_reason(exc)}") from None

    def close(self) -> None:
        import av

        try:
            try:
                for packet in self._stream.encode():  # flush the encoder's delayed frames
                    self._container.mux(packet)
            finally:
                # Closing writes the index and, for +faststart, rewrites the file: it can fail too.
                self._container.close()
        except (OSError, av.FFmpegError) as exc:
            raise OutputError(f"cannot write {self.path}: {_reason(exc)}") from None


class OpenCvMp4Encoder:
    """BGR frames -> MPEG-4 Part 2 (``mp4v``) in MP4 with OpenCV: plays in desktop players, not browsers."""

    codec_name = "mpeg4"

    def __init__(self, path: Path, fps: float, size: tuple[int, int]):
        self.path = path
        self._writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, size)
        if not self._writer.isOpened():
            raise OutputError(f"cannot open a video writer for {path}")

    def write(self, frame: np.ndarray) -> None:
        self._writer.write(frame)

    def close(self) -> None:
        self._writer.release()


def open_mp4_encoder(path: Path, fps: float, size: tuple[int, int]) -> H264Mp4Encoder | OpenCvMp4Encoder:
    """H.264 when PyAV has an encoder for it, else OpenCV's ``mp4v`` with a one-line warning on stderr."""
    encoder = h264_encoder_name()
    if encoder is not None:
        return H264Mp4Encoder(path, fps, size, encoder)
    warn(
        f"no H.264 encoder (pip install 'motionscope[video]' for PyAV); {path.name} "
        "is MPEG-4 Part 2, which plays in desktop players but not in browsers"
    )
    return OpenCvMp4Encoder(path, fps, size)
