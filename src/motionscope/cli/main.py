"""``motionscope`` command line: one sub-command per verb, each in its own module here.

Every user-fixable problem is a :class:`~motionscope.errors.MotionscopeError`; it is printed as one line
on stderr and the process exits non-zero, never with a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import signal
import sys
import threading

from .. import __version__
from ..errors import (
    Interrupted,
    MotionscopeError,
    Terminated,
    json_messages,
    set_json_messages,
    stderr_gone,
    write_stderr,
)
from ..sources import set_library_logging

VERBOSE_HELP = "also show OpenCV's and FFmpeg's own messages, and the traceback of an internal error"
VERBOSE_FLAGS = {"-v", "--verbose"}

# verb -> module under motionscope.cli; each module has register(subparsers).
VERBS = ["detect", "demo", "eval", "bench", "scene", "export", "report", "batch"]


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad options as one line and exit code 2 (its default is usage + 2)."""

    def error(self, message: str):  # noqa: D102
        if json_messages():  # --json-progress was on the command line: the bad option as a JSON event
            self.exit(2, json.dumps({"event": "error", "message": message, "exit_code": 2}) + "\n")
        self.exit(2, f"motionscope: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="motionscope", description="Find and name moving objects in video from a moving camera."
    )
    parser.add_argument("--version", action="version", version=f"motionscope {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help=VERBOSE_HELP)
    sub = parser.add_subparsers(dest="verb", metavar="VERB", parser_class=_Parser)
    for verb in VERBS:
        importlib.import_module(f"motionscope.cli.{verb}").register(sub)
    for verb_parser in sub.choices.values():
        # Also accepted after the verb; SUPPRESS keeps a --verbose given before it.
        verb_parser.add_argument(
            "-v", "--verbose", action="store_true", default=argparse.SUPPRESS, help=VERBOSE_HELP
        )
    return parser


def by_sigterm(exc: BaseException) -> bool:
    """Whether an interrupt came from SIGTERM (:class:`Terminated`, or an interrupt raised from one)."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, Terminated):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def interrupted_message(exc: KeyboardInterrupt) -> str:
    """The one line for Ctrl-C or SIGTERM: what was kept, only when something was."""
    what = "terminated" if by_sigterm(exc) else "interrupted"
    if isinstance(exc, Interrupted) and exc.kept is not None:
        return f"{what}; the results of {exc.frames} frame(s) written so far are kept in {exc.kept}"
    return what


def _raise_terminated(signum, frame) -> None:
    raise Terminated


def main(argv: list[str] | None = None) -> int:
    # SIGTERM takes Ctrl-C's path (results kept, summary written), in the main thread only (where
    # Python delivers signals); the previous handler is back when main() returns (the default one
    # where the earlier handler was not Python's: signal() then says None).
    installed, previous = False, None
    if threading.current_thread() is threading.main_thread():
        previous, installed = signal.signal(signal.SIGTERM, _raise_terminated), True
    json_before = json_messages()
    try:
        return _main(argv)
    finally:
        set_json_messages(json_before)
        if installed:
            signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)
        if argv is None and stderr_gone():
            # The process's own command line, its stderr's reader gone: the interpreter's last
            # flush of what could not be written goes to the null device, not to a traceback.
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, 2)
            os.close(null)


def print_error(message: str, exit_code: int, event: str = "error") -> None:
    """The run's one closing line on stderr: ``motionscope: error: <message>`` (``motionscope:
    <message>`` for another ``event``), or with ``--json-progress`` a JSON event with the message
    alone."""
    if json_messages():
        write_stderr(json.dumps({"event": event, "message": message, "exit_code": exit_code}) + "\n")
    else:
        write_stderr(
            (f"motionscope: error: {message}" if event == "error" else f"motionscope: {message}") + "\n"
        )


def _main(argv: list[str] | None) -> int:
    # Ctrl-C is answered with one line at any moment, start-up (imports, option parsing) included.
    args = None
    try:
        parser = build_parser()
        # Known before parsing, so that a bad option next to it is reported as JSON too.
        words = sys.argv[1:] if argv is None else argv
        # argparse takes "--json" (any unambiguous start) for --json-progress: so does this, but
        # not for the verbs whose own --json prints a report (eval, bench).
        verb = next((w for w in words if not str(w).startswith("-")), None)
        own_json = verb in ("eval", "bench")
        set_json_messages(
            "--json-progress" in words
            or (not own_json and any(len(w) > 3 and "--json-progress".startswith(w) for w in words))
        )
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version, or a bad option already reported in one line
            return int(exc.code or 0)
        if not getattr(args, "func", None):
            parser.print_help(sys.stderr)
            return 2
        set_json_messages(getattr(args, "json_progress", False))  # warnings, errors as JSON events too
        # Before any video is opened: FFmpeg's level is read once, at OpenCV's first capture.
        set_library_logging(verbose=args.verbose)
        return int(args.func(args) or 0)
    except MotionscopeError as exc:
        print_error(str(exc), exc.exit_code)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        code = 143 if by_sigterm(exc) else 130
        print_error(interrupted_message(exc), code, event="interrupted")
        return code
    except BrokenPipeError:
        return 1
    except Exception as exc:  # noqa: BLE001 - a bug or an unforeseen input: still one line, unless asked
        verbose = args.verbose if args is not None else bool(VERBOSE_FLAGS & set(argv or sys.argv[1:]))
        if verbose:
            raise
        message = (str(exc).strip().splitlines() or [""])[0]
        print_error(
            f"internal error ({type(exc).__name__}: {message}); "
            "run again with --verbose for the traceback, and please report it",
            1,
        )
        return 1


if __name__ == "__main__":
    sys.exit(main())
