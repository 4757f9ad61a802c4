"""The ``default`` detector: dense flow, homography ego-motion, residual evidence, colour fill, tracking.

:class:`DefaultDetector` runs these named steps per frame (:mod:`motionscope.motion.steps`; each reads one
settings group of :mod:`motionscope.motion.settings`, and the sequence's state is one
:class:`~motionscope.motion.steps.SequenceState`). The working size follows the frame and ``min_object``
(:func:`~motionscope.motion.steps.working_size`); the mask is upsampled at the end.

1. prepare frames (``frame``): reduced to the working size, dark frames equalised (thesis 3.1,
   :func:`motionscope.contrast.auto_contrast`);
2. estimate motion (``motion``): DIS optical flow current -> reference at the working size (its finest
   pyramid level ``flow_finest_scale``), after pre-warping the reference with the predicted camera motion
   (:mod:`motionscope.motion.flow`); a robust homography fitted to grid samples of the flow, last
   frame's objects left out (:mod:`motionscope.motion.camera`); ``reliable`` is False when too few
   samples agree or the matrix is implausible. The same against a second, long baseline (``long_gap``
   frames back, homography chained from the one-frame fits);
3. accumulate evidence (``evidence``): residual flow / background noise -> probability, weighted by
   texture (flow is meaningless in flat areas) and by whether the flow explains the pixel better than
   the camera; the long baseline makes slow objects stand out (believed where the short residual is
   unusual too, or is what the long one predicts at constant velocity, so fast objects leave no trail);
   the result is accumulated over frames, carried along the flow (:mod:`motionscope.motion.evidence`);
4. find regions (``regions``): thresholded evidence, cleaned, split into regions (nearby blobs merged);
   an object-vs-surroundings colour model re-decides the pixels around each region (fills the object,
   removes the flow's halo) and tightens the boxes; each box is then shrunk towards the region's
   confidently moving core (evidence >= ``core_level``) (:mod:`motionscope.motion.regions`);
5. refine the mask (``mask``): the colour-filled score re-decided inside the boxes' stricter cores
   (``mask_core_level``) by a second colour model learnt from that score (``mask_hug``: it takes the
   background right next to the object into the background model, so the flow's halo drops out); each
   box's score is rescaled so that ``hug_threshold`` acts as a level relative to the box's own peak
   (``hug_relative``), small enclosed holes the first colour model calls object are filled
   (``hole_fraction``) (:mod:`motionscope.motion.refine`);
6. track (``tracking``): regions -> boxes with ``track_id`` (:mod:`motionscope.motion.tracking`); boxes
   on one tracked object are merged, a track is reported once it has been seen ``min_hits`` times and
   only while its running mean evidence is at least ``min_track_score`` plus ``track_score_background``
   times the frame's mean evidence outside all regions (the gate rises on a noisy background);
7. report the mask (``mask``): parts much weaker than the frame's strongest are dropped
   (``component_level``; the best part inside each reported box is kept, hence after tracking), and the
   score is interpolated to full size and thresholded there. None of the mask steps changes the boxes;
8. fit the boxes (``boxes_from_mask``, after tracking: the tracker's state keeps the evidence boxes):
   each reported box becomes the bounding box of the reported mask inside it, less the box's cast
   shadow (``cut_shadows``, :mod:`motionscope.motion.shadows`), and with
   ``split_parts`` each separate part of that mask its own box
   (:func:`~motionscope.motion.regions.fit_boxes_to_mask`);
9. snap the mask (``snap_radius``): its outline, interpolated from the working size and so a working
   pixel or two off the object's edge, is moved onto the frame's edges around each box by a guided
   filter of the mask by the gray frame (:func:`~motionscope.mask_edges.snap_mask_to_edges`);
   after the boxes are fitted, so it changes the mask only.

The working size follows the frame: an object of ``min_object`` frame px is ``object_work_px``
working px (:func:`~motionscope.motion.steps.working_size`). A frame that repeats the last distinct
one (``duplicate_level``) gets its result again.

Online: the output for frame ``t`` depends only on frames up to ``t``.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..boxes import mask_within
from ..detector import DetectorOutput, FrameInput, MotionField
from ..errors import OptionError
from ..results import CameraMotion, Detection
from .camera import HOMOGRAPHY_METHODS, CameraFit, scale_transform, summarise_transform
from .flow import DIS_PRESETS
from .regions import Region, fit_boxes_to_mask
from .settings import (
    GROUPS,
    SETTING_GROUP,
    DefaultSettings,
    EvidenceSettings,
    FrameSettings,
    MaskSettings,
    MotionSettings,
    RegionSettings,
    TrackSettings,
)
from .steps import (
    FoundRegions,
    MotionEstimator,
    SequenceState,
    WorkingFrames,
    accumulate_evidence,
    find_fixed_pixels,
    find_regions,
    forget_old,
    history_length,
    prepare_frames,
    refine_mask,
    repeats_frame,
    report_mask,
    snap_reported_mask,
    track_regions,
)

__all__ = [
    "GROUPS",
    "SETTING_GROUP",
    "DefaultDetector",
    "DefaultSettings",
    "EvidenceSettings",
    "FrameSettings",
    "MaskSettings",
    "MotionSettings",
    "RegionSettings",
    "TrackSettings",
]


class DefaultDetector:
    """Online moving-object detector for moving cameras (see module docstring).

    Composes the steps of :mod:`motionscope.motion.steps`; what it carries from frame to frame is one
    :class:`~motionscope.motion.steps.SequenceState` (:attr:`state`), which :meth:`reset` replaces.

    Parameters
    ----------
    settings : DefaultSettings
    """

    name = "default"

    def __init__(self, settings: DefaultSettings | None = None) -> None:
        self.settings = settings or DefaultSettings()
        s = self.settings
        for key in ("flow_preset", "aux_flow_preset", "back_flow_preset"):
            if getattr(s, key) not in DIS_PRESETS:
                raise OptionError(f"{key} must be one of {sorted(DIS_PRESETS)}")
        if s.camera_method not in HOMOGRAPHY_METHODS:
            raise OptionError(f"camera_method must be one of {sorted(HOMOGRAPHY_METHODS)}")
        self.motion = MotionEstimator(s.motion)
        self.state = self._fresh_state()

    def _fresh_state(self) -> SequenceState:
        s = self.settings
        return SequenceState.fresh(s.evidence, s.tracking)

    def reset(self) -> None:
        """Forget evidence, tracks and kept frames: a fresh :class:`~motionscope.motion.steps.SequenceState`."""
        self.state = self._fresh_state()

    def process(self, current: FrameInput, reference: FrameInput | None) -> DetectorOutput:
        """Detect moving objects in ``current`` given the ``reference`` frame (see the Detector protocol).

        A frame that repeats the last distinct one (``duplicate_level``) gets that frame's result; a
        reference that was such a repeat is replaced by the frame it repeated.
        """
        state = self.state
        level = self.settings.frame.duplicate_level
        if reference is not None and reference.index in state.repeated:
            reference = state.repeated[reference.index]
        last = state.distinct
        if (
            level > 0
            and reference is not None
            and last is not None
            and state.distinct_output is not None
            and repeats_frame(current.gray, last.gray, level)
        ):
            state.repeated[current.index] = last
            forget_old(state.repeated, history_length(self.settings.motion))
            previous = state.distinct_output
            # No motion field: the appearance cue must not count the same motion twice.
            return dataclasses.replace(
                previous,
                detections=list(previous.detections),
                timings_ms={"resize": 0.0},
                motion=None,
                repeats=last.index,
            )
        out = self._process(current, reference)
        state.distinct, state.distinct_output = current, out
        return out

    def _process(self, current: FrameInput, reference: FrameInput | None) -> DetectorOutput:
        s = self.settings
        state = self.state
        timings: dict[str, float] = {}
        t0 = time.perf_counter()
        frames = prepare_frames(
            current,
            reference,
            s.frame,
            state.frames,
            colour=s.regions.colour_fill,
            keep=history_length(s.motion),
        )
        timings["resize"] = (time.perf_counter() - t0) * 1000
        if frames is None:
            return DetectorOutput(mask=np.zeros(current.gray.shape, np.uint8), timings_ms=timings)

        motion = self.motion.estimate(frames, state, s.motion, timings)  # times flow, camera
        t1 = time.perf_counter()
        fixed = find_fixed_pixels(motion, frames, current.gray, state, s.evidence)
        evidence = accumulate_evidence(motion, frames, s.evidence, state.evidence, timings, fixed)
        found = find_regions(evidence, frames, s.regions)
        state.last_mask = found.mask  # left out of the next frame's camera fit
        score = refine_mask(frames, found, evidence.accumulated, s.mask)
        t4 = time.perf_counter()
        # "segmentation" is accumulation, regions and mask refinement, as in 0.1: the per-baseline
        # probabilities are timed as "evidence" and "evidence_long".
        checks = timings.get("evidence", 0.0) + timings.get("evidence_long", 0.0)
        timings["segmentation"] = (t4 - t1) * 1000 - checks

        short = motion.short
        tracked = track_regions(
            found,
            short.residual,
            short.fit.transform,
            frames.scale,
            evidence.accumulated,
            state.tracker,
            s.tracking,
        )
        t5 = time.perf_counter()
        timings["tracking"] = (t5 - t4) * 1000

        mask = report_mask(score, evidence.accumulated, tracked.boxes, frames.full_size, s.mask)
        detections = tracked.detections
        shadows_ms = 0.0
        if s.regions.boxes_from_mask and detections:
            box_mask = mask
            if s.regions.cut_shadows:
                t6 = time.perf_counter()
                r = s.regions
                boxes = [d.box for d in detections]
                ids = [d.track_id for d in detections]
                free = state.shadow_cuts.free_boxes(
                    mask, current.bgr, boxes, ids, current.index, r.shadow_low, r.shadow_high, r.shadow_chroma
                )
                box_mask = mask_within(mask, boxes, free)
                shadows_ms = (time.perf_counter() - t6) * 1000
                timings["shadows"] = shadows_ms
            detections = boxes_from_mask(detections, box_mask, frames, s.regions, short.residual)
        mask = snap_reported_mask(mask, current.gray, detections, frames, s.mask)
        camera = camera_motion(short.fit, frames)
        timings["upsample"] = (time.perf_counter() - t5) * 1000 - shadows_ms
        field = MotionField(
            flow=short.flow,
            residual=short.residual,
            prewarp=short.prewarp,
            gray=frames.gray,
            noise=float(short.fit.residual_scale),
            scale=frames.scale,
            fixed=fixed,
        )
        return DetectorOutput(
            detections=detections, camera=camera, mask=mask, timings_ms=timings, motion=field
        )

    def _track(
        self,
        regions: list[Region],
        labels: np.ndarray,
        residual: np.ndarray,
        transform: np.ndarray,
        sx: float,
        sy: float,
        evidence: np.ndarray,
    ) -> tuple[list[Detection], list[tuple[int, int, int, int]]]:
        """:func:`~motionscope.motion.steps.track_regions` on this detector's tracker (for tests)."""
        found = FoundRegions(regions=regions, labels=labels, mask=labels > 0)
        tracked = track_regions(
            found, residual, transform, (sx, sy), evidence, self.state.tracker, self.settings.tracking
        )
        return tracked.detections, tracked.boxes


def boxes_from_mask(
    detections: list[Detection],
    mask: np.ndarray,
    frames: WorkingFrames,
    settings: RegionSettings,
    residual: np.ndarray | None = None,
) -> list[Detection]:
    """The reported boxes fitted to the full-size reported ``mask`` (``boxes_from_mask``, ``split_parts``).

    Parts are joined across gaps of the smallest object's size (``object_work_px`` working px, at
    least 3) and must hold at least the smallest region's area, both in frame px; with ``residual``
    (working size) a part is split off only when it moves unlike the largest part.
    """
    sx, sy = frames.scale
    object_px = frames.object_px if frames.object_px > 0 else 4.0
    close_px = max(3, int(round(object_px * sx)))
    min_pixels = max(4, int(round(0.5 * object_px**2 * sx * sy)))
    return fit_boxes_to_mask(
        detections,
        mask,
        min_pixels=min_pixels,
        split=settings.split_parts,
        close_px=close_px,
        min_fraction=settings.split_min_fraction,
        residual=residual if settings.split_motion_px >= 0 else None,
        motion_px=settings.split_motion_px,
        motion_fraction=settings.split_motion_fraction,
        rim_weight=settings.mask_box_rim,
    )


def camera_motion(fit: CameraFit, frames: WorkingFrames) -> CameraMotion:
    """The camera record of a short-baseline fit, in frame pixels."""
    ww, wh = frames.size
    sx, sy = frames.scale
    shift, angle, direction = summarise_transform(fit.transform, (wh, ww), scale=(sx + sy) / 2)
    return CameraMotion(
        shift=shift,
        angle=angle,
        direction=direction,
        transform=scale_transform(fit.transform, sx, sy).tolist(),
        model="homography",
        inliers=fit.inliers,
        reliable=fit.reliable,
        diagnostics={
            "samples": fit.samples,
            "inlier_ratio": round(fit.inlier_ratio, 4),
            "noise_px": round(fit.residual_scale * (sx + sy) / 2, 4),
            "working_size": [ww, wh],
        },
    )
