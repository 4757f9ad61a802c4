"""``motionscope`` command line: one sub-command per verb, each in its own module here.

Every user-fixable problem is a :class:`~motionscope.errors.MotionscopeError`; it is printed as one line
on stderr and the process exits non-zero, never with a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .. import __version__
from ..errors import Interrupted, MotionscopeError
from ..sources import set_library_logging

VERBOSE_HELP = "also show OpenCV's and FFmpeg's own messages (hidden otherwise)"

# verb -> module under motionscope.cli; each module has register(subparsers).
VERBS = ["detect", "demo", "eval", "bench", "scene", "export", "report", "batch"]


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad options as one line and exit code 2 (its default is usage + 2)."""

    def error(self, message: str):  # noqa: D102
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


def interrupted_message(exc: KeyboardInterrupt) -> str:
    """The one line for Ctrl-C: what was kept, only when something was."""
    if isinstance(exc, Interrupted) and exc.kept is not None:
        return f"motionscope: interrupted; the results of {exc.frames} frame(s) written so far are kept in {exc.kept}"
    return "motionscope: interrupted"


def main(argv: list[str] | None = None) -> int:
    # Ctrl-C is answered with one line at any moment, start-up (imports, option parsing) included.
    try:
        parser = build_parser()
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:  # --help, --version, or a bad option already reported in one line
            return int(exc.code or 0)
        if not getattr(args, "func", None):
            parser.print_help(sys.stderr)
            return 2
        # Before any video is opened: FFmpeg's level is read once, at OpenCV's first capture.
        set_library_logging(verbose=args.verbose)
        return int(args.func(args) or 0)
    except MotionscopeError as exc:
        print(f"motionscope: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt as exc:
        print(interrupted_message(exc), file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1


if __name__ == "__main__":
    sys.exit(main())
