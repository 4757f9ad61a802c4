"""Reading user-editable JSON files (labels, thresholds, case base, indexes, summaries) with one-line errors."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .errors import InputError


def parse_json_text(text: str, where: str) -> Any:
    """``json.loads`` that raises :class:`InputError` naming ``where`` for any malformed text.

    ``json.loads`` raises more than ``JSONDecodeError``: a plain ``ValueError`` for integers past
    Python's digit limit and ``RecursionError`` for deep nesting; all become InputError.
    """
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise InputError(f"{where} is not valid JSON: {exc}") from None


def read_json_file(path: str | Path, what: str) -> Any:
    """Read and parse a JSON file; ``what`` names it in the error (e.g. ``"labels file"``)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark (some editors write one) is not JSON
    except FileNotFoundError:
        raise InputError(f"{what} not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {what} {path}: {exc}") from None
    return parse_json_text(text, f"{what} {path}")


def read_run_summary(folder: str | Path) -> dict[str, Any] | None:
    """A results folder's ``summary.json`` as a dict, or None where there is none, or it is unreadable
    or not an object: the callers (batch's resume, eval's matching, export's file names) then treat
    the folder as holding no finished run, rather than failing."""
    try:
        summary = read_json_file(Path(folder) / "summary.json", "summary")
    except InputError:
        return None
    return summary if isinstance(summary, dict) else None


def unfinished_run_note(folder: str | Path) -> str | None:
    """What a results folder's ``summary.json`` says of a run that did not finish (interrupted, an
    error, or no summary at all: killed), for the tools that read its results; None for a run that
    did."""
    summary = read_run_summary(folder)
    if summary is None and (Path(folder) / "summary.json").exists():  # ("has no summary.json" beside one)
        return (
            f"{folder}/summary.json cannot be read as a run's summary: whether its run finished is not known"
        )
    if summary is None:
        return f"{folder} has no summary.json: its run may not have finished (killed?)"
    status = summary.get("status")
    if status in (None, "done"):
        return None
    return f"the run in {folder} ended {status}: its results stop where it did"
