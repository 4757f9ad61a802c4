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
