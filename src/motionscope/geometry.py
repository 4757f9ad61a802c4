"""Small geometry helpers shared by both detection methods (ground floor: imports nothing of ours)."""

from __future__ import annotations

import math

_DIRECTION_WORDS = ("right", "down-right", "down", "down-left", "left", "up-left", "up", "up-right")


def direction_word(dx: float, dy: float, still: float = 0.5) -> str:
    """Name the direction of a displacement in image coordinates (y down).

    Parameters
    ----------
    dx, dy : float
        Displacement in px.
    still : float
        Displacements shorter than this are ``none``.

    Returns
    -------
    str
        One of right, down-right, down, down-left, left, up-left, up, up-right, none.
    """
    if math.hypot(dx, dy) < still:
        return "none"
    sector = int(round(math.degrees(math.atan2(dy, dx)) / 45.0)) % 8
    return _DIRECTION_WORDS[sector]
