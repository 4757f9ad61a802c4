"""Cameras and network streams (RTSP, HTTP MJPEG, ...) read live, newest frame first.

A live source cannot be paused: if the pipeline is slower than the stream, reading frames one by one
would fall further and further behind (OpenCV and the network stack buffer everything). So a reader
thread reads the stream as fast as it arrives and keeps only the newest frame; the pipeline takes
whatever is newest when it is ready. Frames overwritten before the pipeline took them are *dropped*
and counted (:attr:`LiveSource.dropped_frames`). Frame indices count every frame read from the
stream, so a dropped frame shows as a gap in the indices.

A connection that breaks in the middle of a frame leaves a torn frame (the top decoded, the rest
grey). For MJPEG streams the reader therefore takes the JPEG bytes from FFmpeg undecoded and decodes
them itself, after checking the JPEG end marker: a torn frame is skipped and counted
(``skipped_frames``, with a warning), never passed on. Other codecs are decoded by FFmpeg as before.

When the stream breaks the reader reconnects with exponential back-off; after ``reconnect``
consecutive failed attempts the source ends, keeping everything read so far. :meth:`LiveSource.close`
(also called by the pipeline after Ctrl-C) stops the reader thread.
"""

from __future__ import annotations

import atexit
import contextlib
import threading
import weakref
from collections import deque
from collections.abc import Iterator

import cv2

from ..errors import InputError
from .base import FrameSource, SourceFrame, to_bgr8
from .images import is_cut_short_jpeg
from .video import frame_name

#: How long OpenCV's FFmpeg back end may wait to open a stream / for the next packet. Bounded so that
#: a silent server cannot block the reader thread (and so shutdown) for long.
OPEN_TIMEOUT_MS = 5000
READ_TIMEOUT_MS = 5000
#: Frames a connection must deliver before the reconnection tries count from 0 again.
MIN_FRAMES_PER_CONNECTION = 2
#: Defaults for reconnecting after the stream breaks (attempts, first wait in seconds, longest wait).
DEFAULT_RECONNECT = 5
DEFAULT_BACKOFF_S = 0.5
DEFAULT_MAX_BACKOFF_S = 8.0


#: Live sources whose reader thread was started (weakly: a closed, forgotten source drops out).
_READERS: weakref.WeakSet[LiveSource] = weakref.WeakSet()


@atexit.register
def _stop_all_readers() -> None:
    """At interpreter exit, stop every reader and wait for it: a daemon thread still inside an
    FFmpeg read when the interpreter tears down aborted the process ("exception not rethrown"),
    as when a script ends with a stream it never closed."""
    for source in list(_READERS):
        source._stop_reader()


def _open_capture(target: int | str) -> cv2.VideoCapture | None:
    """Open a camera index or stream URL; ``None`` when it cannot be opened."""
    # OpenCV logs a WARN line per back end it tries; the failure is reported once, as an InputError.
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    try:
        if isinstance(target, int):
            cap = cv2.VideoCapture(target)
        else:
            timeouts = [
                cv2.CAP_PROP_OPEN_TIMEOUT_MSEC,
                OPEN_TIMEOUT_MS,
                cv2.CAP_PROP_READ_TIMEOUT_MSEC,
                READ_TIMEOUT_MS,
            ]
            cap = cv2.VideoCapture(target, cv2.CAP_FFMPEG, timeouts)
    finally:
        cv2.utils.logging.setLogLevel(level)
    if not cap.isOpened():
        cap.release()
        return None
    return cap


class LiveSource(FrameSource):
    """A camera index or a network stream, read by a background thread that keeps the newest frame.

    Parameters
    ----------
    target : int or str
        Camera number (``0``) or stream URL (``rtsp://…``, ``http://…``).
    reconnect : int, optional
        Consecutive reconnection attempts before giving up when the stream breaks (0 = none;
        default :data:`DEFAULT_RECONNECT`).
    backoff_s : float, optional
        Wait before the first reconnection attempt, doubled after each failed one (default
        :data:`DEFAULT_BACKOFF_S`).
    max_backoff_s : float, optional
        Upper bound on the wait between attempts (default :data:`DEFAULT_MAX_BACKOFF_S`).
    drop_frames : bool
        True (default): keep only the newest frame, dropping older unprocessed ones, so results stay
        current. False: queue every frame (memory grows if the pipeline is slower than the stream;
        meant for recorded streams whose every frame matters).
    **slicing
        ``start``, ``end``, ``step``: slicing on the stream's frame index (applied by the reader,
        before dropping).

    Attributes
    ----------
    dropped_frames : int
        Frames read from the stream but overwritten by a newer one before the pipeline took them.
    reconnects : int
        Successful reconnections after the stream broke.

    Raises
    ------
    InputError
        When the camera or stream cannot be opened at all.
    """

    kind = "live"

    def __init__(
        self,
        target: int | str,
        reconnect: int | None = None,
        backoff_s: float | None = None,
        max_backoff_s: float | None = None,
        drop_frames: bool = True,
        **slicing,
    ):
        super().__init__(**slicing)
        if isinstance(target, int) and target < 0:  # (OpenCV's V4L2 back end crashes on one)
            raise InputError(f"camera index must be 0 or more, got {target}")
        if isinstance(target, int) and target > 2**31 - 1:  # (OpenCV's own error, an internal one)
            raise InputError(f"no camera {target}: an index is at most {2**31 - 1}")
        self.target = target
        self.reconnect = DEFAULT_RECONNECT if reconnect is None else reconnect
        self.backoff_s = DEFAULT_BACKOFF_S if backoff_s is None else backoff_s
        self.max_backoff_s = DEFAULT_MAX_BACKOFF_S if max_backoff_s is None else max_backoff_s
        self.drop_frames = drop_frames
        self.dropped_frames = 0
        self.reconnects = 0
        self._cap = _open_capture(target)
        if self._cap is None:
            raise InputError(f"cannot open {'camera' if isinstance(target, int) else 'stream'} {target}")
        self._raw_mjpeg = self._take_raw_mjpeg(self._cap)
        # A recorded file served over the network (http://.../clip.avi) has a frame count; a live
        # stream has none. The file is read once: a reconnect would replay it from its start (it
        # was read for ever, a "break" at each end).
        count = self._cap.get(cv2.CAP_PROP_FRAME_COUNT) if not isinstance(target, int) else 0
        self.recorded_frames = int(count) if count and count > 0 else 0
        fps = self._cap.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps) if fps and fps > 0 else None
        self._pending: deque[SourceFrame] = deque()  # newest last; at most one when dropping
        self._ended = False
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._reader_done = threading.Event()  # set by the reader as its very last step
        self._thread: threading.Thread | None = None
        self._reported_drops = False

    # -- reader thread -------------------------------------------------------------------------------

    def _take_raw_mjpeg(self, cap: cv2.VideoCapture) -> bool:
        """For an MJPEG network stream, ask FFmpeg for the JPEG bytes instead of decoded images."""
        if isinstance(self.target, int):
            return False  # a camera driver hands over whole frames
        fourcc = int(cap.get(cv2.CAP_PROP_FOURCC)).to_bytes(4, "little")
        return fourcc == b"MJPG" and bool(cap.set(cv2.CAP_PROP_FORMAT, -1))

    def _read(self) -> tuple[bool, object]:
        """One frame from the stream: ``(True, image)``, ``(True, None)`` for a torn or undecodable
        frame (skipped), or ``(False, None)`` when the stream broke or ended."""
        if self._cap is None:
            return False, None
        ok, data = self._cap.read()
        if not ok or data is None:
            return False, None
        if not self._raw_mjpeg:
            return True, data
        data = data.reshape(-1)
        if is_cut_short_jpeg(data):
            return True, None
        return True, cv2.imdecode(data, cv2.IMREAD_COLOR)

    def _publish(self, frame: SourceFrame) -> None:
        with self._cond:
            if self.drop_frames and self._pending:
                self.dropped_frames += len(self._pending)
                self._pending.clear()
            self._pending.append(frame)
            self._cond.notify()

    def _reopen(self, attempts: int) -> int | None:
        """Reconnect with back-off after ``attempts`` earlier tries since the last frame was read.

        Returns the number of tries made so far once reconnected, or ``None`` when all ``reconnect``
        tries failed or the source was closed meanwhile. The count only restarts when a frame arrives,
        so a server that accepts connections but sends nothing cannot keep the reader busy forever.
        """
        if self._cap is not None:
            self._cap.release()
            self._cap = None
        while attempts < self.reconnect:
            attempts += 1
            delay = min(self.max_backoff_s, self.backoff_s * 2 ** (attempts - 1))
            self.warn(
                f"{self.target}: stream broke, reconnecting in {delay:.1f} s ({attempts}/{self.reconnect})"
            )
            if self._stop.wait(delay):  # closed while waiting
                return None
            self._cap = _open_capture(self.target)
            if self._cap is not None:
                self._raw_mjpeg = self._take_raw_mjpeg(self._cap)
                self.reconnects += 1
                return attempts
        return None

    def _read_loop(self) -> None:
        index = 0
        attempts = 0  # reconnection tries since a connection last kept delivering frames
        delivered = 0  # frames of the current connection
        try:
            while not self._stop.is_set():
                if self.end is not None and index >= self.end:
                    return
                ok, image = self._read()
                if self._stop.is_set():
                    return
                if ok and image is None:
                    # A torn frame (the connection broke inside it) or undecodable bytes: never passed on.
                    if index >= self.start and (index - self.start) % self.step == 0:
                        self.skipped_frames.append(index)
                    self.warn(f"{self.target}: skipped frame {index} (cut short or undecodable)")
                    index += 1
                    continue
                if not ok and self.recorded_frames:
                    if index < self.recorded_frames - 1 and not self._stop.is_set():
                        self.warn(
                            f"{self.target}: the recorded video broke off at frame {index} of "
                            f"{self.recorded_frames}; not reconnected (it would play again from its start)"
                        )
                    return
                if not ok:
                    tried = self._reopen(attempts)
                    if tried is None:
                        if index and not self._stop.is_set():
                            failed = f": {self.reconnect} reconnection(s) failed" if self.reconnect else ""
                            self.warn(f"{self.target}: stream ended after {index} frames{failed}")
                        return
                    attempts, delivered = tried, 0
                    continue
                delivered += 1
                if delivered >= MIN_FRAMES_PER_CONNECTION:
                    # Only a connection that keeps delivering ends the count: a server that sends
                    # one frame a connection (a snapshot URL) would be reconnected to for ever.
                    if attempts:
                        self.warn(f"{self.target}: reconnected, frames arriving again from frame {index}")
                    attempts = 0
                if index >= self.start and (index - self.start) % self.step == 0:
                    self._publish(SourceFrame(index=index, name=frame_name(index), image=to_bgr8(image)))
                index += 1
        except Exception as exc:  # noqa: BLE001 - a reader crash must end the source, not hang it
            self.warn(f"{self.target}: reading failed: {exc}")
        finally:
            # The reader releases the capture it reads from: released from another thread while a
            # read was under way (a second Ctrl-C cut the join short) FFmpeg crashed.
            if self._cap is not None:
                self._cap.release()
                self._cap = None
            with self._cond:
                self._ended = True
                self._cond.notify_all()
            self._reader_done.set()

    # -- consumer side -------------------------------------------------------------------------------

    def _take(self) -> SourceFrame | None:
        """Block until a frame is available (``None``: the stream ended or the source was closed)."""
        with self._cond:
            # A timed wait keeps Ctrl-C responsive in the main thread.
            while not self._pending and not self._ended and not self._stop.is_set():
                self._cond.wait(0.2)
            if self._pending:
                return self._pending.popleft()
            return None

    def _frames(self) -> Iterator[SourceFrame]:
        if self._thread is not None:
            raise InputError(f"{self.target}: a live source can be iterated only once")
        self._thread = threading.Thread(target=self._read_loop, name="motionscope-live-reader", daemon=True)
        self._thread.start()
        _READERS.add(self)
        try:
            while (frame := self._take()) is not None:
                yield frame
        finally:
            self._stop_reader()

    def _stop_reader(self) -> None:
        self._stop.set()
        with self._cond:
            self._cond.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            # A read blocks for at most READ_TIMEOUT_MS. A second Ctrl-C while waiting cuts the wait
            # short, not the clean-up (the reader ends and releases the capture by itself, and the
            # interpreter waits for it at exit: _stop_all_readers). Waited for on an Event, not by
            # Thread.join: a join cut short by a signal leaves the thread looking ended on Python
            # 3.11, so the exit's wait returned at once and the reader, still inside FFmpeg, aborted
            # the interpreter's teardown.
            with contextlib.suppress(KeyboardInterrupt):
                if self._reader_done.wait(timeout=READ_TIMEOUT_MS / 1000 + 1):
                    self._thread.join(timeout=1.0)

    def close(self) -> None:
        """Stop the reader thread (it releases the capture) and report dropped frames (once)."""
        self._stop_reader()
        if self._thread is None and self._cap is not None:  # never read: nobody else will release it
            self._cap.release()
            self._cap = None
        if self.dropped_frames and not self._reported_drops:
            self._reported_drops = True
            self.warn(
                f"{self.target}: dropped {self.dropped_frames} frame(s) because processing was slower "
                "than the stream"
            )
