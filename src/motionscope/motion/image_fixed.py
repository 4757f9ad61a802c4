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

from ..geometry import homography_displacement


def scene_shift(
    transform: np.ndarray, size: tuple[int, int], scale: tuple[float, float]
) -> tuple[float, float]:
    """How far the camera ``transform`` (working px, reference -> current) moves the scene at the
    centre of a working frame of ``size`` (w, h), in frame px (``scale``: frame px per working px)."""
    dx, dy = homography_displacement(transform, (size[0] / 2, size[1] / 2))
    return dx * scale[0], dy * scale[1]


def fixed_from_counts(
    tested: np.ndarray, unchanged: np.ndarray, min_count: int, share: float, margin: float
) -> np.ndarray:
    """The ``uint8`` (0 / 255) mask of the pixels tested ``min_count`` times or more and unchanged in
    ``share`` of their tests, within ``margin`` of the border (a share of the rows and columns)."""
    fixed = cv2.compare(tested, min_count, cv2.CMP_GE)
    rows, cols = fixed.shape
    my, mx = int(round(margin * rows)), int(round(margin * cols))
    fixed[my : rows - my, mx : cols - mx] = 0  # only near the border (see ImageFixedPixels)
    if cv2.countNonZero(fixed):
        # unchanged >= share * tested, in integers (percent).
        percent = int(round(100 * share))
        enough = cv2.compare(
            cv2.multiply(unchanged, 100, dtype=cv2.CV_32S),
            cv2.multiply(tested, percent, dtype=cv2.CV_32S),
            cv2.CMP_GE,
        )
        cv2.bitwise_and(fixed, enough, dst=fixed)
    return fixed


def _half(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``image`` at ``size`` (w, h), half its own, by 2x2 means (an odd last row or column dropped)."""
    w, h = size
    return cv2.resize(image[: 2 * h, : 2 * w], size, interpolation=cv2.INTER_AREA)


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
            k = (self.window // 2 + 1, self.window // 2 + 1)
            now = _half(current, (hw, hh))
            by_camera = cv2.boxFilter(cv2.absdiff(now, _half(camera_reference, (hw, hh))), -1, k)
            unwarped = cv2.boxFilter(cv2.absdiff(now, _half(reference, (hw, hh))), -1, k)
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
        fixed = fixed_from_counts(self._tested, self._unchanged, self.min_frames, self.share, self.margin)
        if not cv2.countNonZero(fixed):
            return np.zeros(size[::-1], bool)
        # The overlay's flat inside is never tested and its rim is averaged with the scene beside it
        # (over the window and the 2x2 means): closed, and grown by that reach, the mask takes in both.
        kernel = np.ones((3, 3), np.uint8)
        reach = np.ones((self.window, self.window), np.uint8)
        grown = cv2.dilate(cv2.morphologyEx(fixed, cv2.MORPH_CLOSE, kernel), reach)
        return cv2.resize(grown, size, interpolation=cv2.INTER_NEAREST) > 0


class FineFixedPixels:
    """The same question for thin overlays, asked near the frame's own size (text, a clock's digits).

    At the working size (256 px wide for 854x480) a 2-px stroke of text shares its working pixels with
    the scene moving behind it, so they change and :class:`ImageFixedPixels` never finds it. Here the
    frame is sampled at every second pixel of every second row (a 2-px stroke is always sampled; a
    quarter of the work) and each sample is compared, every ``every`` frames, with itself that many
    frames back, where the camera has moved the scene by at least ``min_shift`` px in that time (its
    displacement at the frame's centre). A sample is *tested* where it has a step of more than twice
    ``noise`` gray levels to the next sample along the camera's motion (a scene pixel there must
    change when the scene moves by a pixel or more) or where it changed by more than ``noise``, and
    *unchanged* where it has such a step and differs from its old value by ``noise`` at most. Within
    ``margin`` of the border (as :class:`ImageFixedPixels`), a sample tested ``min_tests`` times and
    unchanged in ``share`` of them is fixed to the image. All counts are halved when the most tested
    sample reaches twice ``min_tests``, so a caption that goes is forgotten. The noise is the video
    coding's around sharp text (8-12 levels in the DAVIS mp4s; the working size's averaging brings it
    down to the coarse test's 3).

    Parameters
    ----------
    noise : int
        Gray levels a still pixel may change by.
    min_tests : int
        Tests needed before a pixel can be fixed.
    share : float
        Share of its tests in which it must have been unchanged.
    every : int
        Frames between tests (and the baseline of each test).
    min_shift : float
        Camera displacement (frame px, at the frame's centre, over the baseline) needed for a test.
    margin : float
        Share of the frame's width (height) from each border within which a pixel can be fixed.
    decide_every : int
        Tests between two decisions of the mask.
    """

    def __init__(
        self,
        noise: int = 12,
        min_tests: int = 8,
        share: float = 0.97,
        every: int = 4,
        min_shift: float = 2.0,
        margin: float = 0.2,
        decide_every: int = 2,
    ) -> None:
        self.noise = int(noise)
        self.min_tests = max(int(min_tests), 1)
        self.share = float(share)
        self.every = max(int(every), 1)
        self.min_shift = float(min_shift)
        self.margin = min(max(float(margin), 0.0), 0.5)
        self.decide_every = max(int(decide_every), 1)
        self.reset()

    def reset(self) -> None:
        """Forget the counts and the stored samples (a new sequence)."""
        self._size: tuple[int, int] | None = None
        self._old: np.ndarray | None = None
        self._tested: np.ndarray | None = None
        self._unchanged: np.ndarray | None = None
        self._shift = np.zeros(2)
        self._frames = 0
        self._tests = 0
        self._mask: np.ndarray | None = None

    def update(
        self, gray: np.ndarray, shift: tuple[float, float], work_size: tuple[int, int]
    ) -> np.ndarray | None:
        """Count this frame; the pixels fixed to the image at ``work_size`` (w, h), or None (none yet).

        Parameters
        ----------
        gray : ndarray
            ``(H, W)`` uint8 gray frame at the frame's own size.
        shift : (dx, dy)
            The camera's displacement of the scene since the last frame, frame px at the frame's
            centre ((0, 0) when unknown).
        work_size : (w, h)
            Size of the mask returned.
        """
        h, w = gray.shape
        if self._size != (w, h) or w < 4 or h < 4:
            self.reset()
            self._size = (w, h)
            self._frames = self.every  # the samples are taken now
        else:
            self._shift += shift
            self._frames += 1
        if self._frames < self.every:
            return self._mask_at(work_size)
        # Nearest: the same pixels each time.
        now = cv2.resize(gray, (max(w // 2, 2), max(h // 2, 2)), interpolation=cv2.INTER_NEAREST)
        dx, dy = abs(float(self._shift[0])), abs(float(self._shift[1]))
        if self._old is not None and max(dx, dy) >= self.min_shift:
            self._test(now, along_x=dx >= dy)
        self._old = now
        self._shift[:] = 0.0
        self._frames = 0
        return self._mask_at(work_size)

    def _test(self, now: np.ndarray, along_x: bool) -> None:
        old = self._old
        assert old is not None
        if self._tested is None or self._tested.shape != now.shape:
            self._tested = np.zeros(now.shape, np.uint8)
            self._unchanged = np.zeros(now.shape, np.uint8)
        assert self._unchanged is not None
        # The step to the next sample along the motion, and the change, over the frame less one line.
        if along_x:
            step = cv2.absdiff(now[:, 1:], now[:, :-1])
            change, t, u = cv2.absdiff(now[:, 1:], old[:, 1:]), self._tested[:, 1:], self._unchanged[:, 1:]
        else:
            step = cv2.absdiff(now[1:], now[:-1])
            change, t, u = cv2.absdiff(now[1:], old[1:]), self._tested[1:], self._unchanged[1:]
        textured = cv2.compare(step, 2 * self.noise, cv2.CMP_GT)
        changed = cv2.compare(change, self.noise, cv2.CMP_GT)
        still = cv2.subtract(textured, changed)  # textured and not changed (saturating)
        # Tested where it could tell, and where it changed: a caption that goes is forgotten.
        cv2.add(t, 1, dst=t, mask=cv2.bitwise_or(textured, changed), dtype=cv2.CV_8U)
        cv2.add(u, 1, dst=u, mask=still, dtype=cv2.CV_8U)
        self._tests += 1
        if self._tests % self.decide_every == 0:
            self._mask = None  # decided anew at the next request

    def _mask_at(self, work_size: tuple[int, int]) -> np.ndarray | None:
        if self._tests < self.min_tests or self._tested is None or self._unchanged is None:
            return None
        if self._mask is not None and self._mask.shape == work_size[::-1]:
            return self._mask
        tested, unchanged = self._tested, self._unchanged
        fixed = fixed_from_counts(tested, unchanged, self.min_tests, self.share, self.margin)
        if cv2.minMaxLoc(tested)[1] >= 2 * self.min_tests:
            # Halved when the most tested sample reaches twice min_tests: recent tests weigh most.
            np.right_shift(tested, 1, out=tested)
            np.right_shift(unchanged, 1, out=unchanged)
        if not cv2.countNonZero(fixed):
            self._mask = np.zeros(work_size[::-1], bool)
            return self._mask
        # A working pixel holding a fixed stroke is fixed, and so is the flow's smear around it: grown
        # at the samples' size so that the nearest reduction keeps every stroke, then at working size.
        kernel = np.ones((3, 3), np.uint8)
        reduced = cv2.resize(cv2.dilate(fixed, kernel), work_size, interpolation=cv2.INTER_NEAREST)
        self._mask = cv2.dilate(reduced, kernel) > 0
        return self._mask
