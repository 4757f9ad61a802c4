"""Adaptive radius clustering of the surviving flow points (thesis Section 3.7, Code snippets 3-14 to 3-18).

The thesis's ``clusterPoints(originalPoints, intraSearchRadius, centroid_disp_limit)`` groups points
that lie within ``intraSearchRadius`` of each other, rejects points with no neighbour, and merges
clusters whose bounding boxes overlap or touch or whose centroids are closer than
``centroid_disp_limit``. Its Matlab does this with nested loops over points; here the same result comes
from connected components of the radius graph (``scipy.spatial.cKDTree.query_pairs``), then merging on
the (few) clusters until nothing changes.

The radii adapt to the points (:func:`adaptive_radii`): ``centroid_disp_limit`` is the mean distance
between all pairs of points, and ``intraSearchRadius = centroid_disp_limit - 30`` (Table 4-1: e.g.
131 and 101 for the Lumix Bike frames). The 30 px is for 640 px wide frames and is scaled with the
width; the radius is floored at 10 px (at 640 px) so that tightly bunched points still form clusters.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist

from ..errors import InputError

#: ``intraSearchRadius = centroid_disp_limit - RADIUS_OFFSET_AT_640 * width / 640``.
RADIUS_OFFSET_AT_640 = 30.0
#: Smallest intra search radius, px at 640 px width.
MIN_RADIUS_AT_640 = 10.0
#: Mean pairwise distance is computed on at most this many points (a fixed-seed sample beyond it).
MAX_POINTS_FOR_MEAN = 2000


@dataclass
class Clusters:
    """Result of :func:`cluster_points`.

    Attributes
    ----------
    labels : ndarray
        ``(N,)`` int64 cluster index per point, ``-1`` for rejected points.
    boxes : ndarray
        ``(K, 4)`` float64 ``[x1, y1, x2, y2]`` bounding box of each cluster's points (inclusive).
    centroids : ndarray
        ``(K, 2)`` float64 mean position of each cluster's points.
    sizes : ndarray
        ``(K,)`` int64 number of points per cluster.
    """

    labels: np.ndarray
    boxes: np.ndarray
    centroids: np.ndarray
    sizes: np.ndarray

    def __len__(self) -> int:
        return len(self.boxes)


def _as_points(points: np.ndarray) -> np.ndarray:
    """``(N, 2)`` float64 x, y (empty input as ``(0, 2)``); any other shape is an error, as a reshape
    would pair coordinates up wrongly."""
    pts = np.asarray(points, np.float64)
    if pts.size and (pts.ndim != 2 or pts.shape[1] != 2):
        raise InputError(f"points must be (N, 2) x, y, got an array of shape {pts.shape}")
    if not np.all(np.isfinite(pts)):  # (SciPy's k-d tree raised its own ValueError)
        raise InputError("points must be finite: NaN or infinite coordinates given")
    return pts.reshape(-1, 2)


def adaptive_radii(points: np.ndarray, frame_width: int) -> tuple[float, float]:
    """Thesis search radii for a set of points.

    Parameters
    ----------
    points : ndarray
        ``(N, 2)`` positions.
    frame_width : int
        Frame width in px (scales the 30 px offset and the floor).

    Returns
    -------
    intra_search_radius : float
        ``max(centroid_disp_limit - 30 * w/640, 10 * w/640)``.
    centroid_disp_limit : float
        Mean pairwise distance of the points (the floor value when there are fewer than 2 points).
    """
    scale = frame_width / 640.0
    floor = MIN_RADIUS_AT_640 * scale
    pts = _as_points(points)
    if len(pts) < 2:
        return floor, floor
    if len(pts) > MAX_POINTS_FOR_MEAN:
        pts = pts[np.random.default_rng(0).choice(len(pts), MAX_POINTS_FOR_MEAN, replace=False)]
    limit = float(pdist(pts).mean())
    return max(limit - RADIUS_OFFSET_AT_640 * scale, floor), limit


def _summarise(points: np.ndarray, labels: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Boxes, centroids and sizes of clusters ``0..k-1`` (labels ``-1`` ignored), vectorised."""
    member = labels >= 0
    lab = labels[member]
    pts = points[member]
    sizes = np.bincount(lab, minlength=k)
    centroids = np.stack([np.bincount(lab, pts[:, d], minlength=k) for d in (0, 1)], axis=1) / sizes[:, None]
    lo = np.full((k, 2), np.inf)
    hi = np.full((k, 2), -np.inf)
    np.minimum.at(lo, lab, pts)
    np.maximum.at(hi, lab, pts)
    return np.hstack([lo, hi]), centroids, sizes.astype(np.int64)


def _components(n: int, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    graph = coo_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(n, n))
    return connected_components(graph, directed=False)[1]


def cluster_points(
    points: np.ndarray,
    intra_search_radius: float,
    centroid_disp_limit: float,
    min_points: int = 2,
) -> Clusters:
    """Cluster points the thesis's way: radius neighbourhoods, reject loners, merge close clusters.

    Parameters
    ----------
    points : ndarray
        ``(N, 2)`` positions.
    intra_search_radius : float
        Points within this distance of each other belong to one cluster.
    centroid_disp_limit : float
        Clusters whose centroids are closer than this are merged (as are clusters whose boxes overlap
        or touch); merging repeats until nothing changes.
    min_points : int
        Clusters with fewer points are rejected (2 = only points without any neighbour are rejected,
        as in the thesis).

    Returns
    -------
    Clusters
        Clusters ordered by decreasing size.
    """
    pts = _as_points(points)
    n = len(pts)
    empty = Clusters(np.full(n, -1, np.int64), np.zeros((0, 4)), np.zeros((0, 2)), np.zeros(0, np.int64))
    if n == 0:
        return empty
    pairs = cKDTree(pts).query_pairs(float(intra_search_radius), output_type="ndarray")
    labels = _components(n, pairs[:, 0], pairs[:, 1]).astype(np.int64)
    counts = np.bincount(labels)
    labels = np.where(counts[labels] >= max(1, min_points), labels, -1)
    if not (labels >= 0).any():
        return empty
    # Renumber surviving components 0..k-1, then merge on the cluster graph until it stops shrinking.
    _, labels_kept = np.unique(labels[labels >= 0], return_inverse=True)
    labels[labels >= 0] = labels_kept
    while True:
        k = int(labels.max()) + 1
        boxes, centroids, _ = _summarise(pts, labels, k)
        overlap = (
            (boxes[:, None, 0] <= boxes[None, :, 2])
            & (boxes[None, :, 0] <= boxes[:, None, 2])
            & (boxes[:, None, 1] <= boxes[None, :, 3])
            & (boxes[None, :, 1] <= boxes[:, None, 3])
        )
        close = np.linalg.norm(centroids[:, None] - centroids[None, :], axis=2) < centroid_disp_limit
        rows, cols = np.nonzero(np.triu(overlap | close, 1))
        if len(rows) == 0:
            break
        merged = _components(k, rows, cols)
        labels[labels >= 0] = merged[labels[labels >= 0]]
    boxes, centroids, sizes = _summarise(pts, labels, k)
    order = np.argsort(-sizes, kind="stable")
    rank = np.empty(k, np.int64)
    rank[order] = np.arange(k)
    labels[labels >= 0] = rank[labels[labels >= 0]]
    return Clusters(labels, boxes[order], centroids[order], sizes[order])
