"""Adaptive clustering (thesis 3.7): known layouts give known clusters."""

from __future__ import annotations

import numpy as np

from motionscope.thesis.clustering import adaptive_radii, cluster_points

CENTRES = np.array([[100.0, 100.0], [400.0, 100.0], [250.0, 300.0]])
LONERS = np.array([[600.0, 20.0], [20.0, 340.0], [600.0, 340.0]])


def _blobs():
    rng = np.random.default_rng(4)
    blobs = np.concatenate([c + rng.normal(0, 5, (20, 2)) for c in CENTRES])
    return np.concatenate([blobs, LONERS])


def test_three_blobs_and_rejected_loners():
    points = _blobs()
    clusters = cluster_points(points, intra_search_radius=20, centroid_disp_limit=60)
    assert len(clusters) == 3
    assert (clusters.labels[-3:] == -1).all()
    assert (clusters.labels[:-3] >= 0).all()
    assert sorted(clusters.sizes.tolist()) == [20, 20, 20]
    # Each blob's points share one label, and the centroid sits at the blob centre.
    for b, centre in enumerate(CENTRES):
        labels = clusters.labels[20 * b : 20 * (b + 1)]
        assert len(set(labels.tolist())) == 1
        np.testing.assert_allclose(clusters.centroids[labels[0]], centre, atol=3)
        box = clusters.boxes[labels[0]]
        assert box[0] <= centre[0] <= box[2] and box[1] <= centre[1] <= box[3]


def test_close_centroids_merge():
    clusters = cluster_points(_blobs(), intra_search_radius=20, centroid_disp_limit=310)
    # Blobs 0-1 are 300 apart, 0-2 and 1-2 ~250: everything merges into one.
    assert len(clusters) == 1 and clusters.sizes[0] == 60


def _l_shapes(gap: float):
    steps = np.arange(0, 11, 2.0)
    a = np.concatenate([np.stack([steps, 0 * steps], 1), np.stack([0 * steps, steps], 1)])  # box [0,0,10,10]
    b = np.concatenate([np.stack([20 + 0 * steps, 10 + steps], 1), np.stack([10 + steps, 20 + 0 * steps], 1)])
    return np.concatenate([a, b + gap])  # b's box is [10,10,20,20] shifted by gap


def test_touching_boxes_merge_and_apart_boxes_do_not():
    touching = cluster_points(_l_shapes(0.0), intra_search_radius=3, centroid_disp_limit=5)
    assert len(touching) == 1
    np.testing.assert_array_equal(touching.boxes[0], [0, 0, 20, 20])
    apart = cluster_points(_l_shapes(1.0), intra_search_radius=3, centroid_disp_limit=5)
    assert len(apart) == 2


def test_empty_and_all_loners():
    assert len(cluster_points(np.zeros((0, 2)), 10, 10)) == 0
    loners = cluster_points(LONERS, 10, 10)
    assert len(loners) == 0 and (loners.labels == -1).all()


def test_adaptive_radii_scale_with_width():
    two = np.array([[0.0, 0.0], [100.0, 0.0]])
    assert adaptive_radii(two, 640) == (70.0, 100.0)
    assert adaptive_radii(two, 1280) == (40.0, 100.0)
    radius, limit = adaptive_radii(np.array([[0.0, 0.0], [20.0, 0.0]]), 640)
    assert (radius, limit) == (10.0, 20.0)  # floored at 10 px


def test_large_input_is_vectorised_and_fast():
    import time

    rng = np.random.default_rng(0)
    points = rng.uniform(0, 640, (5000, 2))
    t = time.perf_counter()
    radius, limit = adaptive_radii(points, 640)
    cluster_points(points, 15, 20)
    assert time.perf_counter() - t < 5.0
    assert 250 < limit < 350  # mean distance of uniform points in a 640 square is ~0.52 x 640
