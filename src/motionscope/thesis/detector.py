"""The ``thesis`` detector: the thesis's Chapter 3 detection method, stage by stage.

Per frame pair (reference = frame 1, current = frame 2), all at processing size:

1. contrast (3.1): :func:`motionscope.contrast.auto_contrast` on both frames;
2. edges (3.2, off by default): keypoints are detected on an edge map when ``edge_filter`` is set;
3. keypoints (3.3): SURF (by default) keypoints and descriptors in both frames; those of the current
   frame are kept for the next pair when it uses it as reference;
4. camera (3.4): descriptor matches + RANSAC similarity -> camera shift, angle, direction, transform;
5. flow (3.5): NCC patch matching of every frame-1 keypoint, searched around its camera-predicted
   position (``flow_search=window``) or over the whole frame 2 (``full``);
6. outliers (3.6): the thesis's elimination rules, skipped when the points are bunched;
7. clustering (3.7): adaptive radius clustering of the surviving points (frame-2 positions);
   each cluster is one detection, its box grown by ``box_margin`` px (at 640 px width).

The camera's ``diagnostics`` carry the Table 4-1 columns (frame size, keypoints detected, computation
time, camera shift and angle, intra search radius, centroid displacement limit) and the elimination
counts.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..contrast import auto_contrast
from ..detector import DetectorOutput, FrameInput
from ..errors import OptionError
from ..results import Detection
from . import keypoints as keypoint_stage
from .camera import CameraShift, apply_transform, estimate_camera_shift, to_camera_motion
from .clustering import Clusters, adaptive_radii, cluster_points
from .edges import EDGE_METHODS, edge_filter
from .flow import WINDOW_RADIUS_AT_640, Flow, keypoint_flow, scaled_radius
from .outliers import ALL_RULES, Elimination, eliminate_outliers

#: The largest threshold the keypoint detectors' float32 responses can be compared with.
FLOAT32_MAX = float(np.finfo(np.float32).max)

STAGES = ("contrast", "edges", "keypoints", "camera", "flow", "outliers", "clustering")


@dataclass
class ThesisSettings:
    """Settings of the thesis detector (each can be set with ``--set key=value``).

    Attributes
    ----------
    auto_contrast : bool
        Equalise dark frames first (3.1).
    edge_filter : str
        Detect keypoints on this edge map: none, sobel, prewitt, canny, zerocross (3.2).
    keypoint_method : str
        Keypoint detector for :func:`motionscope.thesis.keypoints.detect_keypoints` (surf, sift, harris...).
    max_keypoints : int
        Keep at most this many strongest keypoints per frame (0 = no limit).
    keypoint_threshold : float
        Detector threshold (0 = the method's default).
    match_ratio : float
        Lowe ratio for descriptor matching (3.4).
    camera_ransac_px : float
        RANSAC reprojection threshold of the similarity fit, px.
    flow_method : str
        ncc (thesis) or lk.
    flow_search : str
        window (around the camera prediction, fast) or full (whole frame 2, thesis).
    patch_radius : int
        NCC patch is ``(2p+1)^2`` (thesis p = 7).
    window_radius : int
        Search radius around the prediction, px (0 = 24 px at 640 px width, scaled).
    min_ncc : float
        Flow vectors with a lower NCC peak are invalid (thesis: no limit, -1).
    rules : str
        Comma-separated elimination rules (camera_length, too_long, angle_0, angle_90, camera_residual).
    dominant : str
        Length rule 1 compares against: flow_mode (thesis code) or camera_shift (thesis text).
    min_coverage : float
        Elimination is skipped when the points cover less than this fraction of the frame.
    residual_tolerance : float
        camera_residual rule distance, px.
    radii_from : str
        Points whose mean pairwise distance sets the clustering radii: ``all`` valid flow points
        (matches Table 4-1's 120-186 px limits at 640 px) or ``kept`` (only the points being clustered,
        as in the Figure 3-22 example, 53 px).
    min_cluster_points : int
        Clusters with fewer points are rejected (2 = reject only points with no neighbour).
    box_margin : float
        Detection boxes grow by this many px at 640 px width (keypoints sit inside the object).
    figures : bool
        Return the data for the four thesis figure panels.
    """

    auto_contrast: bool = True
    edge_filter: str = "none"
    keypoint_method: str = "surf"
    max_keypoints: int = 500
    keypoint_threshold: float = 0.0
    match_ratio: float = 0.8
    camera_ransac_px: float = 3.0
    flow_method: str = "ncc"
    flow_search: str = "window"
    patch_radius: int = 7
    window_radius: int = 0
    min_ncc: float = -1.0
    rules: str = "camera_length,too_long,angle_0,angle_90"
    dominant: str = "flow_mode"
    min_coverage: float = 0.2
    residual_tolerance: float = 1.5
    radii_from: str = "all"
    min_cluster_points: int = 2
    box_margin: float = 7.0
    figures: bool = False

    def rule_tuple(self) -> tuple[str, ...]:
        """The elimination rules as a tuple ('' or 'none' = no rules)."""
        text = self.rules.strip().lower()
        if text in ("", "none"):
            return ()
        return tuple(r.strip() for r in text.split(",") if r.strip())

    def validate(self) -> None:
        """Raise :class:`OptionError` for values out of range or unknown names.

        Names are read in any case and without surrounding blanks (``--set flow_method=NCC``), and
        kept that way, so the steps compare them as given here.
        """
        for name in (
            "edge_filter",
            "keypoint_method",
            "flow_method",
            "flow_search",
            "radii_from",
            "dominant",
        ):
            setattr(self, name, str(getattr(self, name)).strip().lower())
        if self.keypoint_method not in keypoint_stage.KEYPOINT_METHODS:
            raise OptionError(
                f"keypoint_method must be one of {', '.join(keypoint_stage.KEYPOINT_METHODS)}, "
                f"got {self.keypoint_method!r}"
            )
        if self.edge_filter not in EDGE_METHODS:
            raise OptionError(
                f"edge_filter must be one of {', '.join(EDGE_METHODS)}, got {self.edge_filter!r}"
            )
        if self.flow_method not in ("ncc", "lk"):
            raise OptionError(f"flow_method must be ncc or lk, got {self.flow_method!r}")
        if self.flow_search not in ("window", "full"):
            raise OptionError(f"flow_search must be window or full, got {self.flow_search!r}")
        unknown = set(self.rule_tuple()) - set(ALL_RULES)
        if unknown:
            raise OptionError(f"unknown elimination rules {sorted(unknown)}; known: {', '.join(ALL_RULES)}")
        if self.radii_from not in ("all", "kept"):
            raise OptionError(f"radii_from must be all or kept, got {self.radii_from!r}")
        if self.dominant not in ("flow_mode", "camera_shift"):
            raise OptionError(f"dominant must be flow_mode or camera_shift, got {self.dominant!r}")
        checks = [
            (self.max_keypoints >= 0, "max_keypoints must be >= 0"),
            # compared with float32 responses: a larger one is no threshold but an overflow
            (
                0 <= self.keypoint_threshold <= FLOAT32_MAX,
                f"keypoint_threshold must be in [0, {FLOAT32_MAX:.3g}]",
            ),
            (0 < self.match_ratio <= 1, "match_ratio must be in (0, 1]"),
            (self.camera_ransac_px > 0, "camera_ransac_px must be > 0"),
            (1 <= self.patch_radius <= 64, "patch_radius must be in 1..64"),
            (0 <= self.window_radius <= 1000, "window_radius must be in 0..1000"),
            (-1 <= self.min_ncc <= 1, "min_ncc must be in [-1, 1]"),
            (0 <= self.min_coverage <= 1, "min_coverage must be in [0, 1]"),
            (self.residual_tolerance >= 0, "residual_tolerance must be >= 0"),
            (self.min_cluster_points >= 1, "min_cluster_points must be >= 1"),
            (self.box_margin >= 0, "box_margin must be >= 0"),
        ]
        for ok, message in checks:
            if not ok:
                raise OptionError(message)


@dataclass
class _FrameFeatures:
    """Keypoints and descriptors of one (contrast-adjusted) frame, cached for the next pair."""

    index: int
    gray: np.ndarray
    keypoints: object
    descriptors: np.ndarray
    equalised: bool


class ThesisDetector:
    """Detector protocol implementation of the thesis method (see module docstring)."""

    name = "thesis"

    def __init__(self, settings: ThesisSettings | None = None):
        self.settings = settings or ThesisSettings()
        self.settings.validate()
        self._cache: _FrameFeatures | None = None

    def reset(self) -> None:
        self._cache = None

    def _features(self, frame: FrameInput, timings: dict[str, float]) -> _FrameFeatures:
        """Contrast, edges, keypoints and descriptors of a frame (reused when cached)."""
        if (
            self._cache is not None
            and self._cache.index == frame.index
            and self._cache.gray.shape == frame.gray.shape
        ):
            return self._cache
        s = self.settings
        t0 = time.perf_counter()
        gray, equalised = frame.gray, False
        if s.auto_contrast:
            result = auto_contrast(frame.gray)
            gray, equalised = result.image, bool(result.equalised)
        t1 = time.perf_counter()
        detect_on = edge_filter(gray, s.edge_filter) if s.edge_filter != "none" else gray
        t2 = time.perf_counter()
        keypoints = keypoint_stage.detect_keypoints(
            detect_on,
            s.keypoint_method,
            max_points=s.max_keypoints or None,
            threshold=s.keypoint_threshold or None,
        )
        keypoints, descriptors = keypoint_stage.describe_keypoints(gray, keypoints, s.keypoint_method)
        t3 = time.perf_counter()
        for name, dt in (("contrast", t1 - t0), ("edges", t2 - t1), ("keypoints", t3 - t2)):
            timings[name] += dt * 1e3
        return _FrameFeatures(frame.index, gray, keypoints, descriptors, equalised)

    def process(self, current: FrameInput, reference: FrameInput | None) -> DetectorOutput:
        s = self.settings
        timings = dict.fromkeys(STAGES, 0.0)
        start = time.perf_counter()
        if reference is None:
            self._cache = self._features(current, timings)
            return DetectorOutput(timings_ms=timings)
        f1 = self._features(reference, timings)
        f2 = self._features(current, timings)
        self._cache = f2
        h, w = current.gray.shape

        t = time.perf_counter()
        camera = estimate_camera_shift(
            f1.keypoints,
            f1.descriptors,
            f2.keypoints,
            f2.descriptors,
            s.match_ratio,
            ransac_threshold=s.camera_ransac_px,
        )
        timings["camera"] = (time.perf_counter() - t) * 1e3

        t = time.perf_counter()
        points1 = np.asarray(f1.keypoints.xy, np.float32).reshape(-1, 2)
        predicted = apply_transform(camera.transform, points1)
        radius = s.window_radius or scaled_radius(WINDOW_RADIUS_AT_640, w)
        flow = keypoint_flow(
            f1.gray, f2.gray, points1, s.flow_method, s.patch_radius, s.flow_search, radius, predicted
        )
        if s.min_ncc > -1:
            flow.valid &= flow.score >= s.min_ncc
        timings["flow"] = (time.perf_counter() - t) * 1e3

        t = time.perf_counter()
        elimination = eliminate_outliers(
            flow,
            camera,
            s.rule_tuple(),
            (h, w),
            s.min_coverage,
            s.dominant,
            residual_tolerance=s.residual_tolerance,
        )
        timings["outliers"] = (time.perf_counter() - t) * 1e3

        t = time.perf_counter()
        kept = flow.subset(elimination.keep)
        radii_points = kept.points2 if s.radii_from == "kept" else flow.points2[flow.valid]
        radius_in, limit = adaptive_radii(radii_points, w)
        clusters = cluster_points(kept.points2, radius_in, limit, s.min_cluster_points)
        detections = self._detections(kept, predicted[elimination.keep], clusters, (h, w))
        timings["clustering"] = (time.perf_counter() - t) * 1e3

        mask = np.zeros((h, w), np.uint8)
        for d in detections:
            x1, y1, x2, y2 = (int(round(v)) for v in d.box)
            mask[y1:y2, x1:x2] = 255
        total_ms = (time.perf_counter() - start) * 1e3
        diagnostics = {
            "frame_size": [h, w],
            "keypoints_detected": len(points1),
            "keypoints_frame2": int(len(f2.keypoints.xy)),
            "computation_time_ms": total_ms,
            "camera_shift": float(camera.shift),
            "camera_shift_angle": float(camera.angle),
            "intra_search_radius": float(radius_in),
            "centroid_disp_limit": float(limit),
            "elimination_counts": dict(elimination.counts),
            "elimination_skipped": bool(elimination.skipped),
            "point_spread": float(elimination.spread),
            "dominant_length": float(elimination.dominant_length),
            "vectors_kept": int(elimination.keep.sum()),
            "clusters": len(clusters),
            "equalised": [bool(f1.equalised), bool(f2.equalised)],
        }
        output = DetectorOutput(
            detections=detections, camera=to_camera_motion(camera, diagnostics), mask=mask, timings_ms=timings
        )
        if s.figures:
            output.figures = {
                "thesis": thesis_figure_data(flow, elimination, kept, clusters, detections, camera, (h, w))
            }
        return output

    def _detections(
        self, kept: Flow, predicted: np.ndarray, clusters: Clusters, shape: tuple[int, int]
    ) -> list[Detection]:
        """One detection per cluster: padded box, mean residual motion, score from NCC and support."""
        h, w = shape
        margin = self.settings.box_margin * w / 640.0
        residual = kept.points2 - predicted
        detections = []
        for k in range(len(clusters)):
            member = clusters.labels == k
            x1, y1, x2, y2 = clusters.boxes[k]
            box = (
                float(max(0.0, x1 - margin)),
                float(max(0.0, y1 - margin)),
                float(min(w, x2 + 1 + margin)),
                float(min(h, y2 + 1 + margin)),
            )
            n = int(member.sum())
            ncc = float(np.clip(np.mean(kept.score[member]), 0.0, 1.0))
            # More supporting vectors -> more confidence; 5 vectors give ~63 % of the NCC quality.
            score = ncc * (1.0 - np.exp(-n / 5.0))
            motion = residual[member].mean(axis=0)
            detections.append(
                Detection(
                    box=box,
                    score=float(score),
                    motion=(float(motion[0]), float(motion[1])),
                    points=n,
                    why=f"cluster of {n} flow vectors left after outlier elimination",
                )
            )
        return detections


def thesis_figure_data(
    flow: Flow,
    elimination: Elimination,
    kept: Flow,
    clusters: Clusters,
    detections: list[Detection],
    camera: CameraShift,
    shape: tuple[int, int],
) -> dict:
    """What :func:`motionscope.thesis.figures.render_thesis_panels` needs, in processing pixels."""
    valid = flow.valid
    return {
        "frame_size": [int(shape[1]), int(shape[0])],
        "flow_points1": flow.points1[valid],
        "flow_points2": flow.points2[valid],
        "kept_points1": kept.points1,
        "kept_points2": kept.points2,
        "cluster_labels": clusters.labels,
        "boxes": np.array([d.box for d in detections], np.float64).reshape(-1, 4),
        "counts": dict(elimination.counts),
        "skipped": bool(elimination.skipped),
        "camera_shift": float(camera.shift),
        "camera_angle": float(camera.angle),
        "camera_direction": camera.direction,
    }
