"""Old home of every stage, before 0.2 split them by method (see :mod:`motionscope._aliases`).

Its modules are aliases of the new ones; ``motionscope.stages.flow`` without an import also works.
"""

from __future__ import annotations

import importlib


def __getattr__(name: str):
    try:
        return importlib.import_module(f"{__name__}.{name}")
    except ModuleNotFoundError as exc:
        if exc.name != f"{__name__}.{name}":
            raise
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
