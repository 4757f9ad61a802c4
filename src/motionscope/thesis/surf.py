"""SURF keypoints and SURF-64 descriptors in numpy (thesis section 3.3, "Evaluation of Feature detection
techniques"; the thesis uses Matlab's ``detectSURFFeatures`` / ``extractFeatures``).

Implements Bay, Ess, Tuytelaars and Van Gool, "Speeded-Up Robust Features (SURF)", CVIU 110(3), 2008:

* **Fast-Hessian detector.** Box-filter approximations of the second derivatives ``Dxx``, ``Dyy``, ``Dxy``
  are read off an integral image for filter sizes ``L = 3 * (2**(o+1) * (l+1) + 1)`` (9, 15, 21, 27 in
  octave 1; 15, 27, 39, 51 in octave 2; 27, 51, 75, 99 in octave 3, ...), sampled every ``2**o`` pixels.
  The response is ``det(H) = Dxx * Dyy - (0.9 * Dxy)**2`` where each lobe's sum is divided by the lobe's
  area on 0..255 intensities (OpenCV's normalisation, which Matlab's ``detectSURFFeatures`` wraps; Bay's
  lobe shapes ``l x (2l - 1)`` with ``l = L / 3``). Maxima over a 3x3x3 scale-space neighbourhood above
  ``threshold`` are refined by a quadratic fit in ``(x, y, L)``; the keypoint scale is ``s = 1.2 * L / 9``
  (for a Gaussian blob of standard deviation sigma the box filters peak near ``s = 0.72 * sigma``); the
  sign of the Laplacian is the sign of ``Dxx + Dyy``.
* **Orientation** (skipped for upright U-SURF): Haar responses of side ``4s`` at the samples within
  ``6s``, Gaussian weighted (sigma ``2s``), accumulated in 5-degree bins; the dominant direction is that of
  the largest vector sum in a sliding 60-degree window.
* **SURF-64 descriptor.** A ``20s`` square window, oriented with the keypoint, split in 4x4 sub-regions of
  5x5 samples; Haar responses of side ``2s`` in the keypoint's frame, Gaussian weighted (sigma ``3.3s``);
  per sub-region ``(sum dx, sum dy, sum |dx|, sum |dy|)``; unit length. As in OpenCV, the window is first
  resampled into a 21x21 patch of box means of side ``s`` (axis-aligned boxes on the rotated lattice), and
  2x2 Haar kernels on the patch are the side-``2s`` wavelets at the 20x20 sample points; for upright
  windows all box corners of a keypoint lie on one 22x22 lattice of integral-image values.

Every stage works on whole arrays: detector responses are strided slices of a padded integral image, and
orientation/descriptor samples are gathered for all keypoints at once with fancy indexing. Samples that
fall outside the frame read an edge-replicated border.

Threshold scale: because the normalisation follows OpenCV/Matlab, Matlab's default ``MetricThreshold`` of
1000 carries over: it gives a median of 460 points (88 to 727) on frame 10 of the 20 DAVIS-2016 train
sequences resized to 640x360; 400 gives a median of 743, 100 a median of 1489.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from ..errors import OptionError

__all__ = [
    "DEFAULT_THRESHOLD",
    "PaddedIntegral",
    "SurfPoints",
    "descriptor_fits",
    "descriptor_half_extent",
    "detect_surf",
    "describe_surf",
    "filter_size",
    "integral_image",
    "surf_orientation",
]

#: Default Fast-Hessian threshold on ``det(H)`` (lobe-area-normalised, 0..255 intensities), Matlab's default.
DEFAULT_THRESHOLD = 1000.0

# Haar wavelet/descriptor geometry from Bay et al. (2008).
_ORI_RADIUS = 6  # orientation samples within 6s
_ORI_SIGMA = 2.0  # in units of s
_ORI_BINS = 72  # 5-degree bins
_ORI_WINDOW_BINS = 12  # 60-degree window
_DESC_SIGMA = 3.3  # in units of s
_DESC_SAMPLES = 20  # 20x20 samples over the 20s window


@dataclass
class SurfPoints:
    """Keypoints found by :func:`detect_surf`.

    Attributes
    ----------
    xy : ndarray
        ``(N, 2)`` float32 sub-pixel positions (x, y), pixel centres at integers.
    scale : ndarray
        ``(N,)`` float32 SURF scale ``s = 1.2 * L / 9``.
    response : ndarray
        ``(N,)`` float32 ``det(H)`` at the detected maximum.
    laplacian : ndarray
        ``(N,)`` int8 sign of ``Dxx + Dyy`` (+1 dark blob on bright, -1 bright blob on dark).
    """

    xy: np.ndarray
    scale: np.ndarray
    response: np.ndarray
    laplacian: np.ndarray


def filter_size(octave: int, layer: int) -> int:
    """Side ``L`` of the box filter at ``octave`` (0-based) and ``layer`` (0-based) in Bay's layout."""
    return 3 * ((2 ** (octave + 1)) * (layer + 1) + 1)


class PaddedIntegral:
    """Integral image of a frame padded by ``pad`` pixels on every side.

    ``table[r, c]`` is the sum of the padded image over rows ``< r`` and columns ``< c``; image pixel
    ``(x, y)`` sits at padded position ``(x + pad, y + pad)``.

    Parameters
    ----------
    gray : ndarray
        ``(H, W)`` uint8 image.
    pad : int
        Border width.
    replicate : bool
        Pad with the edge pixels (for descriptors) instead of zeros (for detector responses, which are
        only kept where the filter fits inside the frame).
    """

    def __init__(self, gray: np.ndarray, pad: int, replicate: bool) -> None:
        border = cv2.BORDER_REPLICATE if replicate else cv2.BORDER_CONSTANT
        padded = cv2.copyMakeBorder(gray, pad, pad, pad, pad, border, value=0)
        # int32 sums are exact while the whole sum fits; larger frames need float64.
        depth = cv2.CV_32S if padded.size * 255 < 2**31 else cv2.CV_64F
        self.table = cv2.integral(padded, sdepth=depth)
        self.pad = pad
        self.height, self.width = gray.shape


def integral_image(gray: np.ndarray) -> np.ndarray:
    """Plain ``(H+1, W+1)`` integral image (int32 or float64), ``ii[r, c] = gray[:r, :c].sum()``."""
    return PaddedIntegral(gray, 0, replicate=False).table


def _check_gray(gray: np.ndarray) -> np.ndarray:
    gray = np.asarray(gray)
    if gray.ndim != 2 or gray.dtype != np.uint8:
        raise OptionError(f"SURF needs a 2-D uint8 image, got {gray.dtype} with shape {gray.shape}")
    return gray


# --------------------------------------------------------------------------------------------------------
# Fast-Hessian detector
# --------------------------------------------------------------------------------------------------------


class _GridBoxes:
    """Box sums on the regular sample grid of one octave, read from a padded integral image.

    A box sum is computed in two passes: a *row band* (difference of two strided row slices over the
    needed columns) and then a difference of two strided column slices of that band, so boxes that share
    rows share the first pass.
    """

    def __init__(self, integral: PaddedIntegral, step: int, reach: int) -> None:
        self.table = integral.table
        self.pad = integral.pad
        self.step = step
        self.ny = (integral.height - 1) // step + 1
        self.nx = (integral.width - 1) // step + 1
        # Columns a band keeps: every column any box of half width <= reach can touch.
        self.col0 = self.pad - reach
        self.col1 = self.pad + (self.nx - 1) * step + reach + 2

    def band(self, y0: int, y1: int) -> np.ndarray:
        """Row sums of rows ``[y + y0, y + y1)`` at every sample row, as a cumulative table over columns."""
        r0, r1, s = self.pad + y0, self.pad + y1, self.step
        rows = slice(None, self.ny * s, s)
        return self.table[r1:, self.col0 : self.col1][rows] - self.table[r0:, self.col0 : self.col1][rows]

    def columns(self, band: np.ndarray, x0: int, x1: int) -> np.ndarray:
        """Box sums over columns ``[x + x0, x + x1)`` of a row band at every sample column."""
        s = self.step
        c0, c1 = self.pad + x0 - self.col0, self.pad + x1 - self.col0
        return band[:, c1 : c1 + self.nx * s : s] - band[:, c0 : c0 + self.nx * s : s]


def _hessian_layer(boxes: _GridBoxes, size: int) -> tuple[np.ndarray, np.ndarray]:
    """``det(H)`` and ``Dxx + Dyy`` of the ``size`` box filters at every grid sample (float32)."""
    lobe = size // 3  # the sample pixel is the filter's centre pixel
    half_long = lobe + (lobe - 1) // 2  # half extent of the three-lobe direction
    half_mid = (lobe - 1) // 2  # half extent of the middle lobe
    half_short = lobe - 1  # half extent of the (2 * lobe - 1) wide direction
    # Dxx: three lobes (+1, -2, +1) side by side == whole box minus 3 * middle lobe.
    band = boxes.band(-half_short, half_short + 1)
    dxx = boxes.columns(band, -half_long, half_long + 1) - 3 * boxes.columns(band, -half_mid, half_mid + 1)
    # Dyy: the same stacked vertically; bands over the long and middle row ranges.
    dyy = boxes.columns(boxes.band(-half_long, half_long + 1), -half_short, half_short + 1) - 3 * (
        boxes.columns(boxes.band(-half_mid, half_mid + 1), -half_short, half_short + 1)
    )
    # Dxy: four lobe x lobe boxes around the centre, separated by the centre row/column.
    upper = boxes.band(-lobe, 0)
    lower = boxes.band(1, 1 + lobe)
    dxy = (boxes.columns(upper, -lobe, 0) - boxes.columns(upper, 1, 1 + lobe)) - (
        boxes.columns(lower, -lobe, 0) - boxes.columns(lower, 1, 1 + lobe)
    )
    # Each lobe's sum is divided by the lobe's area (OpenCV's normalisation, which Matlab's
    # detectSURFFeatures inherits), so the derivatives are differences of mean intensities.
    dxx = dxx.astype(np.float32) * np.float32(1.0 / (lobe * (2 * lobe - 1)))
    dyy = dyy.astype(np.float32) * np.float32(1.0 / (lobe * (2 * lobe - 1)))
    dxy = dxy.astype(np.float32) * np.float32(1.0 / (lobe * lobe))
    det = dxx * dyy
    dxy *= dxy
    dxy *= np.float32(0.81)
    det -= dxy
    dxx += dyy
    return det, dxx


def _valid_range(n_samples: int, step: int, extent: int, half_size: int) -> tuple[int, int]:
    """Sample index range ``[lo, hi)`` whose filter of ``half_size`` fits inside ``extent`` pixels."""
    lo = -(-half_size // step)
    hi = (extent - 1 - half_size) // step + 1
    return lo, min(hi, n_samples)


_SQUARE_3X3 = np.ones((3, 3), np.uint8)


def _octave_extrema(
    det: np.ndarray, valid: list[tuple[int, int, int, int]], threshold: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Layer, row and column of 3x3x3 maxima above ``threshold`` in the middle layers of one octave."""
    spatial_max = [cv2.dilate(layer, _SQUARE_3X3) for layer in det]
    found_layer, found_row, found_col = [], [], []
    for layer in range(1, det.shape[0] - 1):
        # The largest filter of the neighbourhood (layer + 1) must fit; one more sample for the fit.
        y_lo, y_hi, x_lo, x_hi = valid[layer + 1]
        y_lo, x_lo = max(y_lo, 1), max(x_lo, 1)
        y_hi, x_hi = min(y_hi, det.shape[1] - 1), min(x_hi, det.shape[2] - 1)
        if y_hi <= y_lo or x_hi <= x_lo:
            continue
        window = (slice(y_lo, y_hi), slice(x_lo, x_hi))
        centre = det[layer][window]
        # Spatial maxima of this layer first (full-array tests), then the two neighbouring layers at the
        # few survivors only.
        rows, cols = np.nonzero((centre > threshold) & (centre >= spatial_max[layer][window]))
        rows += y_lo
        cols += x_lo
        value = det[layer][rows, cols]
        is_max = (value >= spatial_max[layer - 1][rows, cols]) & (value >= spatial_max[layer + 1][rows, cols])
        found_layer.append(np.full(int(is_max.sum()), layer, np.intp))
        found_row.append(rows[is_max])
        found_col.append(cols[is_max])
    if not found_layer:
        empty = np.zeros(0, np.intp)
        return empty, empty, empty
    return np.concatenate(found_layer), np.concatenate(found_row), np.concatenate(found_col)


def _refine(
    det: np.ndarray, layer: np.ndarray, row: np.ndarray, col: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Quadratic fit of ``det`` around each maximum: offsets ``(dx, dy, dlayer)`` and a keep mask."""

    def at(dl: int, dy: int, dx: int) -> np.ndarray:
        return det[layer + dl, row + dy, col + dx].astype(np.float64)

    v = at(0, 0, 0)
    gx = (at(0, 0, 1) - at(0, 0, -1)) / 2
    gy = (at(0, 1, 0) - at(0, -1, 0)) / 2
    gs = (at(1, 0, 0) - at(-1, 0, 0)) / 2
    hxx = at(0, 0, 1) + at(0, 0, -1) - 2 * v
    hyy = at(0, 1, 0) + at(0, -1, 0) - 2 * v
    hss = at(1, 0, 0) + at(-1, 0, 0) - 2 * v
    hxy = (at(0, 1, 1) - at(0, 1, -1) - at(0, -1, 1) + at(0, -1, -1)) / 4
    hxs = (at(1, 0, 1) - at(1, 0, -1) - at(-1, 0, 1) + at(-1, 0, -1)) / 4
    hys = (at(1, 1, 0) - at(1, -1, 0) - at(-1, 1, 0) + at(-1, -1, 0)) / 4
    hessian = np.stack(
        [np.stack([hxx, hxy, hxs], -1), np.stack([hxy, hyy, hys], -1), np.stack([hxs, hys, hss], -1)], -2
    )
    gradient = np.stack([gx, gy, gs], -1)
    # Singular fits (flat plateaus) keep the grid position.
    determinant = np.linalg.det(hessian)
    solvable = np.abs(determinant) > 1e-12 * np.maximum(np.abs(v), 1.0) ** 3
    offset = np.zeros_like(gradient)
    if solvable.any():
        offset[solvable] = -np.linalg.solve(hessian[solvable], gradient[solvable][..., None])[..., 0]
    keep = np.all(np.abs(offset) <= 1.0, axis=1)
    return offset, keep


def detect_surf(
    gray: np.ndarray,
    threshold: float = DEFAULT_THRESHOLD,
    n_octaves: int = 3,
    n_layers: int = 4,
    max_points: int | None = None,
) -> SurfPoints:
    """Fast-Hessian keypoints of a grayscale frame (Bay et al. 2008, section 3).

    Parameters
    ----------
    gray : ndarray
        ``(H, W)`` uint8 image.
    threshold : float
        Minimum ``det(H)`` (lobe-area-normalised responses on 0..255 intensities; Matlab's scale).
    n_octaves : int
        Number of octaves (Matlab's ``NumOctaves`` default is 3).
    n_layers : int
        Filter sizes per octave (Matlab's ``NumScaleLevels`` default is 4); maxima are searched in the
        ``n_layers - 2`` middle layers.
    max_points : int or None
        Keep only the strongest ``max_points`` responses.

    Returns
    -------
    SurfPoints
        Keypoints sorted by decreasing response.
    """
    gray = _check_gray(gray)
    if n_octaves < 1 or n_layers < 3:
        raise OptionError(f"SURF needs at least 1 octave and 3 layers, got {n_octaves} and {n_layers}")
    height, width = gray.shape
    pad = filter_size(n_octaves - 1, n_layers - 1) // 2 + 2 ** (n_octaves - 1) + 1
    integral = PaddedIntegral(gray, pad, replicate=False)
    xy_parts, scale_parts, response_parts, laplacian_parts = [], [], [], []
    previous: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for octave in range(n_octaves):
        step = 2**octave
        sizes = [filter_size(octave, layer) for layer in range(n_layers)]
        boxes = _GridBoxes(integral, step, sizes[-1] // 2 + 1)
        if boxes.ny < 3 or boxes.nx < 3:
            break
        # Filter sizes shared with the previous octave sit on every other sample of its grid.
        layers = [
            (previous[size][0][::2, ::2], previous[size][1][::2, ::2])
            if size in previous
            else _hessian_layer(boxes, size)
            for size in sizes
        ]
        previous = dict(zip(sizes, layers, strict=True))
        det = np.stack([d for d, _ in layers])
        valid = []
        for size in sizes:
            y_range = _valid_range(boxes.ny, step, height, size // 2)
            x_range = _valid_range(boxes.nx, step, width, size // 2)
            valid.append((*y_range, *x_range))
        layer, row, col = _octave_extrema(det, valid, threshold)
        if layer.size == 0:
            continue
        offset, keep = _refine(det, layer, row, col)
        layer, row, col, offset = layer[keep], row[keep], col[keep], offset[keep]
        size_step = sizes[1] - sizes[0]
        filter_side = np.asarray(sizes, np.float64)[layer] + offset[:, 2] * size_step
        xy_parts.append(np.stack([(col + offset[:, 0]) * step, (row + offset[:, 1]) * step], axis=1))
        scale_parts.append(1.2 * filter_side / 9.0)
        response_parts.append(det[layer, row, col])
        trace = np.empty(layer.size, np.float32)
        for middle in np.unique(layer):
            chosen = layer == middle
            trace[chosen] = layers[middle][1][row[chosen], col[chosen]]
        laplacian_parts.append(np.where(trace >= 0, 1, -1))
    if not xy_parts:
        return SurfPoints(
            np.zeros((0, 2), np.float32),
            np.zeros(0, np.float32),
            np.zeros(0, np.float32),
            np.zeros(0, np.int8),
        )
    response = np.concatenate(response_parts).astype(np.float32)
    order = np.argsort(-response, kind="stable")
    if max_points is not None:
        order = order[: max(int(max_points), 0)]
    return SurfPoints(
        xy=np.concatenate(xy_parts).astype(np.float32)[order],
        scale=np.concatenate(scale_parts).astype(np.float32)[order],
        response=response[order],
        laplacian=np.concatenate(laplacian_parts).astype(np.int8)[order],
    )


# --------------------------------------------------------------------------------------------------------
# Haar responses, orientation, descriptor
# --------------------------------------------------------------------------------------------------------


def _haar_responses(
    integral: PaddedIntegral, x: np.ndarray, y: np.ndarray, half: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Haar wavelet responses ``(dx, dy)`` of side ``2 * half`` centred on pixel boundaries ``(x, y)``.

    ``x``, ``y`` are integer pixel-boundary coordinates (image frame); ``x``, ``y`` and ``half`` only need
    to broadcast together, so a separable grid (``x`` of shape ``(N, 1, K)``, ``y`` of ``(N, K, 1)``) costs
    index arithmetic on ``N * K`` values instead of ``N * K * K``. ``dx`` is (right half sum) - (left half
    sum), ``dy`` is (lower half) - (upper half).
    """
    table = integral.table
    n_rows, n_cols = table.shape
    flat = table.ravel()
    px = np.clip(x + integral.pad, 0, n_cols - 1)
    py = np.clip(y + integral.pad, 0, n_rows - 1)
    x_lo, x_hi = np.clip(px - half, 0, n_cols - 1), np.clip(px + half, 0, n_cols - 1)
    # Row offsets into the flattened table, on the (smaller) row-coordinate arrays.
    r_mid = py * n_cols
    r_lo = np.clip(py - half, 0, n_rows - 1) * n_cols
    r_hi = np.clip(py + half, 0, n_rows - 1) * n_cols

    top_left, top_right = flat[r_lo + x_lo], flat[r_lo + x_hi]
    bottom_left, bottom_right = flat[r_hi + x_lo], flat[r_hi + x_hi]
    top_mid, bottom_mid = flat[r_lo + px], flat[r_hi + px]
    mid_left, mid_right = flat[r_mid + x_lo], flat[r_mid + x_hi]
    # right - left and lower - upper, expanded; exact in the integer table type.
    dx = (bottom_right - top_right) + (bottom_left - top_left) - 2 * (bottom_mid - top_mid)
    dy = (bottom_right - bottom_left) + (top_right - top_left) - 2 * (mid_right - mid_left)
    return dx.astype(np.float32), dy.astype(np.float32)


def _wavelet_half(scale: np.ndarray, factor: float) -> np.ndarray:
    """Half side (>= 1 pixel) of a Haar wavelet of side ``factor * scale``."""
    return np.maximum(np.round(factor * scale / 2.0), 1.0).astype(np.int64)


_ORI_OFFSETS = np.array(
    [
        (i, j)
        for i in range(-_ORI_RADIUS, _ORI_RADIUS + 1)
        for j in range(-_ORI_RADIUS, _ORI_RADIUS + 1)
        if i * i + j * j <= _ORI_RADIUS * _ORI_RADIUS
    ],
    dtype=np.float64,
)
_ORI_WEIGHTS = np.exp(-(_ORI_OFFSETS**2).sum(1) / (2 * _ORI_SIGMA**2))


def surf_orientation(integral: PaddedIntegral, xy: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Dominant orientation (radians) of each keypoint from Haar responses in a sliding 60-degree window.

    Parameters
    ----------
    integral : PaddedIntegral
        Edge-replicated integral image of the frame.
    xy : ndarray
        ``(N, 2)`` keypoint positions.
    scale : ndarray
        ``(N,)`` SURF scales.

    Returns
    -------
    ndarray
        ``(N,)`` float32 angles in ``(-pi, pi]``, measured from +x towards +y (image rows).
    """
    n = len(scale)
    if n == 0:
        return np.zeros(0, np.float32)
    s = scale.astype(np.float64)[:, None]
    # +0.5 turns a pixel-centre position into the pixel boundary the wavelet is centred on.
    x = np.round(xy[:, :1] + 0.5 + _ORI_OFFSETS[None, :, 0] * s).astype(np.int64)
    y = np.round(xy[:, 1:] + 0.5 + _ORI_OFFSETS[None, :, 1] * s).astype(np.int64)
    dx, dy = _haar_responses(integral, x, y, _wavelet_half(scale, 4.0)[:, None])
    dx = dx * _ORI_WEIGHTS[None, :]
    dy = dy * _ORI_WEIGHTS[None, :]
    bins = (np.floor((np.arctan2(dy, dx) + np.pi) / (2 * np.pi) * _ORI_BINS).astype(np.int64)) % _ORI_BINS
    flat_bins = (bins + _ORI_BINS * np.arange(n)[:, None]).ravel()
    sum_x = np.bincount(flat_bins, dx.ravel(), minlength=n * _ORI_BINS).reshape(n, _ORI_BINS)
    sum_y = np.bincount(flat_bins, dy.ravel(), minlength=n * _ORI_BINS).reshape(n, _ORI_BINS)

    # Circular 60-degree window sums via cumulative sums over the bins repeated once.
    def window(a: np.ndarray) -> np.ndarray:
        c = np.cumsum(np.concatenate([a, a[:, :_ORI_WINDOW_BINS]], axis=1), axis=1)
        c = np.concatenate([np.zeros((n, 1)), c], axis=1)
        return c[:, _ORI_WINDOW_BINS : _ORI_WINDOW_BINS + _ORI_BINS] - c[:, :_ORI_BINS]

    wx, wy = window(sum_x), window(sum_y)
    best = np.argmax(wx * wx + wy * wy, axis=1)
    rows = np.arange(n)
    return np.arctan2(wy[rows, best], wx[rows, best]).astype(np.float32)


# Sample grid of the descriptor window in units of s: 20 x 20 samples, sub-region index of each.
_DESC_COORDS = np.arange(_DESC_SAMPLES, dtype=np.float64) - (_DESC_SAMPLES - 1) / 2.0  # -9.5 .. 9.5
_DESC_U, _DESC_V = np.meshgrid(_DESC_COORDS, _DESC_COORDS)  # u along x, v along y
_DESC_U, _DESC_V = _DESC_U.ravel(), _DESC_V.ravel()
_DESC_CELL = np.arange(_DESC_SAMPLES) // 5
_DESC_REGION = (_DESC_CELL[:, None] * 4 + _DESC_CELL[None, :]).ravel()  # row-major 4x4 sub-regions
_DESC_WEIGHTS = np.exp(-(_DESC_U**2 + _DESC_V**2) / (2 * _DESC_SIGMA**2))
_DESC_REGION_ONEHOT = np.eye(16, dtype=np.float32)[_DESC_REGION]  # (400, 16)


_LATTICE = np.arange(_DESC_SAMPLES + 2, dtype=np.float64) - (_DESC_SAMPLES + 1) / 2.0  # -10.5 .. 10.5


def _upright_haar_grid(
    integral: PaddedIntegral, xy: np.ndarray, scale: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Haar responses ``(N, 400)`` of side ``2s`` on the 20x20 sample grid of upright windows.

    As in OpenCV's SURF, the window is first reduced to a 21x21 patch of box means (boxes of side ``s``
    centred on the grid ``-10s .. 10s``); a 2x2 Haar kernel on that patch is a Haar wavelet of side ``2s``
    centred at the 20x20 sample points ``-9.5s .. 9.5s``. All box corners of a keypoint lie on one 22x22
    lattice, so each keypoint costs a single gather of 484 integral-image values.
    """
    table = integral.table
    n_rows, n_cols = table.shape
    s = scale[:, None]
    # Integral index of the box boundaries (continuous position p is table index p + 0.5).
    cols = np.round(xy[:, :1] + 0.5 + integral.pad + _LATTICE[None, :] * s).astype(np.int64)
    rows = np.round(xy[:, 1:] + 0.5 + integral.pad + _LATTICE[None, :] * s).astype(np.int64)
    np.clip(cols, 0, n_cols - 1, out=cols)
    np.clip(rows, 0, n_rows - 1, out=rows)
    corners = table.ravel()[(rows * n_cols)[:, :, None] + cols[:, None, :]]  # (N, 22, 22)
    sums = np.diff(np.diff(corners, axis=1), axis=2).astype(np.float32)  # (N, 21, 21) box sums
    widths = np.maximum(np.diff(cols, axis=1), 1).astype(np.float32)
    heights = np.maximum(np.diff(rows, axis=1), 1).astype(np.float32)
    # Box means times the nominal box area s^2, so responses keep the integral-image scale.
    means = sums * ((s * s).astype(np.float32)[:, :, None] / (heights[:, :, None] * widths[:, None, :]))
    left_right = means[:, :, 1:] - means[:, :, :-1]  # (N, 21, 20)
    up_down = means[:, 1:, :] - means[:, :-1, :]  # (N, 20, 21)
    dx = left_right[:, 1:, :] + left_right[:, :-1, :]
    dy = up_down[:, :, 1:] + up_down[:, :, :-1]
    n = len(scale)
    return dx.reshape(n, -1), dy.reshape(n, -1)


_PATCH = np.arange(_DESC_SAMPLES + 1, dtype=np.float64) - _DESC_SAMPLES / 2.0  # -10 .. 10
_PATCH_U, _PATCH_V = (a.ravel() for a in np.meshgrid(_PATCH, _PATCH))


def _rotated_haar_grid(
    integral: PaddedIntegral, xy: np.ndarray, scale: np.ndarray, orientation: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Haar responses ``(N, 400)`` of side ``2s`` on the 20x20 grid of windows rotated by ``orientation``.

    The rotated window is resampled into a 21x21 patch (box means of side ``round(s)`` at the rotated
    patch centres ``-10s .. 10s``), then 2x2 Haar kernels on the patch give the responses already in the
    keypoint's frame, as OpenCV's SURF does on its rotated patch.
    """
    table = integral.table
    n_rows, n_cols = table.shape
    flat = table.ravel()
    n = len(scale)
    s = scale[:, None]
    cos, sin = np.cos(orientation)[:, None], np.sin(orientation)[:, None]
    u, v = _PATCH_U[None, :] * s, _PATCH_V[None, :] * s
    centre_x = xy[:, :1] + integral.pad + u * cos - v * sin
    centre_y = xy[:, 1:] + integral.pad + u * sin + v * cos
    side = np.maximum(np.round(scale), 1.0)[:, None]
    # Box [c - side/2, c + side/2) in continuous coordinates; table index = position + 0.5.
    x0 = np.clip(np.round(centre_x - side / 2 + 0.5), 0, n_cols - 1).astype(np.int64)
    y0 = np.clip(np.round(centre_y - side / 2 + 0.5), 0, n_rows - 1).astype(np.int64)
    x1 = np.clip(x0 + side.astype(np.int64), 0, n_cols - 1)
    y1 = np.clip(y0 + side.astype(np.int64), 0, n_rows - 1)
    r0, r1 = y0 * n_cols, y1 * n_cols
    sums = (flat[r1 + x1] - flat[r0 + x1] - flat[r1 + x0] + flat[r0 + x0]).astype(np.float32)
    area = np.maximum((x1 - x0) * (y1 - y0), 1).astype(np.float32)
    patch = (sums * ((s * s).astype(np.float32) / area)).reshape(n, _DESC_SAMPLES + 1, _DESC_SAMPLES + 1)
    left_right = patch[:, :, 1:] - patch[:, :, :-1]
    up_down = patch[:, 1:, :] - patch[:, :-1, :]
    dx = left_right[:, 1:, :] + left_right[:, :-1, :]
    dy = up_down[:, :, 1:] + up_down[:, :, :-1]
    return dx.reshape(n, -1), dy.reshape(n, -1)


def descriptor_half_extent(scale: np.ndarray, oriented: bool) -> np.ndarray:
    """Half side, in pixels, of the image square a keypoint's descriptor samples (window plus wavelet)."""
    reach = 10.0 * np.sqrt(2.0) if oriented else 10.0
    return reach * scale + scale + 1.0


def descriptor_fits(
    xy: np.ndarray, scale: np.ndarray, shape: tuple[int, int], oriented: bool, max_outside: float = 0.5
) -> np.ndarray:
    """Which keypoints have a descriptor window mostly inside the frame.

    A keypoint is kept when its descriptor square reaches at most ``max_outside`` of its half side beyond
    the frame on any edge (samples there read the edge-replicated border, as OpenCV does).

    Parameters
    ----------
    xy : ndarray
        ``(N, 2)`` positions.
    scale : ndarray
        ``(N,)`` SURF scales.
    shape : tuple of int
        ``(H, W)`` of the frame.
    oriented : bool
        Whether the window may be rotated (its reach grows by sqrt(2)).
    max_outside : float
        Allowed fraction of the half side outside the frame.

    Returns
    -------
    ndarray
        ``(N,)`` bool.
    """
    height, width = shape
    margin = (1.0 - max_outside) * descriptor_half_extent(np.asarray(scale, np.float64), oriented)
    x, y = xy[:, 0], xy[:, 1]
    return (x >= margin) & (y >= margin) & (x <= width - 1 - margin) & (y <= height - 1 - margin)


def describe_surf(
    gray: np.ndarray,
    xy: np.ndarray,
    scale: np.ndarray,
    orientation: np.ndarray | None = None,
    integral: PaddedIntegral | None = None,
) -> np.ndarray:
    """SURF-64 descriptors of keypoints (Bay et al. 2008, section 4.1).

    Parameters
    ----------
    gray : ndarray
        ``(H, W)`` uint8 image.
    xy : ndarray
        ``(N, 2)`` positions.
    scale : ndarray
        ``(N,)`` SURF scales.
    orientation : ndarray or None
        ``(N,)`` angles in radians; ``None`` or zeros gives upright (U-SURF) descriptors.
    integral : PaddedIntegral or None
        A precomputed edge-replicated integral image of ``gray`` with enough padding.

    Returns
    -------
    ndarray
        ``(N, 64)`` float32 unit-length descriptors, 4 values ``(sum dx, sum dy, sum |dx|, sum |dy|)`` per
        sub-region, sub-regions in row-major order.
    """
    gray = _check_gray(gray)
    xy = np.asarray(xy, np.float64).reshape(-1, 2)
    scale = np.asarray(scale, np.float64).ravel()
    n = len(scale)
    if n == 0:
        return np.zeros((0, 64), np.float32)
    upright = orientation is None or not np.any(orientation)
    if integral is None:
        reach = int(np.ceil(descriptor_half_extent(scale, not upright).max())) + 2
        integral = PaddedIntegral(gray, reach, replicate=True)
    if upright:
        dx, dy = _upright_haar_grid(integral, xy, scale)
    else:
        dx, dy = _rotated_haar_grid(integral, xy, scale, np.asarray(orientation, np.float64))
    weights = _DESC_WEIGHTS.astype(np.float32)[None, :]
    dx, dy = dx * weights, dy * weights
    # Per sub-region sums as one matrix product per statistic: (N, 400) @ (400, 16).
    onehot = _DESC_REGION_ONEHOT
    descriptor = np.stack([dx @ onehot, dy @ onehot, np.abs(dx) @ onehot, np.abs(dy) @ onehot], axis=2)
    descriptor = descriptor.reshape(n, 64)
    norm = np.linalg.norm(descriptor, axis=1, keepdims=True)
    return (descriptor / np.maximum(norm, 1e-12)).astype(np.float32)
