"""Settings of the default detector, one group per step.

Each step of :mod:`motionscope.motion.detector` reads one group: :class:`FrameSettings` (working sizes,
contrast), :class:`MotionSettings` (flow and camera fit), :class:`EvidenceSettings` (probability and
accumulation), :class:`RegionSettings` (regions and boxes), :class:`MaskSettings` (the reported mask) and
:class:`TrackSettings` (tracking and the report gate). :class:`DefaultSettings` holds one of each.

Every setting keeps the flat name it had in 0.1 (names are unique across the groups):
``DefaultSettings(min_hits=3)``, ``settings.min_hits`` and ``--set min_hits=3`` all reach
``settings.tracking.min_hits``; :data:`SETTING_GROUP` maps each name to its group.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from ..mask_edges import SNAP_LEVEL, SNAP_RADIUS


@dataclass
class FrameSettings:
    """Sizes the frames are worked at, and their contrast (:func:`prepare_frames`).

    The working scale follows the frame and the smallest object asked for: the working image's
    longer side (the width of a landscape frame) is the frame's longer side times
    ``object_work_px / min_object`` (an object of ``min_object`` frame px is then ``object_work_px``
    working px, about the least the flow, the 3x3 opening of the motion mask and the region size
    limit let through), clipped to [``work_width``, ``max_work_width``] and to the frame
    (:func:`~motionscope.motion.steps.working_size`). The limits hold for the longer side so that a
    portrait frame is worked at the same scale as the same frame turned landscape. The flow is
    computed at the working size (:attr:`MotionSettings.flow_finest_scale`).

    Attributes
    ----------
    work_width : int
        Smallest longer side of the internal working image, px (the other keeps the aspect ratio);
        frames smaller are used as they are. With ``min_object`` 0 it is the working longer side.
    min_object : float
        Smallest object to find, frame px (its shorter side): sets the working scale (see above) and
        the smallest region (:attr:`RegionSettings.min_area_frac`). Smaller finds smaller objects at
        a finer, slower working size (``--min-object`` on the command line); 0 = a fixed
        ``work_width``. 16 (a 320 x 180 working size at 1280 x 720) keeps the profile within 2x DIS
        ULTRAFAST at 854 x 480 and 720p; 12 finds a little more (moving-camera-boxes recall 0.152
        against 0.138, DAVIS J 0.607 against 0.585) at about 2.3x (docs/default_profile.md).
    object_work_px : float
        Working px an object of ``min_object`` frame px spans.
    max_work_width : int
        Largest longer side of the working image, px (bounds the cost on large frames; reach beyond it needs a smaller
        ``min_object`` on a cropped or ``--resize``d input).
    contrast : bool
        Equalise dark frames before the flow.
    duplicate_level : float
        A frame whose mean absolute gray difference (on a 4x subsampled grid, 0-255 levels) to the last
        distinct frame is below this repeats it (a low-rate clip stored at a higher rate): it gets the
        last distinct frame's result, and the next distinct frame is compared with that one, so a
        repeated frame is neither "no motion" nor the next pair a double step; 0 = off.
    """

    work_width: int = 256
    min_object: float = 16.0
    object_work_px: float = 4.0
    max_work_width: int = 640
    contrast: bool = True
    duplicate_level: float = 0.5


@dataclass
class MotionSettings:
    """Flow and camera fit of each frame pair (:class:`MotionEstimator`): the short baseline and
    the long one ``long_gap`` frames back.

    Attributes
    ----------
    flow_preset : str
        DIS preset of the short-baseline flow: ultrafast, fast or medium.
    flow_finest_scale : int
        Finest pyramid level of the short-baseline flow (0 = the working size, 1 = half of it, ...).
        DIS never looks at images finer than this level and upsamples its flow from there: level 1 at
        the working size replaces a flow at 1.67x the working size and level 2 (the preset's), which
        saw a coarser image (107x60 against 128x72 at 854x480) and needed its own pyramid and a
        second pre-warp (docs/default_profile.md).
    aux_flow_preset : str
        DIS preset of the long-baseline flow (at the working size, the preset's finest level).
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
    occlusion_check : bool
        Forward-backward flow check on the short baseline: uncovered background (a trail behind
        moving objects) is not evidence.
    long_gap : int
        Frames back of a second, long-baseline flow that makes slow objects stand out (0 = off).
    prewarp : bool
        Warp the reference by the predicted camera motion before the flow (flat regions then follow
        the camera instead of a neighbouring object).
    second_plane : bool
        Also explain the background with a second homography (parallax of a ground plane) when one
        spans the frame width.
    """

    flow_preset: str = "ultrafast"
    flow_finest_scale: int = 1
    aux_flow_preset: str = "ultrafast"
    back_flow_preset: str = "fast"
    occlusion_check: bool = False
    prewarp: bool = True
    long_gap: int = 3
    camera_method: str = "ransac"
    camera_threshold: float = 1.0
    sample_step: int = 10
    min_inlier_ratio: float = 0.3
    second_plane: bool = False


@dataclass
class EvidenceSettings:
    """Residual motion -> foreground probability, and its accumulation over frames
    (:func:`accumulate_evidence`).

    Attributes
    ----------
    noise_floor : float
        Smallest background flow noise (working px) residuals are divided by.
    z_low, z_high : float
        Normalised residual mapped to foreground probability 0 and 1.
    evidence_keep : float
        Weight of the warped previous evidence in the temporal accumulation.
    unreliable_trust : float
        Weight of the new evidence when the camera fit is unreliable (relative to a good fit).
    guided_radius, guided_eps : int, float
        Guided filter (gray frame as guide) snapping evidence to image edges; radius 0 turns it off.
    texture_contrast : float
        Local RMS gradient (gray levels/px) at which flow is fully trusted; 0 trusts flow everywhere.
    photometric : bool
        Weigh evidence by whether the flow explains the pixel better than the camera does.
    flow_error_scale : float
        Gray-level error of the flow warp that halves the evidence (uncovered background has no
        match); 0 = off.
    carry_along_flow : bool
        Carry the previous evidence along the dense flow (with the objects) rather than with the
        camera only (which leaves a trail behind moving objects).
    long_gate_low, long_gate_high : float
        Short-baseline normalised residual over which the long-baseline evidence is let through (0 to 1).
    long_ratio_low, long_ratio_high : float
        The long-baseline evidence is also let through (0 to 1) where the short residual is this
        fraction of the long one scaled down by the gap ratio: a slow object moving steadily (ratio
        ~1) whose short residual is below the absolute gate, but not the trail a fast object leaves
        (short residual ~0 there); ``long_ratio_high`` 0 = off.
    fixed_frames : int
        Frame pairs of camera motion through which a pixel must stay unchanged in the image to be
        taken for something fixed to the camera (a logo, a caption, the camera's own vehicle:
        :class:`~motionscope.motion.image_fixed.ImageFixedPixels`), which gets no evidence; 0 = off.
        It needs the reference warped by the predicted camera motion (``MotionSettings.prewarp``).
    fixed_fine : bool
        With ``fixed_frames``, also look for thin overlays the working size cannot see (text, a clock's
        digits) at every second pixel of the frame itself, every 4th frame
        (:class:`~motionscope.motion.image_fixed.FineFixedPixels`).
    """

    noise_floor: float = 0.25
    z_low: float = 2.0
    z_high: float = 6.0
    texture_contrast: float = 6.0
    photometric: bool = True
    flow_error_scale: float = 0.0
    long_gate_low: float = 1.0
    long_gate_high: float = 3.0
    long_ratio_low: float = 0.3
    long_ratio_high: float = 0.6
    evidence_keep: float = 0.5
    unreliable_trust: float = 0.3
    carry_along_flow: bool = True
    guided_radius: int = 0
    guided_eps: float = 0.01
    fixed_frames: int = 25
    fixed_fine: bool = True


@dataclass
class RegionSettings:
    """Evidence -> regions and their boxes (:func:`find_regions`).

    Attributes
    ----------
    mask_threshold : float
        Evidence above which a pixel is foreground.
    colour_fill : bool
        Re-decide pixels around each region with an object-vs-surroundings colour model.
    colour_weight : float
        Weight of the colour posterior against motion evidence in the fill.
    colour_bins : int
        Histogram bins per channel of the colour model.
    min_area_frac : float
        Smallest region, as a fraction of the working frame area; with
        :attr:`FrameSettings.min_object` set, regions down to the area of that object
        (``object_work_px`` squared working px) are kept too where that is smaller.
    merge_frac : float
        Blobs closer than this fraction of the frame diagonal are merged into one object.
    tighten_boxes : bool
        Shrink each motion box to the colour-refined mask inside it (removes the flow's halo).
    core_level : float
        Boxes are shrunk to the mask pixels with at least this accumulated evidence (the object's
        confidently moving core; the weaker rim is smeared flow, ground parallax, splashes); 0 = off.
    core_rim_weight : float
        How far (fraction) each side of the core's box is moved back towards the full region's box.
    boxes_from_mask : bool
        After tracking, each reported box becomes the bounding box of the reported (full-size) mask's
        pixels inside it (:func:`~motionscope.motion.regions.fit_boxes_to_mask`): the mask leaves out
        the flow's halo and the smeared rim the evidence boxes still hold. The tracker's state is
        unchanged; a box with too few mask pixels is kept as it is.
    mask_box_rim : float
        Each side of a box fitted to the mask is moved back towards the tracked box by at most this
        fraction of the fitted box's width (height): the mask under-covers weak or new objects by a
        fraction of their size, while the halo it cuts can be several times a small object's size.
    split_parts : bool
        With ``boxes_from_mask``, each separate part of the mask inside a reported box (8-connected,
        after a closing of ``object_work_px`` working px) becomes its own box: neighbours the regions
        or the tracker merged (a group, two cars) are reported apart. The largest part keeps the
        track's identity, the others are reported without one.
    split_min_fraction : float
        A part is split off only with at least this fraction of the box's largest part's area (and at
        least the smallest region's area); smaller parts stay inside the largest part's box.
    split_motion_px, split_motion_fraction : float
        ... and only when its own motion (the residual flow over it) differs from the largest part's
        by more than ``split_motion_px`` working px and ``split_motion_fraction`` of the larger of the
        two: the parts of one object move together (a paraglider and its wing), neighbours seldom do.
        ``split_motion_px`` < 0 = split by the gap alone.
    cut_shadows : bool
        The boxes are fitted to the mask without each box's cast shadow
        (:func:`~motionscope.motion.shadows.shadow_free_box`): mask pixels that are the ground
        around the box darkened (brightness ratio in ``[shadow_low, shadow_high]``) with its colour
        (chromaticity within ``shadow_chroma``) and its grain. Measured on a crop of the frame around
        the box (a drone's car and its shadow are a few working px), for each track every other frame
        (:class:`~motionscope.motion.shadows.TrackShadowCuts`). The reported mask keeps the shadow (a
        cut mask lost dark grey object parts inside the boxes).
    shadow_low, shadow_high, shadow_chroma : float
    """

    mask_threshold: float = 0.35
    min_area_frac: float = 0.002
    merge_frac: float = 0.04
    colour_fill: bool = True
    colour_weight: float = 0.5
    colour_bins: int = 12
    tighten_boxes: bool = True
    core_level: float = 0.7
    core_rim_weight: float = 0.4
    boxes_from_mask: bool = True
    mask_box_rim: float = 0.1
    split_parts: bool = False
    split_min_fraction: float = 0.0
    split_motion_px: float = 1.0
    split_motion_fraction: float = 0.3
    cut_shadows: bool = True
    shadow_low: float = 0.35
    shadow_high: float = 0.9
    shadow_chroma: float = 0.08


@dataclass
class MaskSettings:
    """The reported mask (:func:`refine_mask`); none of these changes the boxes.

    Attributes
    ----------
    colour_threshold : float
        Level the blend of colour posterior and evidence must exceed for a pixel to be in the
        reported mask when ``mask_hug`` is off (the boxes and the camera fit's exclusion use 0.5).
    clip_mask_to_boxes : bool
        Leave mask pixels outside every region's (shrunk) box out of the reported mask.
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
    snap_radius : float
        The reported mask's outline is moved onto the frame's edges around each reported box, after
        the boxes are fitted (:func:`~motionscope.mask_edges.snap_mask_to_edges`, a guided filter of
        the mask by the gray frame): its window radius in working px (the interpolated outline is off
        the edge by about that much); 0 = off.
    snap_level : float
        Level (0-1) of the filtered mask above which a pixel is in the mask.
    """

    colour_threshold: float = 0.55
    clip_mask_to_boxes: bool = True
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
    snap_radius: float = SNAP_RADIUS
    snap_level: float = SNAP_LEVEL


@dataclass
class TrackSettings:
    """Regions -> tracked, reported boxes (:func:`track_regions`).

    Attributes
    ----------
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
    """

    min_hits: int = 2
    min_track_score: float = 0.45
    track_score_background: float = 2.0
    max_misses: int = 5


#: Group attribute of :class:`DefaultSettings` -> its settings class, in the order the steps run.
GROUPS: dict[str, type] = {
    "frame": FrameSettings,
    "motion": MotionSettings,
    "evidence": EvidenceSettings,
    "regions": RegionSettings,
    "mask": MaskSettings,
    "tracking": TrackSettings,
}

#: Flat setting name (``--set`` key, 0.1 field name) -> the group attribute that holds it.
SETTING_GROUP: dict[str, str] = {
    f.name: group for group, cls in GROUPS.items() for f in dataclasses.fields(cls)
}


@dataclass(init=False)
class DefaultSettings:
    """Settings of the default detector: one group per step (see the module docstring).

    Parameters
    ----------
    frame, motion, evidence, regions, mask, tracking : settings group, optional
        The groups; each left out gets its defaults.
    **settings
        Single settings by their flat names (``min_hits=3``), applied on top of the groups.

    Attributes
    ----------
    frame : FrameSettings
        ``work_width``, ``min_object``, ``object_work_px``, ``max_work_width``, ``contrast``,
        ``duplicate_level``.
    motion : MotionSettings
        ``flow_preset``, ``flow_finest_scale``, ``aux_flow_preset``, ``back_flow_preset``, ``occlusion_check``, ``prewarp``, ``long_gap``, ``camera_method``,
        ``camera_threshold``, ``sample_step``, ``min_inlier_ratio``, ``second_plane``.
    evidence : EvidenceSettings
        ``noise_floor``, ``z_low``, ``z_high``, ``texture_contrast``, ``photometric``,
        ``flow_error_scale``, ``long_gate_low``, ``long_gate_high``, ``long_ratio_low``,
        ``long_ratio_high``, ``evidence_keep``, ``unreliable_trust``, ``carry_along_flow``,
        ``guided_radius``, ``guided_eps``, ``fixed_frames``, ``fixed_fine``.
    regions : RegionSettings
        ``mask_threshold``, ``min_area_frac``, ``merge_frac``, ``colour_fill``, ``colour_weight``,
        ``colour_bins``, ``tighten_boxes``, ``core_level``, ``core_rim_weight``, ``boxes_from_mask``,
        ``mask_box_rim``, ``split_parts``, ``split_min_fraction``, ``split_motion_px``, ``split_motion_fraction``,
        ``cut_shadows``, ``shadow_low``, ``shadow_high``, ``shadow_chroma``.
    mask : MaskSettings
        ``colour_threshold``, ``clip_mask_to_boxes``, ``mask_hug``, ``hug_weight``, ``hug_bins``,
        ``hug_bands``, ``hug_radius``, ``hug_threshold``, ``mask_core_level``, ``hug_relative``,
        ``hug_level_low``, ``hug_level_high``, ``hole_fraction``, ``hole_score``, ``component_level``,
        ``snap_radius``, ``snap_level``.
    tracking : TrackSettings
        ``min_hits``, ``min_track_score``, ``track_score_background``, ``max_misses``.

    Notes
    -----
    A flat name read or set on the settings (``settings.min_hits = 3``) reads or replaces the field of
    its group; a set replaces the group by a changed copy, so groups shared with other settings objects
    (``dataclasses.replace`` shares the untouched ones) are never changed under them.
    """

    frame: FrameSettings = field(default_factory=FrameSettings)
    motion: MotionSettings = field(default_factory=MotionSettings)
    evidence: EvidenceSettings = field(default_factory=EvidenceSettings)
    regions: RegionSettings = field(default_factory=RegionSettings)
    mask: MaskSettings = field(default_factory=MaskSettings)
    tracking: TrackSettings = field(default_factory=TrackSettings)

    def __init__(
        self,
        frame: FrameSettings | None = None,
        motion: MotionSettings | None = None,
        evidence: EvidenceSettings | None = None,
        regions: RegionSettings | None = None,
        mask: MaskSettings | None = None,
        tracking: TrackSettings | None = None,
        **settings: Any,
    ) -> None:
        given = {
            "frame": frame,
            "motion": motion,
            "evidence": evidence,
            "regions": regions,
            "mask": mask,
            "tracking": tracking,
        }
        unknown = sorted(set(settings) - set(SETTING_GROUP))
        if unknown:
            raise TypeError(f"DefaultSettings got unexpected setting(s): {', '.join(unknown)}")
        for group, cls in GROUPS.items():
            value = given[group] if given[group] is not None else cls()
            changes = {k: v for k, v in settings.items() if SETTING_GROUP[k] == group}
            object.__setattr__(self, group, dataclasses.replace(value, **changes) if changes else value)

    @classmethod
    def setting_fields(cls) -> list[dataclasses.Field]:
        """The fields of every group, in group order: one per flat setting name (``--set`` key)."""
        return [f for group in GROUPS.values() for f in dataclasses.fields(group)]

    def __getattr__(self, name: str) -> Any:
        # Only reached when normal lookup fails: the flat names of 0.1 read their group's field.
        group = SETTING_GROUP.get(name)
        if group is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        return getattr(getattr(self, group), name)

    def __setattr__(self, name: str, value: Any) -> None:
        group = SETTING_GROUP.get(name)
        if group is None:
            object.__setattr__(self, name, value)
        else:
            object.__setattr__(self, group, dataclasses.replace(getattr(self, group), **{name: value}))
