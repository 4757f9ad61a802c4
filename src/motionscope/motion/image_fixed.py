"""Pixels fixed to the image while the scene moves past: not part of the scene, never an object.

A broadcaster's logo or caption, a timestamp burnt into the frames, the bonnet of the car the camera
rides on, a drone's legs or propellers, dirt on the lens: they stay where they are in the image
while the camera moves, so against the camera model they move exactly as fast as the scene, the
opposite way, and the residual flow makes them objects (a 90x40 px logo under a 5 px/frame pan was
boxed in every frame). What gives them away is that they do not change at all: where the camera has
moved the scene past a pixel (the reference warped by the camera looks different there), a pixel of
the scene changes too, and one of these does not. A scene object that the camera follows changes
as well, a little, from frame to frame (its outline, its shading, its position by a pixel or two),
so a pixel counts as fixed only when it has stayed unchanged through a second or so of camera
motion (``min_frames`` frame pairs in which it could tell).
"""

from __future__ import annotations

import cv2
import numpy as np


class ImageFixedPixels:
    """The pixels that stay put in the image while the camera moves (see the module docstring).

    For each frame pair a pixel is *tested* where the current frame differs (mean absolute difference
    over ``window`` x ``window`` pixels above ``noise`` gray levels) from the reference warped by the
    camera model (the scene moved past it) or from the unwarped reference (it changed in the image),
    and *unchanged* where it matches the unwarped reference, to ``noise`` and at least twice as well
    as the warped one. Scene pixels the camera explains are tested and changed, flat ones not
    tested at all. A pixel tested in at least ``min_frames`` pairs and unchanged in at least
    ``share`` of them is fixed to the image; both counts are halved where they reach ``memory``
    pairs, so a caption that goes away is forgotten. Only pixels within ``margin`` of the frame's
    border can be fixed: overlays are put in the margins of the picture (logos and clocks in the
    corners, captions at the bottom), the bonnet fills the bottom and a drone's legs the top, while
    an operator keeps a followed subject towards the middle, where its smooth parts (a rhino's
    flank, followed for 60 frames) stay within the noise of still too.

    Parameters
    ----------
    noise : int
        Gray-level difference (window mean) treated as unchanged: the video coding noise of a still
        overlay.
    min_frames : int
        Tested pairs needed before a pixel can be fixed (25: one second at 25 fps).
    share : float
        Share of the tested pairs in which it must have been unchanged (followed objects reach 0.85
        in places, a pasted bonnet 1.0).
    memory : int
        Tested pairs at which a pixel's counts are halved (at least twice ``min_frames``).
    window : int
        Side of the box the differences are averaged over, px.
    margin : float
        Share of the frame's width (height) from the left and right (top and bottom) border within
        which a pixel can be fixed.
    decide_every : int
        The mask is decided from the counts every this many pairs (and kept in between: overlays
        do not come and go from frame to frame).
    """

    def __init__(
        self,
        noise: int = 3,
        min_frames: int = 25,
        share: float = 0.97,
        memory: int = 50,
        window: int = 5,
        margin: float = 0.2,
        decide_every: int = 4,
    ) -> None:
        self.margin = min(max(float(margin), 0.0), 0.5)
        self.decide_every = max(int(decide_every), 1)
        self.noise = int(noise)
        self.min_frames = int(min_frames)
        self.share = float(share)
        self.memory = max(int(memory), 2 * self.min_frames, 1)
        self.window = int(window)
        self.reset()

    def reset(self) -> None:
        """Forget the counts (a new sequence)."""
        self._tested: np.ndarray | None = None
        self._unchanged: np.ndarray | None = None
        self._mask: np.ndarray | None = None
        self._pairs = 0

    def update(self, current: np.ndarray, reference: np.ndarray, camera_reference: np.ndarray) -> np.ndarray:
        """Count one frame pair; the ``(H, W)`` bool mask of the pixels fixed to the image.

        Parameters
        ----------
        current, reference : ndarray
            ``(H, W)`` uint8 gray frames (working size).
        camera_reference : ndarray
            ``reference`` warped by the camera model onto ``current`` (the same array as ``reference``
            when there is no model: nothing is tested then).
        """
        h, w = current.shape
        # Tested at half the working size (2x2 means, then a box of ``window // 2 + 1``: about the
        # full size's ``window``): an overlay is many pixels wide, and this is a quarter of the work.
        hh, hw = max(h // 2, 1), max(w // 2, 1)
        if self._tested is None or self._tested.shape != (hh, hw):
            self._tested = np.zeros((hh, hw), np.uint16)
            self._unchanged = np.zeros((hh, hw), np.uint16)
            self._mask, self._pairs = None, 0
        assert self._unchanged is not None
        if camera_reference is not reference:

            def half(image: np.ndarray) -> np.ndarray:
                return cv2.resize(image[: 2 * hh, : 2 * hw], (hw, hh), interpolation=cv2.INTER_AREA)

            k = (self.window // 2 + 1, self.window // 2 + 1)
            now = half(current)
            by_camera = cv2.boxFilter(cv2.absdiff(now, half(camera_reference)), -1, k)
            unwarped = cv2.boxFilter(cv2.absdiff(now, half(reference)), -1, k)
            # Tested where either explanation fails (the camera's: the scene moved past; standing
            # still: the pixel changed); unchanged where standing still explains it, twice as well.
            still = cv2.compare(unwarped, self.noise, cv2.CMP_LE)
            tested = cv2.bitwise_or(cv2.compare(by_camera, self.noise, cv2.CMP_GT), cv2.bitwise_not(still))
            cv2.bitwise_and(still, cv2.compare(cv2.add(unwarped, unwarped), by_camera, cv2.CMP_LT), dst=still)
            cv2.bitwise_and(still, tested, dst=still)
            cv2.add(self._tested, 1, dst=self._tested, mask=tested, dtype=cv2.CV_16U)
            cv2.add(self._unchanged, 1, dst=self._unchanged, mask=still, dtype=cv2.CV_16U)
        self._pairs += 1
        if self._mask is None or self._pairs % self.decide_every == 0:
            self._mask = self._decide((w, h))
        return self._mask

    def _decide(self, size: tuple[int, int]) -> np.ndarray:
        """The fixed pixels from the counts, at ``size`` (w, h); halves the counts that are full."""
        assert self._tested is not None and self._unchanged is not None
        full = self._tested >= self.memory
        if full.any():  # halved where they reach ``memory``: the last pairs weigh most
            np.right_shift(self._tested, 1, out=self._tested, where=full)
            np.right_shift(self._unchanged, 1, out=self._unchanged, where=full)
        fixed = cv2.compare(self._tested, self.min_frames, cv2.CMP_GE)
        rows, cols = fixed.shape
        my, mx = int(round(self.margin * rows)), int(round(self.margin * cols))
        fixed[my : rows - my, mx : cols - mx] = 0  # only near the border (see the class docstring)
        if cv2.countNonZero(fixed):
            # unchanged >= share * tested, in integers (percent).
            percent = int(round(100 * self.share))
            enough = cv2.compare(
                cv2.multiply(self._unchanged, 100), cv2.multiply(self._tested, percent), cv2.CMP_GE
            )
            cv2.bitwise_and(fixed, enough, dst=fixed)
        if not cv2.countNonZero(fixed):
            return np.zeros(size[::-1], bool)
        # The overlay's flat inside is never tested and its rim is averaged with the scene beside it
        # (over the window and the 2x2 means): closed, and grown by that reach, the mask takes in both.
        kernel = np.ones((3, 3), np.uint8)
        reach = np.ones((self.window, self.window), np.uint8)
        grown = cv2.dilate(cv2.morphologyEx(fixed, cv2.MORPH_CLOSE, kernel), reach)
        return cv2.resize(grown, size, interpolation=cv2.INTER_NEAREST) > 0
