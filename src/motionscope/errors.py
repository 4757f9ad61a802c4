"""Errors the command line turns into one clear line on stderr and a non-zero exit, and warnings.

Warnings go through :func:`warn`: one ``motionscope: warning: ...`` line on stderr, or, with
``--json-progress`` (:func:`set_json_messages`), one JSON object per line like the progress events.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_json_messages = False


def set_json_messages(on: bool) -> None:
    """Write warnings (and the command line's final error) as JSON lines on stderr."""
    global _json_messages
    _json_messages = bool(on)


def json_messages() -> bool:
    """Whether warnings and errors are written as JSON lines (``--json-progress``)."""
    return _json_messages


_warning_source: str | None = None

_stderr_lock = threading.Lock()
_stderr_gone = False


def write_stderr(text: str) -> None:
    """Write ``text`` to stderr in one piece, one writer at a time, and never fail.

    Every message and progress event goes through here: a stream reader's warning written beside a
    frame event came out as two JSON objects on one line, and a reader of stderr that went away
    (``2>&1 | head -1``) ended the run with a BrokenPipeError and no ``summary.json``. Once the pipe
    is broken nothing more is written to it (:func:`stderr_gone`; the command line then quiets the
    descriptor itself) and the run goes on. Without a stderr at all (``sys.stderr`` None, as under
    pythonw) nothing is written.
    """
    global _stderr_gone
    with _stderr_lock:
        stream = sys.stderr
        if _stderr_gone or stream is None:
            return
        try:
            stream.write(text)
            stream.flush()
        except BrokenPipeError:
            _stderr_gone = True
        except (OSError, ValueError):  # a full or closed stream: this message is lost, not the run
            pass


def stderr_gone() -> bool:
    """Whether stderr's reader went away during this process (a pipe closed early)."""
    return _stderr_gone


@contextmanager
def warnings_about(source: str):
    """Within it, each :func:`warn` names ``source`` first (a batch worker's input: the workers'
    warnings come interleaved on one stderr)."""
    global _warning_source
    before, _warning_source = _warning_source, source
    try:
        yield
    finally:
        _warning_source = before


def warn(message: str) -> None:
    """One warning on stderr: ``motionscope: warning: <message>``, or ``{"event": "warning", ...}``."""
    if _warning_source is not None:
        message = f"{_warning_source}: {message}"
    if _json_messages:
        write_stderr(json.dumps({"event": "warning", "message": message}) + "\n")
    else:
        write_stderr(f"motionscope: warning: {message}\n")


class MotionscopeError(Exception):
    """Base class: anything the user can fix (bad input, bad option, unwritable output)."""

    exit_code = 2


class InputError(MotionscopeError):
    """The input (video, folder, results file, ground truth) is missing, unreadable or malformed."""


class OptionError(MotionscopeError):
    """An option value is out of range or unknown."""


class OutputError(MotionscopeError):
    """The output location cannot be written."""

    exit_code = 3


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during a run, saying where the results written until then were kept.

    A ``KeyboardInterrupt``, so code that handles Ctrl-C keeps working.

    Attributes
    ----------
    kept : str or None
        The folder holding the results written so far (None: nothing was written).
    frames : int
        Frames whose results were written.
    """

    def __init__(self, kept: str | None = None, frames: int = 0):
        super().__init__(kept)
        self.kept = kept
        self.frames = frames


class Terminated(KeyboardInterrupt):
    """SIGTERM (``kill``, ``timeout``, docker stop, a batch scheduler), handled exactly as Ctrl-C.

    Raised by the command line's signal handler, so every path that keeps results on Ctrl-C keeps
    them on SIGTERM too; the process then exits with 143 (128 + 15) instead of 130.
    """


class InterruptGuard:
    """Ctrl-C and SIGTERM, held back inside :meth:`hold` blocks and delivered as they would have been
    after each: installed once for a run (:meth:`~motionscope.engine.Engine.run_into`), so that
    holding them for a frame costs a flag, not four handler swaps (25 us a frame).

    Writing one frame's files (its mask, its frames of the annotated video, then its record) is then
    all or nothing: an interrupt in the middle had left a mask without a record, and one inside the
    video encoder's muxing lost a packet of an earlier frame. Only in the main thread (where Python
    delivers signals); a signal that is ignored stays ignored; outside a hold a signal goes straight
    to its own handler.
    """

    def __init__(self) -> None:
        self._saved: dict[int, Any] = {}
        self._holding = False
        self._caught: list[int] = []

    def __enter__(self) -> InterruptGuard:
        if threading.current_thread() is threading.main_thread():
            for number in (signal.SIGINT, signal.SIGTERM):
                handler = signal.getsignal(number)
                if handler not in (signal.SIG_IGN, None):
                    self._saved[number] = handler
                    signal.signal(number, self._on_signal)
        return self

    def __exit__(self, *exc: object) -> None:
        for number, handler in self._saved.items():
            signal.signal(number, handler)
        self._saved = {}

    def _on_signal(self, signum: int, frame: Any) -> None:
        if self._holding:
            self._caught.append(signum)
        else:
            self._deliver(signum, frame)

    def _deliver(self, signum: int, frame: Any) -> None:
        handler = self._saved.get(signum, signal.SIG_DFL)
        if callable(handler):  # KeyboardInterrupt, Terminated: raised here, in the main thread
            handler(signum, frame)
        else:  # the default action (end the process) is the handler's own
            signal.signal(signum, handler)
            signal.raise_signal(signum)

    @contextmanager
    def hold(self, drop: bool = False) -> Iterator[None]:
        """Hold the signals for the block; deliver the first one after it, or with ``drop`` forget
        them (the clean-up of a run already ending by an interrupt: a second Ctrl-C had cut the
        summary's writing short)."""
        self._holding, self._caught = True, []
        try:
            yield
        finally:
            self._holding = False
            caught, self._caught = self._caught, []
            if caught and not drop:
                self._deliver(caught[0], None)


@contextmanager
def interrupts_deferred(drop: bool = False) -> Iterator[None]:
    """:meth:`InterruptGuard.hold` for one block (a guard of its own, installed for it)."""
    with InterruptGuard() as guard, guard.hold(drop):
        yield
