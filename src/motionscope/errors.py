"""Errors the command line turns into one clear line on stderr and a non-zero exit, and warnings.

Warnings go through :func:`warn`: one ``motionscope: warning: ...`` line on stderr, or, with
``--json-progress`` (:func:`set_json_messages`), one JSON object per line like the progress events.
"""

import json
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

_json_messages = False


def set_json_messages(on: bool) -> None:
    """Write warnings (and the command line's final error) as JSON lines on stderr."""
    global _json_messages
    _json_messages = bool(on)


def json_messages() -> bool:
    """Whether warnings and errors are written as JSON lines (``--json-progress``)."""
    return _json_messages


def warn(message: str) -> None:
    """One warning on stderr: ``motionscope: warning: <message>``, or ``{"event": "warning", ...}``."""
    if _json_messages:
        print(json.dumps({"event": "warning", "message": message}), file=sys.stderr, flush=True)
    else:
        print(f"motionscope: warning: {message}", file=sys.stderr)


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


@contextmanager
def interrupts_deferred(drop: bool = False) -> Iterator[None]:
    """Hold Ctrl-C and SIGTERM back until the block is done, then deliver them as they would have been.

    Writing one frame's files (its mask, its frames of the annotated video, then its record) is then
    all or nothing: an interrupt in the middle had left a mask without a record, and one inside the
    video encoder's muxing lost a packet of an earlier frame. With ``drop`` the held signals are
    dropped instead (the clean-up of a run that is already ending by an interrupt: a second Ctrl-C
    had cut the summary's writing short). Only in the main thread (where Python delivers signals),
    and a signal that is ignored stays ignored.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    saved = {}
    for number in (signal.SIGINT, signal.SIGTERM):
        handler = signal.getsignal(number)
        if handler in (signal.SIG_IGN, None):
            continue
        saved[number] = handler
        signal.signal(number, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        for number, handler in saved.items():
            signal.signal(number, handler)
        if caught and not drop:
            signal.raise_signal(caught[0])  # its own handler now: KeyboardInterrupt, Terminated, exit
