"""Optical flow between two frames: at keypoints or on a block grid (thesis Section 3.5, Table 3-3).

The thesis's method (Code snippets 3-4 to 3-9) cuts a ``(2p+1) x (2p+1)`` patch (``p = 7``) around each
rounded frame-1 keypoint from a zero-padded copy of frame 1 (``padarray``), finds it in frame 2 with
normalised cross-correlation (``normxcorr2``) and takes the correlation peak as the match.

* ``method="ncc"`` does that with ``cv2.matchTemplate(TM_CCOEFF_NORMED)`` (the same zero-mean NCC as
  ``normxcorr2``) plus a parabolic sub-pixel fit of the peak, which the thesis does not have.
  ``search="full"`` correlates over the whole (zero-padded) frame 2 like the thesis; ``search="window"``
  only searches ``window_radius`` px around the camera-predicted position (``predicted``), which is
  what makes it fast.
* ``method="lk"``: pyramidal Lucas-Kanade, 4 levels (``maxLevel=3``), 3 iterations, as in Table 3-3.
* Block methods (:func:`block_flow`): one vector per 8 px block. ``block_sad`` is exhaustive
  sum-of-absolute-differences block matching, but within ``search_radius`` px (default 32 px at 640 px
  width) rather than the whole frame: a whole-frame SAD search is ~50 G pixel operations per 640x360
  pair. ``block_xcorr`` is a genuine whole-frame search with ``TM_CCORR_NORMED`` per block.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import InputError, OptionError

FLOW_METHODS = ("ncc", "lk", "block_sad", "block_xcorr")

#: Object-motion search radius at 640 px frame width, scaled linearly with width.
WINDOW_RADIUS_AT_640 = 24
#: Block-SAD search radius at 640 px frame width.
SAD_RADIUS_AT_640 = 32


@dataclass
class Flow:
    """Motion vectors from frame 1 to frame 2.

    Attributes
    ----------
    points1 : ndarray
        ``(N, 2)`` float32 start positions in frame 1 (x, y).
    points2 : ndarray
        ``(N, 2)`` float32 matched positions in frame 2.
    score : ndarray
        ``(N,)`` float32 match quality in [-1, 1] (NCC peak for ``ncc``/``block_xcorr``; for ``lk``
        ``1 - err/255``; for ``block_sad`` ``1 - mean abs difference/255``).
    valid : ndarray
        ``(N,)`` bool; False where no match could be made (flat patch, peak on the search border, LK lost).
    method : str
        Which method made it.
    """

    points1: np.ndarray
    points2: np.ndarray
    score: np.ndarray
    valid: np.ndarray
    method: str = "ncc"

    def __len__(self) -> int:
        return len(self.points1)

    @property
    def displacement(self) -> np.ndarray:
        """``(N, 2)`` float32 ``points2 - points1``."""
        return self.points2 - self.points1

    def subset(self, keep: np.ndarray) -> Flow:
        """Return the vectors selected by boolean or index array ``keep``."""
        return Flow(self.points1[keep], self.points2[keep], self.score[keep], self.valid[keep], self.method)


def scaled_radius(at_640: float, frame_width: int, minimum: int = 2) -> int:
    """Scale a pixel radius tuned at 640 px width to ``frame_width``."""
    return max(minimum, int(round(at_640 * frame_width / 640.0)))


def _parabolic_offsets(left: np.ndarray, centre: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Sub-pixel peak offsets from three samples (vertex of the fitted parabola), clipped to +-0.5.

    Where the three samples do not form a maximum (or a neighbour is missing, NaN) the offset is 0.
    """
    denom = left - 2.0 * centre + right
    with np.errstate(divide="ignore", invalid="ignore"):
        offset = 0.5 * (left - right) / denom
    offset = np.where(np.isfinite(offset) & (denom < 0), offset, 0.0)
    return np.clip(offset, -0.5, 0.5)


def _surface_peaks(surfaces: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Sub-pixel peaks of a stack of correlation surfaces ``(N, S, S)``.

    Returns
    -------
    col, row : ndarray
        ``(N,)`` float peak positions inside each surface.
    value : ndarray
        ``(N,)`` peak values.
    on_border : ndarray
        ``(N,)`` bool, peak on the surface edge (true match may lie outside the searched window).
    """
    n, rows_, cols_ = surfaces.shape
    flat = surfaces.reshape(n, -1)
    best = np.nanargmax(np.where(np.isfinite(flat), flat, -np.inf), axis=1)
    row, col = np.divmod(best, cols_)
    idx = np.arange(n)
    value = surfaces[idx, row, col]
    # Padding by one NaN lets edge peaks read "missing" neighbours without branching.
    padded = np.pad(surfaces, ((0, 0), (1, 1), (1, 1)), constant_values=np.nan)
    r, c = row + 1, col + 1
    dx = _parabolic_offsets(padded[idx, r, c - 1], value, padded[idx, r, c + 1])
    dy = _parabolic_offsets(padded[idx, r - 1, c], value, padded[idx, r + 1, c])
    on_border = (row == 0) | (row == rows_ - 1) | (col == 0) | (col == cols_ - 1)
    return col + dx, row + dy, value, on_border


def _check_pair(gray1: np.ndarray, gray2: np.ndarray) -> None:
    if gray1.ndim != 2 or gray1.shape != gray2.shape:
        raise InputError(f"need two grayscale frames of one size, got {gray1.shape} and {gray2.shape}")


def _full_frame_ncc(
    padded: np.ndarray, patches: np.ndarray, use: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Whole-frame ``TM_CCOEFF_NORMED`` peak of each patch, sharing the work across patches.

    Same score as ``cv2.matchTemplate(padded, patch, TM_CCOEFF_NORMED)``, but the frame's spectrum and
    its window means/variances (integral images) are computed once, so each patch costs one small
    forward and one inverse real DFT instead of a full ``matchTemplate`` (about 2x faster).

    Parameters
    ----------
    padded : ndarray
        Frame 2 zero-padded by the patch radius, uint8.
    patches : ndarray
        ``(N, side, side)`` uint8 patches.
    use : ndarray
        ``(N,)`` bool, which patches to search (others get value -1).

    Returns
    -------
    col, row, value : ndarray
        ``(N,)`` sub-pixel peak position (= patch centre in unpadded frame-2 pixels) and NCC value.
    """
    n, side, _ = patches.shape
    ph, pw = padded.shape
    out_h, out_w = ph - side + 1, pw - side + 1
    fh, fw = cv2.getOptimalDFTSize(ph), cv2.getOptimalDFTSize(pw)  # >= frame size: no wrap-around
    canvas = np.zeros((fh, fw), np.float32)
    canvas[:ph, :pw] = padded
    spectrum = cv2.dft(canvas)
    s1, s2 = cv2.integral2(padded, sdepth=cv2.CV_64F, sqdepth=cv2.CV_64F)

    def window_sum(integral):
        return (
            integral[side:, side:]
            - integral[:-side, side:]
            - integral[side:, :-side]
            + integral[:-side, :-side]
        )

    variance = window_sum(s2) - window_sum(s1) ** 2 / (side * side)
    # Flat windows (zero padding, sky) have no defined NCC; score them 0 like a non-match.
    inv_std = np.where(variance > 1e-3, 1.0 / np.sqrt(np.maximum(variance, 1e-3)), 0.0).astype(np.float32)
    col = np.zeros(n)
    row = np.zeros(n)
    value = np.full(n, -1.0)
    kernel = np.zeros((fh, fw), np.float32)
    for i in np.flatnonzero(use):  # O(N) DFT pairs, one per point
        centred = patches[i].astype(np.float32)
        centred -= centred.mean()
        kernel[:side, :side] = centred
        product = cv2.mulSpectrums(spectrum, cv2.dft(kernel, nonzeroRows=side), 0, conjB=True)
        corr = cv2.idft(product, flags=cv2.DFT_REAL_OUTPUT | cv2.DFT_SCALE)[:out_h, :out_w]
        corr *= inv_std
        corr /= float(np.sqrt((centred * centred).sum()))
        _, _, _, (c0, r0) = cv2.minMaxLoc(corr)
        # 3x3 neighbourhood of the peak, NaN outside the surface, for the sub-pixel fit.
        local = np.pad(
            corr[max(r0 - 1, 0) : r0 + 2, max(c0 - 1, 0) : c0 + 2],
            ((int(r0 == 0), int(r0 == out_h - 1)), (int(c0 == 0), int(c0 == out_w - 1))),
            constant_values=np.nan,
        )
        cc, rr, vv, _ = _surface_peaks(local[None])
        col[i], row[i], value[i] = c0 + cc[0] - 1, r0 + rr[0] - 1, vv[0]
    return col, row, value


def _ncc_flow(
    gray1: np.ndarray,
    gray2: np.ndarray,
    points: np.ndarray,
    patch_radius: int,
    search: str,
    window_radius: int,
    predicted: np.ndarray | None,
) -> Flow:
    h, w = gray1.shape
    p = patch_radius
    side = 2 * p + 1
    n = len(points)
    ints = np.clip(np.round(points).astype(np.int64), 0, [w - 1, h - 1])
    # Zero padding like the thesis's padarray, so patches near the border keep their size.
    pad1 = cv2.copyMakeBorder(gray1, p, p, p, p, cv2.BORDER_CONSTANT, value=0)
    windows = np.lib.stride_tricks.sliding_window_view(pad1, (side, side))
    patches = np.ascontiguousarray(windows[ints[:, 1], ints[:, 0]])  # (N, side, side)
    textured = patches.reshape(n, -1).std(axis=1) >= 1.0  # flat patch: NCC undefined
    if search == "full":
        reach = p
    else:
        reach = window_radius + p
        centres = ints if predicted is None else np.round(np.asarray(predicted, np.float64)).astype(np.int64)
        centres = np.clip(centres, 0, [w - 1, h - 1])
    pad2 = cv2.copyMakeBorder(gray2, reach, reach, reach, reach, cv2.BORDER_CONSTANT, value=0)
    if search == "full":
        col, row, value = _full_frame_ncc(pad2, patches, textured)
        on_border = np.zeros(n, bool)
        points2 = np.stack([col, row], axis=1)
    else:
        size = 2 * window_radius + 1
        surfaces = np.full((n, size, size), np.nan, np.float32)
        for i in np.flatnonzero(textured):  # one small OpenCV correlation per point
            cx, cy = centres[i]
            region = pad2[cy : cy + 2 * reach + 1, cx : cx + 2 * reach + 1]
            surfaces[i] = cv2.matchTemplate(region, patches[i], cv2.TM_CCOEFF_NORMED)
        col, row, value, on_border = _surface_peaks(surfaces)
        points2 = centres - window_radius + np.stack([col, row], axis=1)
    value = np.where(textured, value, -1.0)
    valid = textured & np.isfinite(value) & ~on_border
    # The patch is centred on the rounded point; carry the sub-integer part of the keypoint along.
    points2 = (points2 + (points - ints)).astype(np.float32)
    return Flow(points.astype(np.float32), points2, value.astype(np.float32), valid, "ncc")


def _lk_flow(
    gray1: np.ndarray, gray2: np.ndarray, points: np.ndarray, patch_radius: int, predicted: np.ndarray | None
) -> Flow:
    side = 2 * patch_radius + 1
    p1 = points.astype(np.float32).reshape(-1, 1, 2)
    flags = 0
    init = None
    if predicted is not None:
        init = np.asarray(predicted, np.float32).reshape(-1, 1, 2).copy()
        flags = cv2.OPTFLOW_USE_INITIAL_FLOW
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 3, 0.01)
    p2, status, err = cv2.calcOpticalFlowPyrLK(
        gray1, gray2, p1, init, winSize=(side, side), maxLevel=3, criteria=criteria, flags=flags
    )
    p2 = p2.reshape(-1, 2)
    valid = status.ravel().astype(bool) & np.all(np.isfinite(p2), axis=1)
    score = (1.0 - np.clip(err.ravel(), 0, 255) / 255.0).astype(np.float32)
    return Flow(points.astype(np.float32), p2.astype(np.float32), score, valid, "lk")


def keypoint_flow(
    gray1: np.ndarray,
    gray2: np.ndarray,
    points: np.ndarray,
    method: str = "ncc",
    patch_radius: int = 7,
    search: str = "window",
    window_radius: int | None = None,
    predicted: np.ndarray | None = None,
) -> Flow:
    """Track frame-1 points into frame 2.

    Parameters
    ----------
    gray1, gray2 : ndarray
        ``(H, W)`` uint8 frames.
    points : ndarray
        ``(N, 2)`` frame-1 positions (x, y).
    method : str
        ``ncc`` (thesis patch cross-correlation) or ``lk`` (pyramidal Lucas-Kanade). The block methods
        ``block_sad`` / ``block_xcorr`` are passed on to :func:`block_flow` (8 px blocks, default
        radius): they ignore ``points`` and return one vector per block.
    patch_radius : int
        ``p``: the patch is ``(2p+1)^2`` (thesis ``pSize = 7``). For ``lk`` it sets the window size.
    search : str
        ``window`` (search around ``predicted``) or ``full`` (whole frame 2, thesis). ``lk`` ignores it.
    window_radius : int, optional
        Search radius around the predicted position, px; default 24 px at 640 px width, scaled.
    predicted : ndarray, optional
        ``(N, 2)`` expected frame-2 positions (frame-1 points mapped by the camera transform); the
        points themselves when omitted. For ``lk`` it is the initial flow.

    Returns
    -------
    Flow
    """
    _check_pair(gray1, gray2)
    pts = np.asarray(points, np.float32)
    if pts.size % 2:
        raise InputError(f"points must be (N, 2) positions, got an array of shape {pts.shape}")
    pts = pts.reshape(-1, 2)
    if predicted is not None:
        predicted = np.asarray(predicted, np.float32)
        if predicted.size != pts.size:
            raise InputError("predicted must have one row per point")
        predicted = predicted.reshape(-1, 2)
    if len(pts) == 0:
        empty = np.zeros((0, 2), np.float32)
        return Flow(empty, empty.copy(), np.zeros(0, np.float32), np.zeros(0, bool), method)
    if method == "ncc":
        if search not in ("window", "full"):
            raise OptionError(f"unknown search {search!r}; use 'window' or 'full'")
        radius = (
            window_radius
            if window_radius is not None
            else scaled_radius(WINDOW_RADIUS_AT_640, gray1.shape[1])
        )
        return _ncc_flow(gray1, gray2, pts, patch_radius, search, int(radius), predicted)
    if method == "lk":
        return _lk_flow(gray1, gray2, pts, patch_radius, predicted)
    if method in ("block_sad", "block_xcorr"):
        return block_flow(gray1, gray2, method)
    raise OptionError(f"unknown flow method {method!r}; use one of {', '.join(FLOW_METHODS)}")


def block_grid(shape: tuple[int, int], block_size: int = 8) -> np.ndarray:
    """Centres ``(Hb*Wb, 2)`` float32 of the whole ``block_size`` blocks of a frame, row-major."""
    h, w = shape
    ys, xs = np.mgrid[0 : h // block_size, 0 : w // block_size]
    centre = (block_size - 1) / 2.0
    return np.stack([xs.ravel() * block_size + centre, ys.ravel() * block_size + centre], axis=1).astype(
        np.float32
    )


def _block_sad(gray1: np.ndarray, gray2: np.ndarray, block_size: int, radius: int) -> Flow:
    b = block_size
    hb, wb = gray1.shape[0] // b, gray1.shape[1] // b
    f1 = np.ascontiguousarray(gray1[: hb * b, : wb * b])
    pad2 = cv2.copyMakeBorder(gray2, radius, radius, radius, radius, cv2.BORDER_CONSTANT, value=0)
    best = np.full((hb, wb), np.iinfo(np.int32).max, np.int64)
    best_d = np.zeros((hb, wb, 2), np.float32)
    # Loop over displacements (not blocks): every block is scored for one shift in a single array op.
    for dy in range(-radius, radius + 1):
        rows = pad2[radius + dy : radius + dy + hb * b]
        for dx in range(-radius, radius + 1):
            diff = cv2.absdiff(f1, rows[:, radius + dx : radius + dx + wb * b])
            sad = diff.reshape(hb, b, wb, b).sum(axis=(1, 3), dtype=np.int64)
            better = sad < best
            best[better] = sad[better]
            best_d[better] = (dx, dy)
    points1 = block_grid(gray1.shape, b)
    points2 = points1 + best_d.reshape(-1, 2)
    score = (1.0 - best.ravel() / (255.0 * b * b)).astype(np.float32)
    return Flow(points1, points2, score, np.ones(len(points1), bool), "block_sad")


def _block_xcorr(gray1: np.ndarray, gray2: np.ndarray, block_size: int, radius: int | None) -> Flow:
    b = block_size
    points1 = block_grid(gray1.shape, b)
    n = len(points1)
    points2 = np.zeros((n, 2), np.float32)
    score = np.zeros(n, np.float32)
    valid = np.ones(n, bool)
    h, w = gray1.shape
    g2 = gray2.astype(np.float32)
    g1 = gray1.astype(np.float32)
    corners = (points1 - (b - 1) / 2.0).astype(np.int64)
    for i, (x0, y0) in enumerate(corners):
        block = g1[y0 : y0 + b, x0 : x0 + b]
        if radius is None:
            ox, oy, target = 0, 0, g2
        else:
            ox, oy = max(0, x0 - radius), max(0, y0 - radius)
            target = g2[oy : min(h, y0 + b + radius), ox : min(w, x0 + b + radius)]
        corr = cv2.matchTemplate(target, block, cv2.TM_CCORR_NORMED)
        _, value, _, (col, row) = cv2.minMaxLoc(corr)
        points2[i] = (ox + col + (b - 1) / 2.0, oy + row + (b - 1) / 2.0)
        score[i] = value
    return Flow(points1, points2, score, valid, "block_xcorr")


def block_flow(
    gray1: np.ndarray,
    gray2: np.ndarray,
    method: str = "block_sad",
    block_size: int = 8,
    search_radius: int | None = None,
) -> Flow:
    """Exhaustive block matching on a regular grid (the thesis's Table 3-3 baselines).

    Parameters
    ----------
    gray1, gray2 : ndarray
        ``(H, W)`` uint8 frames.
    method : str
        ``block_sad`` (sum of absolute differences) or ``block_xcorr`` (``TM_CCORR_NORMED``).
    block_size : int
        Block side, px (thesis: 8).
    search_radius : int, optional
        ``block_sad``: displacement range, default 32 px at 640 px width (a whole-frame SAD search is
        intractable). ``block_xcorr``: ``None`` (default) searches the whole frame.

    Returns
    -------
    Flow
        One vector per whole block, starting at the block centre; integer-pixel matches.
    """
    _check_pair(gray1, gray2)
    if not isinstance(block_size, int) or block_size < 1:
        raise OptionError(f"block_size must be a whole number of pixels >= 1, got {block_size!r}")
    if min(gray1.shape) < block_size:
        raise InputError(f"frames of {gray1.shape[1]}x{gray1.shape[0]} hold no whole {block_size}-px block")
    if method == "block_sad":
        radius = (
            search_radius if search_radius is not None else scaled_radius(SAD_RADIUS_AT_640, gray1.shape[1])
        )
        return _block_sad(gray1, gray2, block_size, int(radius))
    if method == "block_xcorr":
        return _block_xcorr(gray1, gray2, block_size, search_radius)
    raise OptionError(f"unknown block flow method {method!r}; use 'block_sad' or 'block_xcorr'")
