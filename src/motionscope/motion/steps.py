"""The default detector's steps, each a function or small class over typed values.

In the order :class:`~motionscope.motion.detector.DefaultDetector` runs them, per frame:

==========================  =====================================  ==========================
step                        in                                     out
==========================  =====================================  ==========================
:func:`prepare_frames`      two :class:`FrameInput`                :class:`WorkingFrames`
:class:`MotionEstimator`    :class:`WorkingFrames`                 :class:`FrameMotion`
:func:`find_fixed_pixels`   :class:`FrameMotion`, the frame        mask fixed to the image
:func:`accumulate_evidence` :class:`FrameMotion`                   :class:`Evidence`
:func:`find_regions`        :class:`Evidence`                      :class:`FoundRegions`
:func:`refine_mask`         :class:`FoundRegions`                  :class:`MaskScore`
:func:`track_regions`       :class:`FoundRegions`                  :class:`TrackedObjects`
:func:`report_mask`         :class:`MaskScore`, tracked boxes      full-size mask
==========================  =====================================  ==========================

What a sequence carries from frame to frame (reduced frames, camera transforms, evidence, tracks, last
mask) is one :class:`SequenceState`, handed to the steps that read or update it; the steps keep nothing
of their own between frames. Each step reads only its settings group (:mod:`motionscope.motion.settings`).
The mask is refined before tracking and reported after it, because its last part keeps the best part
inside each reported box; the mask steps never change the boxes.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..contrast import auto_contrast
from ..detector import FrameInput
from ..mask_edges import guided_filter, snap_mask_to_edges
from ..results import Detection
from . import refine, tracking
from .camera import (
    CameraFit,
    fit_camera_homography,
    fit_second_plane,
    residual_flow_planes,
)
from .evidence import (
    EvidenceAccumulator,
    long_baseline_gate,
    motion_probability,
    photometric_support,
    residual_length,
    texture_confidence,
)
from .flow import DenseFlow, FlowEngine, flow_consistency
from .image_fixed import FineFixedPixels, ImageFixedPixels, scene_shift
from .regions import Region, core_region, extract_regions, tighten_region
from .settings import (
    EvidenceSettings,
    FrameSettings,
    MaskSettings,
    MotionSettings,
    RegionSettings,
    TrackSettings,
)
from .shadows import TrackShadowCuts

# -- per-sequence state ------------------------------------------------------------------------------


#: Gray-level spread (standard deviation, working size) under which a frame is flat: no camera fit.
FLAT_FRAME_STD = 2.0


def _flat(gray: np.ndarray) -> bool:
    """Whether a working-size gray frame is flat (:data:`FLAT_FRAME_STD`; np.std costs 20x more)."""
    return float(cv2.meanStdDev(gray)[1][0, 0]) < FLAT_FRAME_STD


class FrameStore:
    """Reduced (contrast-corrected) gray frames of the last few frame indices, so each is shrunk once.

    ``contrast`` (equalise dark frames with :func:`~motionscope.contrast.auto_contrast` before keeping
    them) and ``keep`` (entries kept per size) are given per call: they are settings, read when used.
    """

    def __init__(self) -> None:
        #: Frame index -> working-size gray frame.
        self.working: dict[int, np.ndarray] = {}

    def working_gray(
        self,
        frame: FrameInput,
        size: tuple[int, int],
        contrast: bool,
        keep: int,
        bgr_small: np.ndarray | None = None,
    ) -> np.ndarray:
        """Working-size gray frame of ``frame`` (from ``bgr_small`` when given: cheaper than shrinking)."""
        cached = self.working.get(frame.index)
        if cached is not None and cached.shape[::-1] == size:
            return cached
        if bgr_small is not None:
            small = cv2.cvtColor(bgr_small, cv2.COLOR_BGR2GRAY)  # cheaper than shrinking the gray again
        else:
            small = shrink(frame.gray, size)
        return _remember(self.working, frame.index, small, contrast, keep)


def _remember(cache: dict, index: int, small: np.ndarray, contrast: bool, keep: int) -> np.ndarray:
    """Contrast-correct a reduced frame, keep it in ``cache`` under ``index``, return it."""
    if contrast:
        small = auto_contrast(small).image
    cache[index] = small
    forget_old(cache, keep)
    return small


def forget_old(cache: dict, keep: int) -> None:
    """Keep only the ``keep`` highest frame indices of ``cache``."""
    for old in sorted(cache)[:-keep]:
        del cache[old]


@dataclass
class SequenceState:
    """Everything the default detector carries from one frame of a sequence to the next.

    :meth:`~motionscope.motion.detector.DefaultDetector.reset` replaces it with a fresh one.

    Attributes
    ----------
    frames : FrameStore
        Reduced gray frames of the last few indices.
    transforms : dict
        Frame index -> (frame gap, reference -> current homography) of its short-baseline fit.
    evidence : EvidenceAccumulator
        Accumulated evidence.
    tracker : BoxTracker
        Tracks and their identities.
    last_mask : ndarray or None
        Last frame's object mask at working size (left out of the next camera fit).
    distinct, distinct_output : FrameInput, DetectorOutput or None
        The last frame that did not repeat its predecessor (``duplicate_level``) and its result.
    repeated : dict
        Index of a recent frame that repeated -> the distinct frame it repeated (its stand-in as a
        reference).
    shadow_cuts : TrackShadowCuts
        Each track's last cast-shadow cut (measured every other frame).
    image_fixed : ImageFixedPixels
        What stays put in the image while the camera moves (overlays, the camera's own vehicle).
    fine_fixed : FineFixedPixels
        The same for thin overlays, at the frame's own size (text, a clock's digits).
    fixed_mask : ndarray or None
        Last frame's pixels fixed to the image at working size: no evidence there, and left out of
        the next camera fit (they do not move with the scene).
    """

    frames: FrameStore
    evidence: EvidenceAccumulator
    tracker: tracking.BoxTracker
    transforms: dict[int, tuple[int, np.ndarray]] = field(default_factory=dict)
    last_mask: np.ndarray | None = None
    distinct: FrameInput | None = None
    distinct_output: object | None = None
    repeated: dict[int, FrameInput] = field(default_factory=dict)
    shadow_cuts: TrackShadowCuts = field(default_factory=TrackShadowCuts)
    image_fixed: ImageFixedPixels = field(default_factory=ImageFixedPixels)
    fine_fixed: FineFixedPixels = field(default_factory=FineFixedPixels)
    fixed_mask: np.ndarray | None = None

    @classmethod
    def fresh(cls, evidence: EvidenceSettings, track: TrackSettings) -> SequenceState:
        """The state at the start of a sequence."""
        return cls(
            frames=FrameStore(),
            evidence=EvidenceAccumulator(keep=evidence.evidence_keep),
            tracker=tracking.BoxTracker(max_misses=track.max_misses),
            image_fixed=ImageFixedPixels(min_frames=evidence.fixed_frames),
        )


def history_length(motion: MotionSettings) -> int:
    """Frames kept in the caches: the oldest one used is ``long_gap`` frames back."""
    return max(motion.long_gap, 1) + 2


# -- prepare frames ------------------------------------------------------------------------------------


#: Above this factor left after the exact halvings, :func:`shrink` halves once more instead of
#: resizing linearly (see there).
NEARLY_HALVABLE = 1.95


def shrink(image: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Downscale to ``size`` (w, h): exact halvings by pixel averaging (OpenCV's fast path), then linear.

    A direct area resize by a non-integer factor costs ~5-10x more, and the linear resize of the
    factor left over (under 2) mixes two source pixels per output pixel with weights that cycle
    every ``1 / (2 - factor)`` output pixels: every 3 px at 854x480 (factor 1.67), 8 px at 960x540
    (1.88). A frame a few pixels short of halving exactly (1278x718 to 320x180: factor 2.0 after one
    halving; 1366x768) has the weights drift over hundreds of pixels, so that wide bands of the
    working image are single source pixels with all their noise: uav-car14 cropped by 2 px to
    1278x718 was found in 29 of 73 frames instead of 72. Above ``NEARLY_HALVABLE`` the frame is
    resized linearly up to twice ``size`` (a few pixels) and halved. (Doing so at every factor was
    measured too: a wash on DAVIS, worse on moving-camera-boxes clips scaled to 960x540.)
    """
    h, w = image.shape[:2]
    while w >= 2 * size[0] and h >= 2 * size[1]:
        w, h = w // 2, h // 2
        image = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
    if (w, h) == tuple(size):
        return image
    if w > NEARLY_HALVABLE * size[0] and h > NEARLY_HALVABLE * size[1]:
        image = cv2.resize(image, (2 * size[0], 2 * size[1]), interpolation=cv2.INTER_LINEAR)
        return cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    return cv2.resize(image, size, interpolation=cv2.INTER_LINEAR)


#: Fewest working pixels a side (:func:`working_size`).
MIN_WORKING_SIDE = 8


def working_size(shape: tuple[int, int], settings: FrameSettings) -> tuple[int, int]:
    """(w, h) of the working image for a frame of ``shape`` (h, w).

    Its longer side: with ``min_object`` set, the size at which an object of ``min_object`` frame px
    spans ``object_work_px`` working px, clipped to [``work_width``, ``max_work_width``]; else
    ``work_width``. Never larger than the frame, but for a side under :data:`MIN_WORKING_SIDE`
    (a frame only a few pixels high or wide is stretched to it); the same scale for a frame and its
    transpose.
    """
    h, w = shape
    long_side = max(h, w)
    work_long = float(settings.work_width)
    if settings.min_object > 0:
        work_long = long_side * settings.object_work_px / settings.min_object
        work_long = min(
            max(work_long, settings.work_width), max(settings.max_work_width, settings.work_width)
        )
    # Each side at least MIN_WORKING_SIDE: the flow and the steps after it need a few pixels each way.
    work_long = max(MIN_WORKING_SIDE, min(long_side, int(round(work_long))))
    if w >= h:
        return work_long, max(MIN_WORKING_SIDE, int(round(h * work_long / w)))
    return max(MIN_WORKING_SIDE, int(round(w * work_long / h))), work_long


def smallest_object_px(shape: tuple[int, int], size: tuple[int, int], settings: FrameSettings) -> float:
    """Working px of an object of ``min_object`` frame px at working ``size`` (0 when not set)."""
    if settings.min_object <= 0:
        return 0.0
    return float(settings.min_object) * size[0] / shape[1]


def repeats_frame(current: np.ndarray, last: np.ndarray, level: float) -> bool:
    """Whether gray frame ``current`` repeats ``last``: mean absolute difference on a 4x subsampled
    grid below ``level`` gray levels (a low-rate clip stored at a higher frame rate)."""
    if level <= 0 or current.shape != last.shape:
        return False
    a = current[::4, ::4].astype(np.int16)
    return float(np.abs(a - last[::4, ::4]).mean()) < level


@dataclass
class WorkingFrames:
    """The current and reference frame reduced for the detector.

    Attributes
    ----------
    index, reference_index : int
        Frame indices.
    full_size : (w, h)
        Size of the frames handed in (the mask's size).
    size : (w, h)
        Working size.
    gray, reference_gray : ndarray
        Working-size gray frames (contrast-corrected).
    bgr : ndarray or None
        Working-size colour frame (None when no step needs colour).
    object_px : float
        Working px of the smallest object asked for (``min_object``; 0 = not set).
    """

    index: int
    reference_index: int
    full_size: tuple[int, int]
    size: tuple[int, int]
    gray: np.ndarray
    reference_gray: np.ndarray
    bgr: np.ndarray | None
    object_px: float = 0.0

    @property
    def scale(self) -> tuple[float, float]:
        """Frame pixels per working pixel, (x, y)."""
        return self.full_size[0] / self.size[0], self.full_size[1] / self.size[1]

    @property
    def gap(self) -> int:
        return self.index - self.reference_index


def prepare_frames(
    current: FrameInput,
    reference: FrameInput | None,
    settings: FrameSettings,
    store: FrameStore,
    colour: bool,
    keep: int,
) -> WorkingFrames | None:
    """Reduce ``current`` (and ``reference``) to the working size, keeping them in ``store``.

    Parameters
    ----------
    current, reference : FrameInput
        The frame pair (``reference`` None on a sequence's first frame).
    settings : FrameSettings
    store : FrameStore
        The sequence's reduced frames (updated).
    colour : bool
        Whether a later step needs the working-size colour frame.
    keep : int
        Frames kept in ``store`` (:func:`history_length`).

    Returns
    -------
    WorkingFrames or None
        None when there is no reference: ``current`` is only kept for the next frame.
    """
    h, w = current.gray.shape
    size = working_size((h, w), settings)
    bgr_small = shrink(current.bgr, size) if colour else None
    c = settings.contrast
    cur_small = store.working_gray(current, size, c, keep, bgr_small)
    if reference is None:
        return None
    ref_small = store.working_gray(reference, size, c, keep)
    return WorkingFrames(
        index=current.index,
        reference_index=reference.index,
        full_size=(w, h),
        size=size,
        gray=cur_small,
        reference_gray=ref_small,
        bgr=bgr_small,
        object_px=smallest_object_px((h, w), size, settings),
    )


# -- estimate motion -----------------------------------------------------------------------------------


@dataclass
class BaselineMotion:
    """Flow and camera fit of the current frame against one earlier frame, at working size.

    Attributes
    ----------
    gap : int
        Frames between the two.
    fit : CameraFit
        The camera fit; its transform is the full reference -> current homography.
    flow : ndarray
        ``(H, W, 2)`` current -> pre-warped reference flow.
    residual : ndarray
        ``(H, W, 2)`` flow the camera (planes) does not explain.
    prewarp : ndarray
        ``(3, 3)`` homography the reference was warped by before the flow (identity when none).
    reference : ndarray
        The (pre-warped) reference the flow was computed against.
    seen : ndarray or None
        ``(H, W)`` uint8, 1 where the pre-warped reference saw the scene (None: everywhere).
    backward : ndarray or None
        Reference -> current flow of the occlusion check (short baseline, ``occlusion_check`` only).
    """

    gap: int
    fit: CameraFit
    flow: np.ndarray
    residual: np.ndarray
    prewarp: np.ndarray
    reference: np.ndarray
    seen: np.ndarray | None = None
    backward: np.ndarray | None = None


@dataclass
class FrameMotion:
    """The motion of one frame: the short baseline and, when there is one, the long baseline."""

    short: BaselineMotion
    long: BaselineMotion | None = None


class MotionEstimator:
    """Dense flow and camera fit of each frame pair, over the short and the long baseline.

    Holds the flow engines (built once, from the presets in ``settings``); the other settings are
    handed to :meth:`estimate` per frame.

    Parameters
    ----------
    settings : MotionSettings
    """

    def __init__(self, settings: MotionSettings) -> None:
        s = settings
        self.flow: FlowEngine = DenseFlow(s.flow_preset, finest_scale=s.flow_finest_scale)
        self.flow_long: FlowEngine = DenseFlow(s.aux_flow_preset)
        # The backward flow only has to say where a round trip fails: the cheapest preset does.
        self.flow_back: FlowEngine = DenseFlow(s.back_flow_preset)

    def estimate(
        self,
        frames: WorkingFrames,
        state: SequenceState,
        settings: MotionSettings,
        timings: dict[str, float],
    ) -> FrameMotion:
        """Both baselines of ``frames``; records the short fit's transform in ``state.transforms``."""
        s = settings
        ww, wh = frames.size
        background = None
        if state.last_mask is not None and state.last_mask.shape == (wh, ww):
            # Last frame's objects (grown for their motion) are left out of the camera fit.
            background = cv2.dilate(state.last_mask.view(np.uint8), np.ones((9, 9), np.uint8)) == 0
        fixed = state.fixed_mask
        if fixed is not None and fixed.shape == (wh, ww) and fixed.any():
            # Overlays and the camera's own vehicle do not move with the scene.
            background = ~fixed if background is None else background & ~fixed
        gap = frames.gap
        previous = state.transforms.get(frames.reference_index)
        # Constant camera velocity: this pair's motion is predicted by the last pair's (same gap only).
        predicted = previous[1] if previous is not None and previous[0] == gap else None
        short = self.baseline(
            s,
            self.flow,
            frames.gray,
            frames.reference_gray,
            predicted=predicted,
            background=background,
            timings=timings,
            suffix="",
            gap=gap,
        )
        state.transforms[frames.index] = (gap, short.fit.transform)
        forget_old(state.transforms, history_length(s))
        long_ref = _long_reference(state, s.long_gap, frames.index, frames.reference_index)
        long = None
        if long_ref is not None:
            long_index, long_small = long_ref
            long = self.baseline(
                s,
                self.flow_long,
                frames.gray,
                long_small,
                predicted=_chain(state.transforms, long_index, frames.index),
                background=background,
                timings=timings,
                suffix="_long",
                gap=frames.index - long_index,
            )
        return FrameMotion(short=short, long=long)

    def baseline(
        self,
        settings: MotionSettings,
        flow_engine: FlowEngine,
        cur_small: np.ndarray,
        ref_small: np.ndarray,
        predicted: np.ndarray | None,
        background: np.ndarray | None,
        timings: dict[str, float],
        suffix: str,
        gap: int,
    ) -> BaselineMotion:
        """Flow, camera fit and residual for one frame pair.

        When a camera motion is ``predicted`` the reference is first warped by it, so the flow only has
        to find the small correction: in flat regions DIS then falls back to "moves with the camera"
        instead of copying a neighbouring object's motion. ``suffix`` is "" for the short baseline and
        "_long" for the long one (the timing keys' suffix; the long one needs fewer samples).
        """
        s = settings
        t0 = time.perf_counter()
        wh, ww = cur_small.shape
        seen = None
        if predicted is not None and s.prewarp:
            ref_used = cv2.warpPerspective(
                ref_small, predicted, (ww, wh), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
            )
            # Pixels the reference never saw (new border content) cannot be judged.
            corners = np.array([[[0, 0]], [[ww, 0]], [[ww, wh]], [[0, wh]]], np.float64)
            projected = cv2.perspectiveTransform(corners, predicted).reshape(-1, 2)
            seen = np.zeros((wh, ww), np.uint8)
            cv2.fillConvexPoly(seen, np.round(projected).astype(np.int32), 1)
        else:
            ref_used, predicted = ref_small, np.eye(3)
        flow = flow_engine.compute(cur_small, ref_used)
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
            # Where the long fit is hard (parallax over several frames, a large object) its inlier
            # ratio is mostly below min_inlier_ratio, and an unreliable long fit is not used while
            # the short one is reliable. 100 iterations still find a 0.3-inlier fit 55 % of the
            # time (0.4: 93 %); easy fits stop long before.
            max_iterations=100 if suffix else 500,
        )
        if fit.reliable and (_flat(cur_small) or _flat(ref_small)):
            # A black or flat frame (a fade's bottom) has no motion to measure, nor one measured
            # against it: DIS gives zero flow, and the fit would pass the prediction off as measured.
            fit.reliable = False
        planes = [fit.transform]
        if s.second_plane:
            second = fit_second_plane(fit, cur_small.shape, threshold=s.camera_threshold)
            if second is not None:
                planes.append(second.transform)
        residual = residual_flow_planes(flow, planes)
        backward = None
        if s.occlusion_check and not suffix:
            # Short baseline only: the long one is gated by the short residual already.
            backward = self.flow_back.compute(ref_used, cur_small)
        full = fit.transform @ predicted
        fit.transform = full / full[2, 2]
        t2 = time.perf_counter()
        timings["flow" + suffix] = (t1 - t0) * 1000
        timings["camera" + suffix] = (t2 - t1) * 1000
        return BaselineMotion(
            gap=gap,
            fit=fit,
            flow=flow,
            residual=residual,
            prewarp=predicted,
            reference=ref_used,
            seen=seen,
            backward=backward,
        )


def _long_reference(
    state: SequenceState, long_gap: int, current_index: int, reference_index: int
) -> tuple[int, np.ndarray] | None:
    """Kept working frame ``long_gap`` frames before the current one (the oldest kept if fewer)."""
    if long_gap <= 0:
        return None
    kept = state.frames.working
    older = [i for i in kept if i < reference_index and i >= current_index - long_gap]
    return (min(older), kept[min(older)]) if older else None


def _chain(transforms: dict[int, tuple[int, np.ndarray]], start: int, end: int) -> np.ndarray | None:
    """Camera homography from frame ``start`` to ``end`` composed from stored one-frame transforms."""
    total = np.eye(3)
    for index in range(start + 1, end + 1):
        step = transforms.get(index)
        if step is None or step[0] != 1:
            return None
        total = step[1] @ total
    return total / total[2, 2]


# -- accumulate evidence -------------------------------------------------------------------------------


@dataclass
class Evidence:
    """Foreground evidence of the current frame, at working size.

    Attributes
    ----------
    accumulated : ndarray
        ``(H, W)`` float32 evidence accumulated over frames (what regions and tracks are scored by).
    snapped : ndarray
        ``accumulated`` snapped to image edges by the guided filter (``guided_radius`` > 0), else the
        same array: what is thresholded into the motion mask.
    """

    accumulated: np.ndarray
    snapped: np.ndarray


def baseline_probability(
    baseline: BaselineMotion,
    gray: np.ndarray,
    settings: EvidenceSettings,
    texture: np.ndarray | None,
    checks: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Foreground probability of one baseline's residual, its residual length and its consistency.

    Parameters
    ----------
    baseline : BaselineMotion
    gray : ndarray
        Working-size current gray frame.
    settings : EvidenceSettings
    texture : ndarray or None
        :func:`~motionscope.motion.evidence.texture_confidence` of ``gray`` (None: not weighted).
    checks : bool
        Apply the photometric and occlusion checks (short baseline only: the long one is gated by the
        short one's supported residual).

    Returns
    -------
    probability, length, consistency : ndarray, ndarray, ndarray or None
        ``consistency`` is the product of the checks applied (None when none was).
    """
    s = settings
    fit, residual = baseline.fit, baseline.residual
    # Computed once: the long-baseline gate needs the residuals' lengths too.
    length = residual_length(residual)
    probability = motion_probability(
        residual, fit.residual_scale, noise_floor=s.noise_floor, low=s.z_low, high=s.z_high, length=length
    )
    if texture is not None:
        probability *= texture
    consistency = None
    if s.photometric and checks:
        photometric = photometric_support(
            gray, baseline.reference, baseline.flow, residual, flow_error_scale=s.flow_error_scale
        )
        probability *= photometric
        consistency = photometric
    if baseline.backward is not None and checks:
        agreement = flow_consistency(baseline.flow, baseline.backward)
        probability *= agreement
        consistency = agreement if consistency is None else consistency * agreement
    if baseline.seen is not None:
        # Times the 0/1 mask: the probability is finite and >= 0, so this zeroes exactly the
        # unseen pixels, ~4x faster than a boolean-mask assignment.
        np.multiply(probability, baseline.seen, out=probability)
    return probability, length, consistency


def find_fixed_pixels(
    motion: FrameMotion,
    frames: WorkingFrames,
    gray: np.ndarray,
    state: SequenceState,
    settings: EvidenceSettings,
) -> np.ndarray | None:
    """This frame's pixels fixed to the image, with the strip the camera brought out from under them.

    Counts the frame pair into ``state.image_fixed`` (working size) and, with ``fixed_fine``, the
    frame's own ``gray`` into ``state.fine_fixed``; ``state.fixed_mask`` (left out of the next camera
    fit) is their union. None when nothing is fixed or ``fixed_frames`` is 0.
    """
    if settings.fixed_frames <= 0:
        return None
    state.fixed_mask = state.image_fixed.update(frames.gray, frames.reference_gray, motion.short.reference)
    if settings.fixed_fine:
        fit = motion.short.fit
        shift = scene_shift(fit.transform, frames.size, frames.scale) if fit.reliable else (0.0, 0.0)
        fine = state.fine_fixed.update(gray, shift, frames.size)
        if fine is not None:
            state.fixed_mask = state.fixed_mask | fine
    return fixed_and_uncovered(state.fixed_mask, motion)


def fixed_and_uncovered(fixed: np.ndarray, motion: FrameMotion) -> np.ndarray | None:
    """The pixels fixed to the image and those the camera has brought out from under them.

    Scene content appears from behind an overlay as it does at the frame's border: a reference
    never saw it, so its flow and residual mean nothing there. Both baselines' references count
    (the long one's strip is wider). None when nothing is fixed.
    """
    if not fixed.any():
        return None
    h, w = fixed.shape
    out = fixed.copy()
    for baseline in (motion.short, motion.long):
        if baseline is not None:
            # Each current pixel's place in the reference (reference -> current homography inverted).
            came_from = cv2.warpPerspective(
                fixed.view(np.uint8), baseline.fit.transform, (w, h), flags=cv2.INTER_NEAREST
            )
            out |= came_from.view(bool)
    return out


def accumulate_evidence(
    motion: FrameMotion,
    frames: WorkingFrames,
    settings: EvidenceSettings,
    accumulator: EvidenceAccumulator,
    timings: dict[str, float],
    fixed: np.ndarray | None = None,
) -> Evidence:
    """This frame's foreground probability over both baselines, accumulated into ``accumulator``.

    The long baseline makes slow objects stand out; it is believed only where the short residual is at
    least mildly unusual, or is what the long one predicts at constant velocity (a slow object's is too
    small for the first test): that keeps out the trail a fast object leaves over several frames, where
    the short residual is noise only. Pixels ``fixed`` to the image (:class:`ImageFixedPixels`) get
    none.
    """
    s = settings
    t0 = time.perf_counter()
    short = motion.short
    # Depends on the current frame only: computed once for both baselines.
    texture = (
        texture_confidence(frames.gray, full_contrast=s.texture_contrast) if s.texture_contrast > 0 else None
    )
    probability, length, consistency = baseline_probability(short, frames.gray, s, texture, checks=True)
    t1 = time.perf_counter()
    timings["evidence"] = (t1 - t0) * 1000
    long = motion.long
    if long is not None:
        probability_long, length_long, _ = baseline_probability(long, frames.gray, s, texture, checks=False)
        if long.fit.reliable or not short.fit.reliable:
            plausible = long_baseline_gate(
                short.residual,
                long.residual,
                max(short.fit.residual_scale, s.noise_floor),
                short.gap / long.gap,
                low=s.long_gate_low,
                high=s.long_gate_high,
                ratio_low=s.long_ratio_low,
                ratio_high=s.long_ratio_high,
                short_length=length,
                long_length=length_long,
            )
            if consistency is not None:
                # The short baseline's occlusion and photometric checks apply to the long one too.
                plausible *= consistency
            np.maximum(probability, probability_long * plausible, out=probability)
        timings["evidence_long"] = (time.perf_counter() - t1) * 1000
    if fixed is not None:
        probability[fixed] = 0.0
    trust = 1.0 if short.fit.reliable else s.unreliable_trust
    if s.carry_along_flow:
        accumulated = accumulator.update(probability, short.prewarp, trust=trust, flow=short.flow)
    else:
        accumulated = accumulator.update(probability, short.fit.transform, trust=trust)
    snapped = accumulated
    if s.guided_radius > 0:
        # Snap the blurry evidence to image edges before thresholding.
        snapped = guided_filter(frames.gray, accumulated, s.guided_radius, s.guided_eps)
    return Evidence(accumulated=accumulated, snapped=snapped)


# -- find regions --------------------------------------------------------------------------------------


@dataclass
class FoundRegions:
    """Objects of the current frame at working size, before tracking.

    Attributes
    ----------
    regions : list of Region
        One per object; boxes tightened to the colour mask and shrunk towards the moving core.
    labels : ndarray
        ``(H, W)`` int32 region label per pixel (0 = background).
    mask : ndarray
        ``(H, W)`` bool object mask the boxes come from (colour-filled at 0.5 when ``colour_fill``):
        the next camera fit leaves it out.
    colour_score : ndarray or None
        ``(H, W)`` float32 blend of colour posterior and evidence (None without colour fill or regions).
    """

    regions: list[Region]
    labels: np.ndarray
    mask: np.ndarray
    colour_score: np.ndarray | None = None


def find_regions(evidence: Evidence, frames: WorkingFrames, settings: RegionSettings) -> FoundRegions:
    """Threshold and clean the evidence, split it into regions, fill them with colour, shrink the boxes."""
    s = settings
    ww, wh = frames.size
    motion_mask = evidence.snapped > s.mask_threshold
    motion_mask = cv2.morphologyEx(motion_mask.view(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    motion_mask = cv2.morphologyEx(motion_mask, cv2.MORPH_CLOSE, np.ones((5, 5), np.uint8)).view(bool)
    min_area = max(4, int(s.min_area_frac * ww * wh))
    if frames.object_px > 0:
        # A region as small as the smallest object asked for is kept (a fraction of the frame would
        # drop small objects on large frames).
        min_area = max(4, min(min_area, int(frames.object_px**2)))
    merge_radius = max(1, int(s.merge_frac * np.hypot(ww, wh)))
    # Boxes come from the motion mask alone: the colour fill makes masks fuller but its stray
    # pixels would stretch boxes.
    regions, labels = extract_regions(motion_mask, evidence.accumulated, min_area, merge_radius)
    mask = labels > 0
    colour_score = None
    if s.colour_fill and regions:
        colour_score = refine.colour_blend(
            frames.bgr, evidence.snapped, labels, regions, bins=s.colour_bins, weight=s.colour_weight
        )
        mask = cv2.morphologyEx(
            (colour_score > 0.5).view(np.uint8), cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)
        ).view(bool)
        if s.tighten_boxes:
            regions = [tighten_region(r, mask) for r in regions]
    if s.core_level > 0:
        regions = [
            core_region(r, mask, evidence.accumulated, level=s.core_level, rim_weight=s.core_rim_weight)
            for r in regions
        ]
    return FoundRegions(regions=regions, labels=labels, mask=mask, colour_score=colour_score)


# -- track ---------------------------------------------------------------------------------------------


@dataclass
class TrackedObjects:
    """The reported objects of the current frame.

    Attributes
    ----------
    detections : list of Detection
        Confirmed tracks' boxes in frame pixels.
    boxes : list of (x1, y1, x2, y2)
        The same boxes at working size.
    """

    detections: list[Detection]
    boxes: list[tuple[int, int, int, int]]


def track_regions(
    found: FoundRegions,
    residual: np.ndarray,
    transform: np.ndarray,
    scale: tuple[float, float],
    evidence: np.ndarray,
    tracker: tracking.BoxTracker,
    settings: TrackSettings,
) -> TrackedObjects:
    """Merge regions on one tracked object, update ``tracker``, report the confirmed tracks.

    A track is reported once seen ``min_hits`` times and only while its running mean evidence is at
    least ``min_track_score`` plus ``track_score_background`` times the frame's mean evidence outside
    every region.
    """
    regions, labels = found.regions, found.labels
    sx, sy = scale
    predicted = None
    if regions:
        boxes = np.array([r.box for r in regions], np.float64)
        predicted = tracker.predict(transform)
        groups = tracking.group_boxes_by_prediction(boxes, predicted)
    else:
        boxes, groups = np.zeros((0, 4)), []
    merged = tracking.merge_boxes(boxes, groups)
    areas = np.array([sum(regions[i].area for i in g) for g in groups], np.float64)
    scores = np.array([sum(regions[i].score * regions[i].area for i in g) for g in groups]) / np.maximum(
        areas, 1
    )

    # Measured only for the groups that need it: those that start a track, and the reported ones.
    @functools.cache
    def own_motion(k: int) -> np.ndarray:
        return _group_motion(labels, regions, groups[k], merged[k], residual)

    ids = tracker.update(merged, scores, transform, predicted=predicted, velocity_of=own_motion)
    gate = settings.min_track_score
    if settings.track_score_background > 0:
        # The gate rises with the evidence outside every region: where the camera model explains
        # the background poorly (water, parallax, flow errors), stray evidence is common and a
        # track has to stand out further from it; on a clean background a weak but steadily
        # moving object is kept. Region scores are mean evidence, so sum minus theirs is the rest.
        covered = float(sum(r.area for r in regions))
        outside = evidence.size - covered
        if outside > 0:
            rest = float(evidence.sum()) - sum(r.score * r.area for r in regions)
            gate += settings.track_score_background * max(rest, 0.0) / outside
    detections: list[Detection] = []
    working_boxes: list[tuple[int, int, int, int]] = []
    for k, (box, score, area, track_id) in enumerate(zip(merged, scores, areas, ids, strict=True)):
        track = tracker.track(track_id)
        if track is None or track.hits < settings.min_hits or track.mean_score < gate:
            continue
        working_boxes.append(tuple(int(v) for v in box))
        own = own_motion(k)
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
    return TrackedObjects(detections=detections, boxes=working_boxes)


def _group_motion(
    labels: np.ndarray, regions: list[Region], group: list[int], box: np.ndarray, residual: np.ndarray
) -> np.ndarray:
    """Own motion (working px/frame) of the regions ``group`` on one object: minus the mean residual
    of their pixels, read inside their merged ``box`` only."""
    x1, y1, x2, y2 = (int(v) for v in box)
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
    return -total / px


# -- refine the mask -----------------------------------------------------------------------------------


def hug_score(
    frames: WorkingFrames, found: FoundRegions, evidence: np.ndarray, settings: MaskSettings
) -> np.ndarray:
    """The reported mask's score before the weak parts are dropped (``mask_hug`` and what follows it).

    The second colour model on the boxes' stricter cores, each box's own level, the filled holes.
    """
    s = settings
    # Only the refinement's boxes are tighter: the reported boxes and the camera fit's
    # exclusion (the found mask) stay as they are.
    hug_boxes = [r.box for r in found.regions]
    if s.mask_core_level > 0:
        hug_boxes = [
            core_region(r, found.mask, evidence, level=s.mask_core_level, rim_weight=0.0).box
            for r in found.regions
        ]
    hugged = refine.hug_score(
        frames.bgr,
        found.colour_score,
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
        hugged = refine.fill_holes(hugged, found.colour_score, s.hug_threshold, s.hole_fraction, s.hole_score)
    return hugged


@dataclass
class MaskScore:
    """The reported mask at working size, before tracking: one of two forms.

    Attributes
    ----------
    hugged : ndarray or None
        ``(H, W)`` float32 refined score (``mask_hug``): thresholded at ``hug_threshold`` after
        upsampling.
    plain : ndarray or None
        ``(H, W)`` bool mask when there is no refined score.
    """

    hugged: np.ndarray | None = None
    plain: np.ndarray | None = None


def refine_mask(
    frames: WorkingFrames, found: FoundRegions, evidence: np.ndarray, settings: MaskSettings
) -> MaskScore:
    """The reported mask's score at working size (:func:`hug_score`, or the plain mask clipped to the boxes).

    With ``mask_hug`` and a colour score, the refined score. Otherwise the found mask (or the colour
    score at the stricter ``colour_threshold``), clipped to the boxes (``clip_mask_to_boxes``).
    """
    s = settings
    if s.mask_hug and found.colour_score is not None:
        return MaskScore(hugged=hug_score(frames, found, evidence, s))
    mask_small = found.mask
    if found.colour_score is not None and s.colour_threshold != 0.5 and not s.mask_hug:
        # The reported mask is decided more strictly than the mask the boxes come from: the
        # stricter level trims the flow's blurry rim off the mask but would split boxes.
        mask_small = cv2.morphologyEx(
            (found.colour_score > s.colour_threshold).view(np.uint8),
            cv2.MORPH_OPEN,
            np.ones((3, 3), np.uint8),
        ).view(bool)
    if s.clip_mask_to_boxes and found.regions:
        # The reported mask agrees with the boxes: the rim the boxes were shrunk off (smeared flow,
        # ground parallax, splashes) is left out of it too. The camera fit still excludes the
        # whole unclipped mask next frame.
        inside_boxes = np.zeros_like(mask_small)
        for r in found.regions:
            x1, y1, x2, y2 = r.box
            inside_boxes[y1:y2, x1:x2] = True
        mask_small = mask_small & inside_boxes
    return MaskScore(plain=mask_small)


def report_mask(
    score: MaskScore,
    evidence: np.ndarray,
    reported_boxes: list[tuple[int, int, int, int]],
    full_size: tuple[int, int],
    settings: MaskSettings,
) -> np.ndarray:
    """The full-size uint8 mask (0/255) from the working-size :class:`MaskScore`, after tracking.

    A refined score loses the parts much weaker than the frame's strongest (the best part inside
    each of ``reported_boxes`` is kept), is interpolated to ``full_size`` (w, h) and thresholded
    there; a plain mask is resized.
    """
    s = settings
    if score.hugged is not None:
        hugged = score.hugged
        if s.component_level > 0:
            # After tracking: each reported object keeps its best part however slowly it moves.
            hugged = refine.drop_weak_components(
                hugged, evidence, s.hug_threshold, s.component_level, keep_boxes=reported_boxes
            )
        return refine.upsample_threshold(hugged, full_size, s.hug_threshold)
    mask = cv2.resize(score.plain.view(np.uint8) * np.uint8(255), full_size, interpolation=cv2.INTER_LINEAR)
    return cv2.threshold(mask, 127, 255, cv2.THRESH_BINARY)[1]


def snap_reported_mask(
    mask: np.ndarray,
    gray: np.ndarray,
    detections: list[Detection],
    frames: WorkingFrames,
    settings: MaskSettings,
) -> np.ndarray:
    """The reported mask with its outline on the frame's edges around the reported boxes (``snap_radius``
    working px, :func:`~motionscope.mask_edges.snap_mask_to_edges`); after the boxes are fitted, so
    they do not change. ``gray`` is the frame at full size."""
    if settings.snap_radius <= 0 or not detections:
        return mask
    radius = settings.snap_radius * max(frames.scale)
    return snap_mask_to_edges(mask, gray, [d.box for d in detections], radius, settings.snap_level)
