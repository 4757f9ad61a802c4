"""The ``default`` detector: dense flow, homography ego-motion, residual evidence, colour fill, tracking.

Per frame (a working size of ``work_width`` px, the mask is upsampled at the end):

1. contrast: dark frames are equalised (thesis 3.1, :func:`motionscope.contrast.auto_contrast`);
2. flow: DIS optical flow current -> reference at ``flow_width`` (finer than the working size), after
   pre-warping the reference with the predicted camera motion (:mod:`motionscope.motion.flow`);
3. camera: robust homography fitted to grid samples of the flow, last frame's objects left out;
   ``reliable`` is False when too few samples agree or the matrix is implausible;
4. evidence: residual flow / background noise -> probability, weighted by texture (flow is
   meaningless in flat areas) and by whether the flow explains the pixel better than the camera;
   a second, long baseline (``long_gap`` frames back, homography chained from the one-frame fits)
   makes slow objects stand out (believed where the short residual is unusual too, or is what the
   long one predicts at constant velocity, so fast objects leave no trail); the result is
   accumulated over frames, carried along the flow (:mod:`motionscope.motion.evidence`);
5. mask: thresholded evidence, cleaned, split into regions (nearby blobs merged); an object-vs-
   surroundings colour model re-decides the pixels around each region (fills the object, removes the
   flow's halo) and tightens the boxes; each box is then shrunk towards the region's confidently moving
   core (evidence >= ``core_level``); the reported mask is the colour-filled score re-decided inside
   the boxes' stricter cores (``mask_core_level``) by a second colour model learnt from that score
   (``mask_hug``: it takes the background right next to the object into the background model, so
   the flow's halo drops out); each box's score is rescaled so that ``hug_threshold`` acts as a level
   relative to the box's own peak (``hug_relative``), small enclosed holes the first colour model
   calls object are filled (``hole_fraction``), parts much weaker than the frame's strongest are
   dropped (``component_level``), and the score is interpolated to full size and thresholded there.
   None of this changes the boxes;
6. tracking: regions -> boxes with ``track_id`` (:mod:`motionscope.motion.tracking`); boxes on one
   tracked object are merged, a track is reported once it has been seen ``min_hits`` times and only
   while its running mean evidence is at least ``min_track_score`` plus ``track_score_background``
   times the frame's mean evidence outside all regions (the gate rises on a noisy background).

Online: the output for frame ``t`` depends only on frames up to ``t``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import cv2
import numpy as np

from ..contrast import auto_contrast
from ..detector import DetectorOutput, FrameInput
from ..results import CameraMotion, Detection
from . import refine, tracking
from .camera import (
    HOMOGRAPHY_METHODS,
    CameraFit,
    fit_camera_homography,
    fit_second_plane,
    is_identity,
    residual_flow_planes,
    scale_transform,
    summarise_transform,
)
from .evidence import (
    EvidenceAccumulator,
    guided_filter,
    long_baseline_gate,
    motion_probability,
    photometric_support,
    residual_length,
    texture_confidence,
)
from .flow import DIS_PRESETS, DenseFlow, flow_consistency
from .regions import Region, core_region, extract_regions, tighten_region


@dataclass
class DefaultSettings:
    """Settings of the default detector (every field can be set with ``--set key=value``).

    Attributes
    ----------
    work_width : int
        Width of the internal working image, px (height keeps the aspect ratio); frames narrower are
        used as they are.
    flow_width : int
        Width the short-baseline optical flow is computed at (finer than the working size gives
        sharper object boundaries); below 1.4x the working width the flow uses the working size.
    flow_preset : str
        DIS preset: ultrafast, fast or medium.
    flow_preset_coarse : str
        DIS preset of the short-baseline flow when the frame is too small for a flow at least 1.4x
        finer than the working size: the better preset makes up for the missing resolution.
    aux_flow_preset : str
        DIS preset of the long-baseline flow.
    long_flow_fine : bool
        Compute the long-baseline flow at ``flow_width`` too (else at the working size: cheaper; slow
        objects do not need sharp boundaries to be found).
    back_flow_preset : str
        DIS preset of the backward flow of the occlusion check.
    camera_method : str
        Robust homography estimator: ransac, usac_fast, magsac or lmeds (usac_fast is faster where
        many samples are outliers, but lost J 0.004 on DAVIS train).
    camera_threshold : float
        Inlier threshold of the homography fit, working px.
    sample_step : int
        Grid spacing of flow samples for the fit, working px (10: ~350 samples at 256x144; 8 was
        as accurate and ~0.15 ms slower per frame).
    min_inlier_ratio : float
        Below this inlier fraction the camera fit is unreliable.
    noise_floor : float
        Smallest background flow noise (working px) residuals are divided by.
    z_low, z_high : float
        Normalised residual mapped to foreground probability 0 and 1.
    evidence_keep : float
        Weight of the warped previous evidence in the temporal accumulation.
    unreliable_trust : float
        Weight of the new evidence when the camera fit is unreliable (relative to a good fit).
    mask_threshold : float
        Evidence above which a pixel is foreground.
    colour_fill : bool
        Re-decide pixels around each region with an object-vs-surroundings colour model.
    colour_weight : float
        Weight of the colour posterior against motion evidence in the fill.
    colour_bins : int
        Histogram bins per channel of the colour model.
    colour_threshold : float
        Level the blend of colour posterior and evidence must exceed for a pixel to be in the
        reported mask when ``mask_hug`` is off (the boxes and the camera fit's exclusion use 0.5).
    min_area_frac : float
        Smallest region, as a fraction of the working frame area.
    merge_frac : float
        Blobs closer than this fraction of the frame diagonal are merged into one object.
    min_track_score : float
        A track is reported only while the running mean of its regions' mean evidence is at least
        this (plus the background term below): background noise (parallax, water, flow errors) that
        passes the mask threshold (0.35) rarely stays well above it, real objects do.
    track_score_background : float
        The report gate is ``min_track_score`` plus this times the mean evidence outside every region
        of the frame: where the background is noisy (water, parallax) a track must stand out further
        from it, on a clean background weaker tracks are kept; 0 = a fixed gate.
    min_hits : int
        A track is reported once it has been matched in this many frames.
    max_misses : int
        Frames a track survives without a match.
    contrast : bool
        Equalise dark frames before the flow.
    guided_radius, guided_eps : int, float
        Guided filter (gray frame as guide) snapping evidence to image edges; radius 0 turns it off.
    texture_contrast : float
        Local RMS gradient (gray levels/px) at which flow is fully trusted; 0 trusts flow everywhere.
    photometric : bool
        Weigh evidence by whether the flow explains the pixel better than the camera does.
    occlusion_check : bool
        Forward-backward flow check on the short baseline: uncovered background (a trail behind
        moving objects) is not evidence.
    flow_error_scale : float
        Gray-level error of the flow warp that halves the evidence (uncovered background has no
        match); 0 = off.
    long_gap : int
        Frames back of a second, long-baseline flow that makes slow objects stand out (0 = off).
    prewarp : bool
        Warp the reference by the predicted camera motion before the flow (flat regions then follow
        the camera instead of a neighbouring object).
    tighten_boxes : bool
        Shrink each motion box to the colour-refined mask inside it (removes the flow's halo).
    core_level : float
        Boxes are shrunk to the mask pixels with at least this accumulated evidence (the object's
        confidently moving core; the weaker rim is smeared flow, ground parallax, splashes); 0 = off.
    core_rim_weight : float
        How far (fraction) each side of the core's box is moved back towards the full region's box.
    clip_mask_to_boxes : bool
        Leave mask pixels outside every region's (shrunk) box out of the reported mask.
    carry_along_flow : bool
        Carry the previous evidence along the dense flow (with the objects) rather than with the
        camera only (which leaves a trail behind moving objects).
    second_plane : bool
        Also explain the background with a second homography (parallax of a ground plane) when one
        spans the frame width.
    long_gate_low, long_gate_high : float
        Short-baseline normalised residual over which the long-baseline evidence is let through (0 to 1).
    long_ratio_low, long_ratio_high : float
        The long-baseline evidence is also let through (0 to 1) where the short residual is this
        fraction of the long one scaled down by the gap ratio: a slow object moving steadily (ratio
        ~1) whose short residual is below the absolute gate, but not the trail a fast object leaves
        (short residual ~0 there); ``long_ratio_high`` 0 = off.
    mask_hug : bool
        Make the reported mask hug the object (:func:`~motionscope.motion.refine.hug_score`):
        the colour-filled score is re-decided by a second colour model learnt from the score itself
        (the background next to the object included), lightly blurred, interpolated to full size and
        only then thresholded at ``hug_threshold``. Needs ``colour_fill``; the mask is then always
        confined to the boxes.
    hug_weight : float
        Weight of the second colour model's posterior against the colour-filled score (above 0.5:
        the model, trained with soft weights on the whole box, is the sharper of the two).
    hug_bins : int
        Histogram bins per channel of the second colour model (finer than ``colour_bins``: it is
        trained on many more object pixels).
    hug_bands : int
        The second colour model is learnt separately for this many horizontal bands of each box
        (each from its own rows, a quarter band into its neighbours, and the background beside
        them): the ground under an object and the sky or wall behind its top differ in colour, and
        so do an object's own parts (a rider's shirt and trousers, a bike's frame and wheels); one
        model per box mixes them up. 1 = one model per box.
    hug_radius : int
        Radius of the refinement's Gaussian blur, working px (0 = no blur).
    hug_threshold : float
        Level the refined, interpolated score must exceed for a pixel to be in the reported mask
        (stricter than ``colour_threshold``: the second colour model fills the object's inside, so a
        higher level only trims its rim). With ``hug_relative`` on, it is the level only of boxes
        with fewer than 10 pixels above 0.5; the others get their own level.
    mask_core_level : float
        The mask refinement (``mask_hug``) works on each box shrunk further, to the bounding box of
        its mask pixels with at least this evidence, without the rim allowance the reported boxes get
        from ``core_rim_weight``: the rim is mostly ground parallax and the flow's halo, which then
        falls outside the box, into the refinement's background colour model, instead of being
        learnt as object. The reported boxes are unchanged; 0 = the refinement uses them.
    hug_relative : float
        Per box, the reported mask's level is this fraction of the box's refined-score peak (its 90 %
        quantile over the pixels above 0.5), clipped to [``hug_level_low``, ``hug_level_high``]
        (:func:`~motionscope.motion.refine.box_relative_levels`): the flow's halo around
        a confidently moving object sits at a similar fraction of the object's own level, and a weak
        object is not cut into. 0 = the fixed ``hug_threshold`` for every box.
    hug_level_low, hug_level_high : float
        Range of the per-box levels of ``hug_relative``.
    hole_fraction : float
        Enclosed holes of the hugged mask up to this fraction of the mask's area are filled where the
        colour-filled score averages at least ``hole_score`` over the hole
        (:func:`~motionscope.motion.refine.fill_holes`): object parts whose colour the
        second model also sees in the background; 0 = off.
    hole_score : float
        Mean colour-filled score over a hole at which it is filled (real gaps, where the background
        shows through, score lower).
    component_level : float
        Each connected part of the reported mask must have evidence (90th percentile) at least this
        fraction of the frame's strongest part's, else it is left out of the mask (ground parallax,
        flow errors and drift beside the object; see
        :func:`~motionscope.motion.refine.drop_weak_components`); the best part inside
        each reported box is always kept. 0 = off.
        ``mask_core_level``, ``hug_relative``, ``hole_fraction`` and ``component_level`` act only with
        ``mask_hug``, and only on the reported mask: the boxes do not depend on them.
    """

    work_width: int = 256
    flow_width: int = 427
    flow_preset: str = "ultrafast"
    flow_preset_coarse: str = "fast"
    aux_flow_preset: str = "ultrafast"
    long_flow_fine: bool = False
    back_flow_preset: str = "fast"
    camera_method: str = "ransac"
    camera_threshold: float = 1.0
    sample_step: int = 10
    min_inlier_ratio: float = 0.3
    noise_floor: float = 0.25
    z_low: float = 2.0
    z_high: float = 6.0
    evidence_keep: float = 0.5
    unreliable_trust: float = 0.3
    mask_threshold: float = 0.35
    colour_fill: bool = True
    colour_weight: float = 0.5
    colour_bins: int = 12
    colour_threshold: float = 0.55
    min_area_frac: float = 0.002
    merge_frac: float = 0.04
    min_hits: int = 2
    min_track_score: float = 0.45
    track_score_background: float = 2.0
    max_misses: int = 5
    contrast: bool = True
    guided_radius: int = 0
    guided_eps: float = 0.01
    texture_contrast: float = 6.0
    photometric: bool = True
    occlusion_check: bool = False
    flow_error_scale: float = 0.0
    long_gap: int = 3
    prewarp: bool = True
    tighten_boxes: bool = True
    core_level: float = 0.7
    core_rim_weight: float = 0.4
    clip_mask_to_boxes: bool = True
    carry_along_flow: bool = True
    second_plane: bool = False
    long_gate_low: float = 1.0
    long_gate_high: float = 3.0
    long_ratio_low: float = 0.3
    long_ratio_high: float = 0.6
    mask_hug: bool = True
    hug_weight: float = 0.65
    hug_bins: int = 20
    hug_bands: int = 2
    hug_radius: int = 3
    hug_threshold: float = 0.65
    mask_core_level: float = 0.8
    hug_relative: float = 0.75
    hug_level_low: float = 0.55
    hug_level_high: float = 0.7
    hole_fraction: float = 0.1
    hole_score: float = 0.55
    component_level: float = 0.7


def _shrink(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Downscale to ``size`` (w, h): exact halvings by pixel averaging (OpenCV's fast path), then linear.

    A direct area resize by a non-integer factor costs ~10x more and the remaining factor (< 2) is
    small enough for linear interpolation not to alias noticeably.
    """
    h, w = image.shape[:2]
    while w >= 2 * size[0] and h >= 2 * size[1]:
        w, h = w // 2, h // 2
        image = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
    if (w, h) != tuple(size):
        image = cv2.resize(image, size, interpolation=cv2.INTER_LINEAR)
    return image


class DefaultDetector:
    """Online moving-object detector for moving cameras (see module docstring).

    Parameters
    ----------
    settings : DefaultSettings
    """

    name = "default"

    def __init__(self, settings: DefaultSettings | None = None) -> None:
        self.settings = settings or DefaultSettings()
        s = self.settings
        for key in ("flow_preset", "flow_preset_coarse", "aux_flow_preset", "back_flow_preset"):
            if getattr(s, key) not in DIS_PRESETS:
                raise ValueError(f"{key} must be one of {sorted(DIS_PRESETS)}")
        if s.camera_method not in HOMOGRAPHY_METHODS:
            raise ValueError(f"camera_method must be one of {sorted(HOMOGRAPHY_METHODS)}")
        self._flow = DenseFlow(s.flow_preset)
        # Used when the frame is too small for a finer flow size (see ``flow_preset_coarse``).
        self._flow_coarse = DenseFlow(s.flow_preset_coarse)
        self._flow_long = DenseFlow(s.aux_flow_preset)
        # The backward flow only has to say where a round trip fails: the cheapest preset does.
        self._flow_back = DenseFlow(s.back_flow_preset)
        self._evidence = EvidenceAccumulator(keep=s.evidence_keep)
        self._tracker = tracking.BoxTracker(max_misses=s.max_misses)
        self._cache: dict[int, np.ndarray] = {}
        self._flow_cache: dict[int, np.ndarray] = {}
        self._transforms: dict[int, tuple[int, np.ndarray]] = {}
        self._last_mask: np.ndarray | None = None
        self._texture: tuple[np.ndarray, np.ndarray] | None = None
        self._consistency: np.ndarray | None = None

    def reset(self) -> None:
        """Forget evidence, tracks and cached frames."""
        self._evidence.reset()
        self._tracker.reset()
        self._cache = {}
        self._flow_cache = {}
        self._transforms = {}
        self._last_mask = None
        self._texture = None

    # -- helpers -------------------------------------------------------------------------------------

    def _working_size(self, shape: tuple[int, int]) -> tuple[int, int]:
        h, w = shape
        ww = min(w, int(self.settings.work_width))
        return ww, max(8, int(round(h * ww / w)))

    def _small_gray(
        self, frame: FrameInput, size: tuple[int, int], bgr_small: np.ndarray | None = None
    ) -> np.ndarray:
        """Working-size (contrast-corrected) gray frame, cached by index so each frame is shrunk once."""
        cached = self._cache.get(frame.index)
        if cached is not None and cached.shape[::-1] == size:
            return cached
        if bgr_small is not None:
            small = cv2.cvtColor(bgr_small, cv2.COLOR_BGR2GRAY)  # cheaper than shrinking the gray again
        else:
            small = _shrink(frame.gray, size)
        return self._remember(self._cache, frame.index, small)

    def _remember(self, cache: dict, index: int, small: np.ndarray) -> np.ndarray:
        """Contrast-correct a reduced frame, keep it in ``cache`` under ``index``, return it."""
        if self.settings.contrast:
            small = auto_contrast(small).image
        cache[index] = small
        self._forget_old(cache)
        return small

    def _forget_old(self, cache: dict) -> None:
        """Keep only the last few frames' entries: the oldest one used is ``long_gap`` frames back."""
        for old in sorted(cache)[: -(max(self.settings.long_gap, 1) + 2)]:
            del cache[old]

    def _flow_size(self, shape: tuple[int, int], work: tuple[int, int]) -> tuple[int, int] | None:
        """Size the flow is computed at, or ``None`` when it is the working size."""
        h, w = shape
        fw = min(w, int(self.settings.flow_width))
        if fw < 1.4 * work[0]:
            return None  # a marginally finer flow is not worth a second image pyramid
        return fw, max(8, int(round(h * fw / w)))

    def _flow_gray(
        self, frame_index: int, gray: np.ndarray | None, size: tuple[int, int]
    ) -> np.ndarray | None:
        """Flow-size (contrast-corrected) gray frame, cached by index like :meth:`_small_gray`."""
        cached = self._flow_cache.get(frame_index)
        if cached is not None and cached.shape[::-1] == size:
            return cached
        if gray is None:
            return None
        return self._remember(self._flow_cache, frame_index, _shrink(gray, size))

    def _long_reference(self, current_index: int, reference_index: int) -> tuple[int, np.ndarray] | None:
        """Cached working frame ``long_gap`` frames before the current one (the oldest kept if fewer)."""
        gap = self.settings.long_gap
        if gap <= 0:
            return None
        older = [i for i in self._cache if i < reference_index and i >= current_index - gap]
        return (min(older), self._cache[min(older)]) if older else None

    def _chain(self, start: int, end: int) -> np.ndarray | None:
        """Camera homography from frame ``start`` to ``end`` composed from stored one-frame transforms."""
        total = np.eye(3)
        for index in range(start + 1, end + 1):
            step = self._transforms.get(index)
            if step is None or step[0] != 1:
                return None
            total = step[1] @ total
        return total / total[2, 2]

    def _baseline(
        self,
        flow_engine: DenseFlow,
        cur_small: np.ndarray,
        ref_small: np.ndarray,
        predicted: np.ndarray | None,
        background: np.ndarray | None,
        timings: dict[str, float],
        suffix: str,
        flow_pair: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> tuple[CameraFit, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Flow, camera fit, residual, its length, probability and the pre-warp used, for one frame pair.

        When a camera motion is ``predicted`` the reference is first warped by it, so the flow only has
        to find the small correction: in flat regions DIS then falls back to "moves with the camera"
        instead of copying a neighbouring object's motion. The returned fit's transform is the full
        reference -> current homography.
        """
        s = self.settings
        t0 = time.perf_counter()
        wh, ww = cur_small.shape
        valid = None
        if predicted is not None and s.prewarp:
            ref_used = cv2.warpPerspective(
                ref_small, predicted, (ww, wh), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
            )
            # Pixels the reference never saw (new border content) cannot be judged.
            corners = np.array([[[0, 0]], [[ww, 0]], [[ww, wh]], [[0, wh]]], np.float64)
            projected = cv2.perspectiveTransform(corners, predicted).reshape(-1, 2)
            valid = np.zeros((wh, ww), np.uint8)
            cv2.fillConvexPoly(valid, np.round(projected).astype(np.int32), 1)
        else:
            ref_used, predicted = ref_small, np.eye(3)
        if flow_pair is None:
            flow = flow_engine.compute(cur_small, ref_used)
        else:
            # Flow at a finer size (sharper object boundaries), everything else at the working size.
            cur_fine, ref_fine = flow_pair
            fh, fw = cur_fine.shape
            fx, fy = fw / ww, fh / wh
            if not is_identity(predicted):
                ref_fine = cv2.warpPerspective(
                    ref_fine,
                    scale_transform(predicted, fx, fy),
                    (fw, fh),
                    flags=cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE,
                )
            fine = flow_engine.compute(cur_fine, ref_fine)
            flow = cv2.resize(fine, (ww, wh), interpolation=cv2.INTER_LINEAR)
            flow[..., 0] *= np.float32(1.0 / fx)
            flow[..., 1] *= np.float32(1.0 / fy)
        t1 = time.perf_counter()
        fit = fit_camera_homography(
            # The long baseline only corrects a chained prediction: half as many samples suffice.
            flow,
            step=s.sample_step * (2 if suffix else 1),
            method=s.camera_method,
            threshold=s.camera_threshold,
            min_inlier_ratio=s.min_inlier_ratio,
            weights=background,
            min_inliers=20 if suffix else 40,
        )
        planes = [fit.transform]
        if s.second_plane:
            second = fit_second_plane(fit, cur_small.shape, threshold=s.camera_threshold)
            if second is not None:
                planes.append(second.transform)
        residual = residual_flow_planes(flow, planes)
        t2 = time.perf_counter()
        # Computed once: the long-baseline gate needs the residuals' lengths too.
        length = residual_length(residual)
        probability = motion_probability(
            residual, fit.residual_scale, noise_floor=s.noise_floor, low=s.z_low, high=s.z_high, length=length
        )
        if s.texture_contrast > 0:
            if self._texture is None or self._texture[0] is not cur_small:
                # Depends on the current frame only: computed once for both baselines.
                confidence = texture_confidence(cur_small, full_contrast=s.texture_contrast)
                self._texture = (cur_small, confidence)
            probability *= self._texture[1]
        if s.photometric and not suffix:
            # Short baseline only; the long one is gated by the short one's (supported) residual.
            photometric = photometric_support(
                cur_small, ref_used, flow, residual, flow_error_scale=s.flow_error_scale
            )
            probability *= photometric
            self._consistency = photometric if self._consistency is None else self._consistency * photometric
        if s.occlusion_check and not suffix:
            # Short baseline only: the long one is gated by the short residual already.
            backward = self._flow_back.compute(ref_used, cur_small)
            consistency = flow_consistency(flow, backward)
            probability *= consistency
            self._consistency = consistency if self._consistency is None else self._consistency * consistency
        if valid is not None:
            # Times the 0/1 mask: the probability is finite and >= 0, so this zeroes exactly the
            # unseen pixels, ~4x faster than a boolean-mask assignment.
            np.multiply(probability, valid, out=probability)
        full = fit.transform @ predicted
        fit.transform = full / full[2, 2]
        t3 = time.perf_counter()
        timings["flow" + suffix] = (t1 - t0) * 1000
        timings["camera" + suffix] = (t2 - t1) * 1000
        timings["evidence" + suffix] = (t3 - t2) * 1000
        return fit, residual, length, probability, flow, predicted

    # -- main ------------------------------------------------------------------------------------------

    def process(self, current: FrameInput, reference: FrameInput | None) -> DetectorOutput:
        """Detect moving objects in ``current`` given the ``reference`` frame (see the Detector protocol)."""
        s = self.settings
        timings: dict[str, float] = {}
        h, w = current.gray.shape
        size = self._working_size((h, w))
        ww, wh = size
        sx, sy = w / ww, h / wh
        t0 = time.perf_counter()
        bgr_small = _shrink(current.bgr, size) if s.colour_fill else None
        cur_small = self._small_gray(current, size, bgr_small)
        if reference is None:
            flow_size = self._flow_size((h, w), size)
            if flow_size is not None:
                self._flow_gray(current.index, current.gray, flow_size)
            timings["resize"] = (time.perf_counter() - t0) * 1000
            return DetectorOutput(mask=np.zeros((h, w), np.uint8), timings_ms=timings)
        ref_small = self._small_gray(reference, size)
        flow_size = self._flow_size((h, w), size)
        flow_pair = None
        if flow_size is not None:
            cur_fine = self._flow_gray(current.index, current.gray, flow_size)
            ref_fine = self._flow_gray(reference.index, reference.gray, flow_size)
            flow_pair = (cur_fine, ref_fine)
        timings["resize"] = (time.perf_counter() - t0) * 1000

        background = None
        if self._last_mask is not None and self._last_mask.shape == (wh, ww):
            # Last frame's objects (grown for their motion) are left out of the camera fit.
            background = cv2.dilate(self._last_mask.view(np.uint8), np.ones((9, 9), np.uint8)) == 0
        self._consistency = None
        gap = current.index - reference.index
        previous = self._transforms.get(reference.index)
        # Constant camera velocity: this pair's motion is predicted by the last pair's (same gap only).
        predicted = previous[1] if previous is not None and previous[0] == gap else None
        fit, residual, length, probability, flow, prewarp = self._baseline(
            self._flow if flow_pair is not None else self._flow_coarse,
            cur_small,
            ref_small,
            predicted,
            background,
            timings,
            "",
            flow_pair,
        )
        self._transforms[current.index] = (gap, fit.transform)
        self._forget_old(self._transforms)
        long_ref = self._long_reference(current.index, reference.index)
        if long_ref is not None:
            long_index, long_small = long_ref
            fit_long, residual_long, length_long, probability_long, _, _ = self._baseline(
                self._flow_long,
                cur_small,
                long_small,
                self._chain(long_index, current.index),
                background,
                timings,
                "_long",
                None
                if flow_pair is None or not s.long_flow_fine
                else (flow_pair[0], self._flow_gray(long_index, None, flow_size)),
            )
            if fit_long.reliable or not fit.reliable:
                # Slow objects only stand out over the long baseline, fast ones over the short one. The
                # long one is believed only where the short residual is at least mildly unusual, or
                # is what the long one predicts at constant velocity (a slow object's is too small
                # for the first test): that keeps out the trail a fast object leaves over several
                # frames, where the short residual is noise only.
                plausible = long_baseline_gate(
                    residual,
                    residual_long,
                    max(fit.residual_scale, s.noise_floor),
                    gap / (current.index - long_index),
                    low=s.long_gate_low,
                    high=s.long_gate_high,
                    ratio_low=s.long_ratio_low,
                    ratio_high=s.long_ratio_high,
                    short_length=length,
                    long_length=length_long,
                )
                if self._consistency is not None:
                    # The short baseline's occlusion and photometric checks apply to the long one too.
                    plausible *= self._consistency
                np.maximum(probability, probability_long * plausible, out=probability)
        t3 = time.perf_counter()
        trust = 1.0 if fit.reliable else s.unreliable_trust
        if s.carry_along_flow:
            evidence = self._evidence.update(probability, prewarp, trust=trust, flow=flow)
        else:
            evidence = self._evidence.update(probability, fit.transform, trust=trust)
        evidence_map = evidence
        if s.guided_radius > 0:
            # Snap the blurry evidence to image edges before thresholding.
            evidence_map = guided_filter(cur_small, evidence, s.guided_radius, s.guided_eps)
        motion_mask = evidence_map > s.mask_threshold
        motion_mask = cv2.morphologyEx(motion_mask.view(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
        motion_mask = cv2.morphologyEx(motion_mask, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)).view(bool)
        min_area = max(4, int(s.min_area_frac * ww * wh))
        merge_radius = max(1, int(s.merge_frac * np.hypot(ww, wh)))
        # Boxes come from the motion mask alone: the colour fill makes masks fuller but its stray
        # pixels would stretch boxes.
        regions, labels = extract_regions(motion_mask, evidence, min_area, merge_radius)
        mask_small = labels > 0
        mask_out = None
        colour_score = None
        if s.colour_fill and regions:
            colour_score = refine.colour_blend(
                bgr_small, evidence_map, labels, regions, bins=s.colour_bins, weight=s.colour_weight
            )
            opening = np.ones((3, 3), np.uint8)
            mask_small = cv2.morphologyEx((colour_score > 0.5).view(np.uint8), cv2.MORPH_OPEN, opening).view(
                bool
            )
            if s.colour_threshold != 0.5 and not s.mask_hug:
                # The reported mask is decided more strictly than the mask the boxes come from: the
                # stricter level trims the flow's blurry rim off the mask but would split boxes.
                mask_out = cv2.morphologyEx(
                    (colour_score > s.colour_threshold).view(np.uint8), cv2.MORPH_OPEN, opening
                ).view(bool)
            if s.tighten_boxes:
                regions = [tighten_region(r, mask_small) for r in regions]
        if s.core_level > 0:
            regions = [
                core_region(r, mask_small, evidence, level=s.core_level, rim_weight=s.core_rim_weight)
                for r in regions
            ]
        self._last_mask = mask_small
        hugged = None
        if s.mask_hug and colour_score is not None:
            hugged = self._hug(bgr_small, colour_score, regions, mask_small, evidence)
        if mask_out is not None:
            mask_small = mask_out
        if s.clip_mask_to_boxes and regions and hugged is None:
            # The reported mask agrees with the boxes: the rim the boxes were shrunk off (smeared flow,
            # ground parallax, splashes) is left out of it too. The camera fit still excludes the
            # whole unclipped mask next frame.
            inside_boxes = np.zeros_like(mask_small)
            for r in regions:
                x1, y1, x2, y2 = r.box
                inside_boxes[y1:y2, x1:x2] = True
            mask_small = mask_small & inside_boxes
        t4 = time.perf_counter()
        timings["segmentation"] = (t4 - t3) * 1000

        detections, reported = self._track(regions, labels, residual, fit.transform, sx, sy, evidence)
        t5 = time.perf_counter()
        timings["tracking"] = (t5 - t4) * 1000

        if hugged is not None:
            if s.component_level > 0:
                # After tracking: each reported object keeps its best part however slowly it moves.
                hugged = refine.drop_weak_components(
                    hugged, evidence, s.hug_threshold, s.component_level, keep_boxes=reported
                )
            mask = refine.upsample_threshold(hugged, (w, h), s.hug_threshold)
        else:
            mask = cv2.resize(
                mask_small.view(np.uint8) * np.uint8(255), (w, h), interpolation=cv2.INTER_LINEAR
            )
            mask = cv2.threshold(mask, 127, 255, cv2.THRESH_BINARY)[1]
        shift, angle, direction = summarise_transform(fit.transform, (wh, ww), scale=(sx + sy) / 2)
        camera = CameraMotion(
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
        timings["upsample"] = (time.perf_counter() - t5) * 1000
        return DetectorOutput(detections=detections, camera=camera, mask=mask, timings_ms=timings)

    def _hug(
        self,
        bgr_small: np.ndarray,
        colour_score: np.ndarray,
        regions: list[Region],
        mask_small: np.ndarray,
        evidence: np.ndarray,
    ) -> np.ndarray:
        """The reported mask's score before the weak parts are dropped (``mask_hug`` and what follows it).

        The second colour model on the boxes' stricter cores, each box's own level, the filled holes.
        """
        s = self.settings
        # Only the refinement's boxes are tighter: the reported boxes and the camera fit's
        # exclusion (last frame's mask_small) stay as they are.
        hug_boxes = [r.box for r in regions]
        if s.mask_core_level > 0:
            hug_boxes = [
                core_region(r, mask_small, evidence, level=s.mask_core_level, rim_weight=0.0).box
                for r in regions
            ]
        hugged = refine.hug_score(
            bgr_small,
            colour_score,
            hug_boxes,
            bins=s.hug_bins,
            weight=s.hug_weight,
            bands=s.hug_bands,
            radius=s.hug_radius,
        )
        if s.hug_relative > 0:
            hugged = refine.box_relative_levels(
                hugged,
                hug_boxes,
                s.hug_threshold,
                fraction=s.hug_relative,
                low=s.hug_level_low,
                high=s.hug_level_high,
            )
        if s.hole_fraction > 0:
            hugged = refine.fill_holes(hugged, colour_score, s.hug_threshold, s.hole_fraction, s.hole_score)
        return hugged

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
        """Merge regions on one tracked object, update the tracker, build confirmed detections.

        Returns the detections (processing-size boxes) and their boxes at working size.
        """
        predicted = None
        if regions:
            boxes = np.array([r.box for r in regions], np.float64)
            predicted = self._tracker.predict(transform)
            groups = tracking.group_boxes_by_prediction(boxes, predicted)
        else:
            boxes, groups = np.zeros((0, 4)), []
        merged = tracking.merge_boxes(boxes, groups)
        areas = np.array([sum(regions[i].area for i in g) for g in groups], np.float64)
        scores = np.array([sum(regions[i].score * regions[i].area for i in g) for g in groups]) / np.maximum(
            areas, 1
        )
        ids = self._tracker.update(merged, scores, transform, predicted=predicted)
        gate = self.settings.min_track_score
        if self.settings.track_score_background > 0:
            # The gate rises with the evidence outside every region: where the camera model explains
            # the background poorly (water, parallax, flow errors), stray evidence is common and a
            # track has to stand out further from it; on a clean background a weak but steadily
            # moving object is kept. Region scores are mean evidence, so sum minus theirs is the rest.
            covered = float(sum(r.area for r in regions))
            outside = evidence.size - covered
            if outside > 0:
                rest = float(evidence.sum()) - sum(r.score * r.area for r in regions)
                gate += self.settings.track_score_background * max(rest, 0.0) / outside
        detections: list[Detection] = []
        working_boxes: list[tuple[int, int, int, int]] = []
        for group, box, score, area, track_id in zip(groups, merged, scores, areas, ids, strict=True):
            track = self._tracker.track(track_id)
            if track is None or track.hits < self.settings.min_hits or track.mean_score < gate:
                continue
            # Mean residual over the group's pixels, read inside the merged box only.
            x1, y1, x2, y2 = (int(v) for v in box)
            working_boxes.append((x1, y1, x2, y2))
            inside = labels[y1:y2, x1:x2]
            # One region per group is the usual case: a comparison is ~10x cheaper than np.isin.
            if len(group) == 1:
                members = inside == regions[group[0]].label
            else:
                members = np.isin(inside, [regions[i].label for i in group])
            px = max(int(np.count_nonzero(members)), 1)
            # Residual points back to where the pixel came from: the own motion is its negative.
            # numpy sums an (N, 2) array along axis 0 row after row, in float32; the last row of
            # the running sum is that same sum, and selecting from a flat copy of the box is ~4x
            # cheaper than the boolean index over the box's (h, w, 2) view.
            picked = np.compress(members.ravel(), residual[y1:y2, x1:x2].reshape(-1, 2), axis=0)
            total = np.cumsum(picked, axis=0)[-1] if len(picked) else np.zeros(2, np.float32)
            own = -total / px
            detections.append(
                Detection(
                    box=(box[0] * sx, box[1] * sy, box[2] * sx, box[3] * sy),
                    score=float(np.clip(score, 0.0, 1.0)),
                    motion=(float(own[0] * sx), float(own[1] * sy)),
                    points=int(round(area * sx * sy)),
                    track_id=int(track_id),
                    why=f"moves unlike the camera over {track.hits} frames",
                )
            )
        return detections, working_boxes
