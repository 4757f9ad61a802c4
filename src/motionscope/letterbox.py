"""The active picture of a frame with black bars (letterbox, pillarbox), so the profiles see only it.

A wide film shown in a taller frame has black bars above and below it; a portrait phone clip shown
in a landscape frame has them left and right. The bars never move while the picture does, so where
the camera moves, the frame's content slides under their edges: the motion steps took those edges
for objects (DAVIS train with 80-px bars above and below: box F1 0.786 -> 0.530). The engine crops
the bars off, runs the profile on the active picture and maps the results back to the frame
(:class:`ActivePicture`).
"""

from __future__ import annotations

import cv2
import numpy as np

from .contrast import brightest_channel

__all__ = ["ActivePicture", "find_bars"]


def _bar_run(
    lines: np.ndarray, line_max: np.ndarray, line_min: np.ndarray, dark: int, spread: int, ringing: int
) -> int:
    """How many lines from a frame's edge are bar lines: ``lines`` holds the frame's lines from that
    edge inwards (rows, or columns as rows), ``line_max`` / ``line_min`` each line's largest and
    smallest value.

    The strict run (every pixel dark, the line even) goes on by up to ``ringing`` lines whose median
    is dark: the coding's ringing of the picture's edge spills into the bar.
    """
    ok = (line_max <= dark) & ((line_max.astype(np.int16) - line_min) <= spread)
    bad = np.flatnonzero(~ok)
    run = int(bad[0]) if bad.size else len(line_max)
    n = min(ringing, len(line_max) - run)
    if run == 0 or n == 0:
        return run
    brighter = np.flatnonzero(np.median(lines[run : run + n], axis=1) > dark)
    return run + (int(brighter[0]) if brighter.size else n)


def find_bars(
    gray: np.ndarray,
    dark: int = 24,
    spread: int = 12,
    ringing: int = 16,
    min_bar: int = 4,
    min_picture: float = 0.5,
) -> tuple[int, int, int, int]:
    """The black bars at the edges of ``gray``: their thickness (left, top, right, bottom), px.

    A bar is a run of rows (at the top or bottom) or columns (left or right), from the frame's edge,
    whose every pixel is at most ``dark`` and which vary by ``spread`` gray levels at most; bars are
    taken in pairs only (top and bottom, left and right).

    Parameters
    ----------
    gray : ndarray
        ``(H, W)`` uint8 frame.
    dark, spread : int
        Gray level a bar pixel is at most, and its line's largest range.
    ringing : int
        Lines beyond that run that still count as bar where their median is at most ``dark`` (the
        coding's ringing of the picture's edge; a coding block is 8-16 px).
    min_bar : int
        Bars thinner than this, px, count as none (an encoder's black edge of a pixel or two).
    min_picture : float
        The picture between the bars must keep at least this share of each side; otherwise there
        are no bars (a frame that is black nearly all over is a fade, not a letterbox).

    Returns
    -------
    tuple of int
        ``(left, top, right, bottom)``; all 0 when the frame has no bars.
    """
    h, w = gray.shape[:2]
    # Each row's and column's extremes by OpenCV's reductions (NumPy's along columns is 10x slower).
    rows = [cv2.reduce(gray, 1, op).ravel() for op in (cv2.REDUCE_MAX, cv2.REDUCE_MIN)]
    cols = [cv2.reduce(gray, 0, op).ravel() for op in (cv2.REDUCE_MAX, cv2.REDUCE_MIN)]
    top = _bar_run(gray, *rows, dark, spread, ringing)
    bottom = _bar_run(gray[::-1], rows[0][::-1], rows[1][::-1], dark, spread, ringing)
    left = _bar_run(gray.T, *cols, dark, spread, ringing)
    right = _bar_run(gray.T[::-1], cols[0][::-1], cols[1][::-1], dark, spread, ringing)
    left, top, right, bottom = (v if v >= min_bar else 0 for v in (left, top, right, bottom))
    # Bars come in pairs (a picture centred in a larger frame); one dark band alone at one edge is
    # more likely a night sky or a shadow than a bar.
    if not (top and bottom):
        top = bottom = 0
    if not (left and right):
        left = right = 0
    if h - top - bottom < min_picture * h or w - left - right < min_picture * w:
        return 0, 0, 0, 0
    return left, top, right, bottom


class ActivePicture:
    """The active picture of a video: bars found on its first frame with content, checked on every
    later one.

    The bars are looked for again on each frame until one has content to tell them by (some of its
    picture at least twice :func:`find_bars`'s dark level, or :data:`SETTLE_FRAMES` frames): a film
    that opens black or fades in shows its bars only when the picture lights up, and a dim opening
    takes its dark picture rows for bar. Where a frame shows content in what were bars (the camera
    tilted away from a night sky that was black all over), the whole frame is the picture from then
    on. Either change sets :attr:`changed`: the engine starts the detector afresh on the new picture.

    Parameters
    ----------
    enabled : bool
        False: the whole frame is always the picture.
    dark : int
        Gray level (of any colour channel) a bar pixel of a later frame may reach before the bars
        count as gone; above :func:`find_bars`'s level to leave room for coding noise.
    edge : int
        Lines of picture cut off with each bar: the coding's ringing next to a bar's hard edge.
    ringing : int
        Lines of ringing a bar may end in (:func:`find_bars`); the bars are checked without them.
    """

    def __init__(self, enabled: bool = True, dark: int = 40, edge: int = 2, ringing: int = 16) -> None:
        self.enabled = enabled
        self.ringing = ringing
        self.dark = dark
        self.edge = edge
        self.rect: tuple[int, int, int, int] | None = None
        self.changed = False
        self._settled = False
        self._looks = 0
        self._size = (0, 0)
        self._bars = (0, 0, 0, 0)

    def reset(self) -> None:
        """Forget the bars (a new video)."""
        self.rect = None
        self.changed = False
        self._settled = False
        self._looks = 0

    @property
    def cropped(self) -> bool:
        """Whether bars are being cut off."""
        return self.rect is not None and self.rect != (0, 0, *self._size)

    def update(self, image: np.ndarray) -> tuple[int, int, int, int]:
        """The picture's ``(x1, y1, x2, y2)`` in ``image`` (``(H, W)`` or ``(H, W, C)`` uint8), x2/y2
        exclusive: inside the bars by ``edge`` px more (the coding's ringing next to their edges)."""
        h, w = image.shape[:2]
        self.changed = False
        if self.rect is None or not self._settled:
            self._size = (w, h)
            bars, told = (0, 0, 0, 0), False
            self._settled = not self.enabled
            if self.enabled:
                gray = brightest_channel(image)
                bars = find_bars(gray, ringing=self.ringing)
                self._looks += 1
                told = _has_content(gray, bars)
                self._settled = told or self._looks >= SETTLE_FRAMES
            cut = [b + self.edge if b else 0 for b in bars]
            rect = (cut[0], cut[1], w - cut[2], h - cut[3])
            if self.rect is None:
                self.rect, self._bars = rect, bars  # the first frame's, until one with content says otherwise
            elif told and rect != self.rect:
                # only a frame with content changes it (at most once): a dim opening's bars, found
                # again on every frame, differ by a line here and there
                self.rect, self._bars, self.changed = rect, bars, True
            return self.rect
        if self.cropped:
            # The outer part of each bar (its inner lines carry the ringing of the picture's edge),
            # every 4th line and pixel: a tilt that brings content in shows at once.
            left, top, right, bottom = (max(0, b - self.ringing) for b in self._bars)
            bars = [
                image[:top:4, ::4],
                image[h - bottom :: 4, ::4],
                image[::4, :left:4],
                image[::4, w - right :: 4],
            ]
            if any(b.size and int(b.max()) > self.dark for b in bars):
                self.rect = (0, 0, w, h)
                self.changed = True
        return self.rect


#: Frames :class:`ActivePicture` looks for the bars on at most before it keeps what it found (a
#: video dark all through, at night, has no frame with content to tell them by).
SETTLE_FRAMES = 25


def _has_content(
    gray: np.ndarray, bars: tuple[int, int, int, int], dark: int = 24, share: float = 0.05
) -> bool:
    """Whether the picture between ``bars`` has content enough to tell the bars by: ``share`` of it
    (every 4th line and pixel) at least twice ``dark``, :func:`find_bars`'s level."""
    left, top, right, bottom = bars
    h, w = gray.shape[:2]
    picture = gray[top : h - bottom : 4, left : w - right : 4]
    return picture.size > 0 and np.count_nonzero(picture >= 2 * dark) >= share * picture.size
