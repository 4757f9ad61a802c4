"""Errors the command line turns into one clear line on stderr and a non-zero exit."""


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
