"""Recognition stage: scene, setting and a label for every detection (thesis 3.8-3.9.1, 4.2-4.3).

Puts together colour measurement and scene parts (:mod:`.scene`), the case base (:mod:`.cases`) and
learned evidence (:mod:`.learned`): by default the FastestDet detector shipped in the package, run on
the square crops of up to four tracks at a time (a 2x2 mosaic), a new track first, each track again
every ``object_every_n_frames`` frames, never more than once every ``object_min_gap`` frames
(:class:`~.learned.TrackObjectEvidence`); a models folder can replace it and add the ADE20K scene
parser. ``use_object_model=False`` leaves the thesis's colour rules and case base alone. The scene map is
computed at 160 px width and refreshed only every ``scene_every_n_frames`` frames (scenes change slowly
compared with objects), and the case base is a handful of comparisons per detection.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import cv2
import numpy as np

from ..boxes import (
    clear_boxes,
    clip_box,
    enclosing_box,
    iou_and_inside,
    mask_within,
    pixel_box,
    touches_border,
)
from ..detector import MotionField
from ..errors import InputError, OptionError
from ..mask_edges import SNAP_RADIUS, snap_mask_to_edges
from ..results import Box, CameraMotion, Detection, Scene, fill_boxes
from ..threads import THREADS_PER_CORE, max_threads
from .cases import (
    CaseBase,
    TrackAspectHistory,
    TrackLabelSmoother,
    detection_features,
    evaluate_cases,
    load_case_base,
)
from .colour import ColourThresholds, load_colour_thresholds
from .learned import (
    RUNTIMES,
    ObjectSettingEvidence,
    TrackObjectEvidence,
    check_models_folder,
    crop_fits,
    detect_in_mosaic,
    load_object_detector,
    load_scene_parser,
    models_folder_warning,
    object_crop,
    scene_model_folder,
    shift_boxes,
)
from .motion_cue import (
    ENGINE_CUE,
    MOVING_LABELS,
    LearnedTrack,
    LearnedTracks,
    colour_object_mask,
    grown_object_mask,
    parts_of_added_objects,
    pieces_beside_objects,
)
from .scene import SceneResult, SceneRules, SequenceSetting, part_shares, recognise_scene, upsample_map

#: What the object detector looks at in one run (``RecogniserSettings.object_view``).
OBJECT_VIEWS = ("auto", "crop", "frame", "alternate")

#: What a cue-found object adds to the mask (``RecogniserSettings.cue_mask``).
CUE_MASKS = ("none", "box", "colour")


@dataclass(frozen=True)
class RecogniserSettings:
    """Settings of :class:`Recogniser` (all settable with ``--set``).

    Attributes
    ----------
    models_dir : str or None
        Folder holding ``fastestdet/`` and/or ``deeplabv3-mnv2-ade20k/``: its FastestDet replaces the
        packaged one, its ADE20K parser is added. None = the packaged FastestDet only.
    scene_every_n_frames : int
        Recompute the colour rules' scene map every this many frames (1 = every frame). 10 gave the
        same boxes and classes as 5 on all three video sets with both recognisers (two clips keep a
        wrong setting five frames longer: rollerblade 6-10, uav-bike1 26-30) for 0.4 ms a frame less
        at 854x480 (a 3 ms scene every tenth frame).
    scene_width : int
        Working width of the colour scene rules.
    use_object_model : bool
        Use FastestDet evidence (the packaged model unless ``models_dir`` has one); False = the
        thesis's colour rules and case base alone (``--recogniser heuristics``).
    object_every_n_frames : int
        Look at each track with FastestDet again every this many frames.
    object_min_gap : int
        Run FastestDet at most once every this many frames (a new track first): its amortised cost is
        at most one forward (about one DIS ULTRAFAST flow) per this many frames.
    object_view : str
        What FastestDet looks at in a run: ``crop`` (the chosen track's square crop), ``frame`` (the
        whole frame, squashed into the square input; every track present gets evidence), ``auto``
        (default: the crop where its square window fits inside the frame, else the whole frame) or
        ``alternate`` (a track's crop, then the whole frame, in turn).
    object_runtime : str
        ``onnxruntime`` (default; 8 ms a forward on one thread here) or ``opencv`` (``cv2.dnn``, 28-74 ms).
    threads : int
        onnxruntime and LiteRT threads (0 = their default; the pipeline passes ``--threads``).
    use_scene_model : bool
        Use the ADE20K parser for the scene when ``models_dir`` has it (needs ``ai-edge-litert``;
        0.2-2 s a frame here, so it runs every ``scene_model_every_n_frames`` frames).
    scene_model_every_n_frames : int
        Recompute the scene with the ADE20K parser every this many frames (the map is kept in between).
    scene_model_alone : bool
        With the scene model, leave out its combination with the colour rules' texture (for comparison).
    smoothing_window : int
        Frames over which label scores are averaged per track id (1 = off).
    shape_window : int
        Frames over which the box aspect's median is taken per track id (feature ``track_aspect``;
        1 = this frame's aspect).
    setting_memory : int
        Scene refreshes over which the colour rules' outdoor evidence is averaged to decide the video's
        indoor/outdoor setting (:class:`~.scene.SequenceSetting`; 1 = each refresh decides alone).
    motion_cue : bool
        The second detection cue (:mod:`.motion_cue`): with the object model and a detector that
        exposes its motion field, learned objects of a moving class that move against their
        surroundings are reported even where the motion evidence missed them.
    cue_every_n_frames : int
        The object model looks at the whole frame every this many frames for the cue (these runs also
        give every track its learned evidence, and count towards ``object_min_gap``).
    cue_tighten : bool
        Replace a motion box by the learned box of the same object where the two agree.
    cue_mask : str
        What a cue-found object adds to the mask: ``colour`` (default: the pixels of its box with its
        colour rather than its surroundings', :func:`~.motion_cue.colour_object_mask`), ``box`` (its
        box filled: DAVIS train J 0.606 against 0.586 with ``none``, train-more 0.545 against 0.532,
        2026-12-16) or ``none``.
    cue_z : float
        Significance a learned track's relative motion needs (:class:`~.motion_cue.CueSettings` ``z``).
        8, not the 4 of independent samples: a track's samples are correlated from frame to frame
        (the box moves by the same flow it is measured on), so there are fewer independent ones than
        frames; 4 doubled the false positives on the odd DAVIS sequences (228 against 119 without
        the cue), 8 adds 3.
    cue_min_score : float
        Median detector score a learned track needs (``CueSettings.min_score``).
    cue_keeps_moved : bool
        A learned track the cue has once seen moving stays an object while the detector keeps it,
        without significant motion (``CueSettings.keep_moved``): the bear that slows down, the boat
        the camera follows.
    cue_hand_off : bool
        A learned track on a motion track's object (IoU >= 0.5) reports the object in the frames the
        motion evidence loses it (``CueSettings.hand_off``).
    cue_crop_sightings : bool
        The boxes of a crop look place the cue's tracks they see and count as a sighting
        (:meth:`~.motion_cue.LearnedTracks.sighted`), as a whole-frame run's do.
    cue_sole_objects : bool
        A motion box holding one learned object of a moving class and nothing else the detector sees
        (no other learned box overlaps it, of any class) is reported as that object's box and class:
        the rest of the motion box is what moves with it, its shadow, wake or spray
        (:meth:`~.motion_cue.LearnedTracks.sole_objects`). A person overlapping one vehicle or animal
        there is its rider, one object with it (:func:`~.motion_cue.riders_as_one`).
    cue_groups : bool
        With ``cue_sole_objects``, a motion box holding several learned objects of one moving class
        and nothing else the detector sees is reported as those objects: people walking together move
        as one, and the motion evidence has one box for the group.
    cue_crop_tracks : bool
        With ``cue_crop_sightings``, a crop look's box of a moving class that overlaps no learned
        track starts one: the crop, at several times the scale, sees objects too small for the
        whole-frame run (:meth:`~.motion_cue.LearnedTracks.sighted`).
    cue_window : int
        Samples (frames) of a learned track the cue's significance test and its label and score use
        (``CueSettings.window``; 25, 15 until the third session of 2026-12-24).
    cue_appearance_level : float
        Between the detector's runs a learned track follows its object by appearance where the flow
        moves its box onto something that does not look like it (normalised cross-correlation below
        this; :func:`~.motion_cue.follow_by_appearance`); 0 = by the flow alone.
    cue_fine_px : float
        A learned box of at most this many working px (longer side) is measured on a flow of its
        own crop, cut at frame resolution (:class:`~.motion_cue.LearnedTracks` ``fine_work_px``); 0 = never,
        which is cheaper and finds less (moving-camera-boxes recall 0.179 against 0.216).
    object_tiles : int
        Tracks one crop look can take: 4 puts up to four tracks' crops in a 2x2 mosaic in the
        detector's input (each at half its side; :func:`~.learned.detect_in_mosaic`), for the cost
        of one forward; 1 = one track's crop per look.
    object_extent : bool
        A motion box the learned detector sees as part of an object (a learned box of a moving class
        agrees with it and holds it, :func:`~.learned.learned_extent`) is reported grown to that
        object's box, measured at the track's looks and carried between them
        (:meth:`~.learned.TrackObjectEvidence.extended_box`): the motion evidence of a slow animal
        covers its textured flank, not its whole body. The mask gains the pixels of the grown box
        with the object's colour that join its motion mask (:meth:`Recogniser.draw_learned_objects`).
    absorb_parts : bool
        A motion box lying inside an object the second cue adds (``inside`` of its area) is a part of
        that object: the two are reported as one, the object as the cue found it under the motion
        box's track (:func:`~.motion_cue.parts_of_added_objects`), not as two boxes on one object.
    join_pieces : bool
        A motion box the learned detector sees nothing in, beside an object it sees and moving with
        it, is a piece of that object split off by something in front of it (a tree trunk before a
        rhino): the object is reported holding it (:func:`~.motion_cue.pieces_beside_objects`).
    unseen_at_border : bool
        A motion box at the frame's border that the learned detector has looked at and sees nothing
        in is not reported (nor drawn in the mask): there the motion evidence is least sure (content
        just entering the view, structure near the camera with the strongest parallax: grass, poles,
        palms), while an object coming into view is one the detector sees once enough of it is in.
        Boxes the second cue found, and every box before the detector's first run, are kept; only
        with a motion field (the default profile), so the ``thesis`` profile's boxes stay its own
        with ``--recogniser learned`` too.
    object_setting_weight : float
        Weight of the objects the whole-frame runs find in the video's indoor/outdoor setting
        (:class:`~.learned.ObjectSettingEvidence`: cars and cows say outdoors, beds and sinks
        indoors); 0 = the colour rules alone. Only where the whole frame is looked at (the second
        cue's runs): not with ``--recogniser heuristics`` or the ``thesis`` profile.
    learned_mask_snap : float
        The outline of the masks :meth:`Recogniser.draw_learned_objects` draws is moved onto the
        frame's edges around their boxes (:func:`~motionscope.mask_edges.snap_mask_to_edges`), as the
        default profile's ``snap_radius`` does for the motion mask: the window radius in working px of
        the motion field; 0 = off.
    """

    models_dir: str | None = None
    scene_every_n_frames: int = 10
    scene_width: int = 160
    use_object_model: bool = True
    object_every_n_frames: int = 8
    object_min_gap: int = 4
    object_view: str = "auto"
    object_runtime: str = "onnxruntime"
    threads: int = 0
    use_scene_model: bool = True
    scene_model_every_n_frames: int = 30
    scene_model_alone: bool = False
    smoothing_window: int = 15
    shape_window: int = 25
    setting_memory: int = 12
    motion_cue: bool = True
    cue_every_n_frames: int = 8
    cue_tighten: bool = False
    cue_mask: str = "colour"
    cue_z: float = 8.0
    cue_min_score: float = 0.4
    cue_keeps_moved: bool = True
    cue_hand_off: bool = True
    cue_crop_sightings: bool = True
    cue_fine_px: float = 16.0
    cue_appearance_level: float = 0.5
    cue_window: int = ENGINE_CUE.window
    cue_sole_objects: bool = True
    cue_groups: bool = True
    cue_crop_tracks: bool = True
    object_tiles: int = 4
    object_extent: bool = True
    absorb_parts: bool = True
    join_pieces: bool = True
    unseen_at_border: bool = True
    object_setting_weight: float = 0.5
    learned_mask_snap: float = SNAP_RADIUS


class Recogniser:
    """Labels detections from shape, motion, scene context and (optionally) learned evidence.

    Parameters
    ----------
    settings : RecogniserSettings
    case_base : CaseBase, optional
        Default: the packaged case base.
    thresholds : ColourThresholds, optional
        Default: the packaged colour thresholds.

    Attributes
    ----------
    scene_map : ndarray or None
        Class-id map (frame size) of the last scene computed, for writers and figures (upsampled
        from the working size on first access).
    last_scene : SceneResult or None
        The last scene computed (its ``map`` is at working size unless a scene model ran).
    warnings : list of str
        One line per model the settings asked for that could not be used (e.g. ``ai-edge-litert``
        missing); the recogniser goes on without it.
    last_timings_ms : dict
        Time of the last :meth:`recognise` call's parts: ``learned`` (the object model: its runs,
        their crops and the evidence kept from them; 0 on frames it does not run), ``cue`` (the second
        cue's tracks moved, measured and judged, every frame) and ``scene``.
    """

    def __init__(
        self,
        settings: RecogniserSettings | None = None,
        case_base: CaseBase | None = None,
        thresholds: ColourThresholds | None = None,
    ) -> None:
        self.settings = settings or RecogniserSettings()
        self.case_base = case_base or load_case_base()
        self.thresholds = thresholds or load_colour_thresholds()
        self.rules = SceneRules(work_width=self.settings.scene_width)
        s = self.settings
        validate_settings(s)
        # (once per recogniser: said where the settings were checked, it came four times a run)
        empty_folder = models_folder_warning(s.models_dir)
        self.warnings: list[str] = [empty_folder] if empty_folder else []
        self.object_model = (
            load_object_detector(s.models_dir, s.object_runtime, s.threads or None)
            if s.use_object_model
            else None
        )
        extend = (ENGINE_CUE.agree_iou, ENGINE_CUE.inside, s.cue_min_score) if s.object_extent else None
        self.object_evidence = TrackObjectEvidence(s.object_every_n_frames, s.object_min_gap, extend=extend)
        self.scene_model = None
        scene_folder = scene_model_folder(s.models_dir) if s.use_scene_model else None
        if scene_folder is not None:
            try:
                self.scene_model = load_scene_parser(scene_folder, s.scene_model_alone, s.threads or 1)
            except InputError as exc:
                self.warnings.append(f"{exc}; the scene comes from the colour rules")
        self.learned_tracks = (
            LearnedTracks(
                dataclasses.replace(
                    ENGINE_CUE,
                    z=s.cue_z,
                    min_score=s.cue_min_score,
                    keep_moved=s.cue_keeps_moved,
                    hand_off=s.cue_hand_off,
                    window=s.cue_window,
                ),
                fine_work_px=s.cue_fine_px,
                appearance_level=s.cue_appearance_level,
                groups=s.cue_groups,
                crop_tracks=s.cue_crop_tracks,
            )
            if s.motion_cue and self.object_model is not None
            else None
        )
        #: Track ids of the detections the second cue added in the last frame.
        self.cue_track_ids: set[int] = set()
        #: Track ids of the detections whose boxes were grown to the learned object in the last frame.
        self.grown_track_ids: set[int] = set()
        #: The motion boxes of the last frame's detections shrunk to the learned object or objects they
        #: held (:meth:`~.motion_cue.LearnedTracks.sole_objects`), by track id, each with the box of
        #: what is kept of it (the objects' enclosing box): the mask keeps only that part of them.
        self.shrunk_from: dict[int, tuple[Box, Box]] = {}
        self.joined_from: dict[int, Box] = {}
        #: The boxes of the last frame's detections left out at the frame's border (``unseen_at_border``).
        self.left_out_at_border: list[Box] = []
        # This frame's learned evidence by (track id, box): the labels, the pieces and the border
        # test ask for the same detections' (:meth:`_evidence`).
        self._frame_evidence: dict[tuple[int | None, Box], dict[str, float] | None] = {}
        #: Frame px per working px of the last motion field (None before one is seen).
        self._work_scale: float | None = None
        self.last_timings_ms: dict[str, float] = {}
        self.smoother = TrackLabelSmoother(s.smoothing_window)
        self.aspects = TrackAspectHistory(s.shape_window)
        self.sequence_setting = SequenceSetting(self.rules.indoor_threshold, s.setting_memory)
        self.object_setting = ObjectSettingEvidence(weight=s.object_setting_weight)
        self.last_scene: SceneResult | None = None
        self._frame_shape: tuple[int, int] | None = None
        self._full_map: np.ndarray | None = None
        self._frames = 0

    @property
    def scene_map(self) -> np.ndarray | None:
        """Class-id map of the last scene at the last frame's size (None before the first frame)."""
        if self.last_scene is None or self._frame_shape is None:
            return None
        if self._full_map is None:
            self._full_map = upsample_map(self.last_scene.map, self._frame_shape)
        return self._full_map

    def full_map(self, scene: SceneResult, shape: tuple[int, int]) -> np.ndarray:
        """Class-id map of ``scene`` at ``shape`` (``(H, W)``); cached while it is the last scene."""
        if scene is self.last_scene and tuple(shape) == self._frame_shape:
            return self.scene_map  # type: ignore[return-value]
        return upsample_map(scene.map, tuple(shape))

    def reset(self) -> None:
        """Forget the cached scene and the per-track label and shape history (between sources)."""
        self.smoother.reset()
        self.aspects.reset()
        self.object_evidence.reset()
        self.sequence_setting.reset()
        self.object_setting.reset()
        if self.learned_tracks is not None:
            self.learned_tracks.reset()
        self.cue_track_ids = set()
        self.shrunk_from = {}
        self.joined_from = {}
        self._work_scale = None
        self.last_scene = None
        self._frame_shape = None
        self._full_map = None
        self._frames = 0

    @property
    def _scene_stride(self) -> int:
        s = self.settings
        return s.scene_model_every_n_frames if self.scene_model is not None else s.scene_every_n_frames

    def _scene(self, frame_bgr: np.ndarray) -> SceneResult:
        stale = (
            self.last_scene is None
            or self._frame_shape != frame_bgr.shape[:2]
            or self._frames % max(self._scene_stride, 1) == 0
        )
        if stale:
            if self.scene_model is not None:
                part_map, setting, confidence = self.scene_model.parse(frame_bgr, self.thresholds, self.rules)
                self.last_scene = SceneResult(
                    part_map, part_shares(part_map), setting, confidence, work_map=part_map
                )
            else:
                self.last_scene = self._colour_scene(frame_bgr)
            self._frame_shape = frame_bgr.shape[:2]
            self._full_map = None
        return self.last_scene  # type: ignore[return-value]

    def _colour_scene(self, frame_bgr: np.ndarray) -> SceneResult:
        """The colour rules' scene with the setting decided over the video so far."""
        scene = recognise_scene(
            frame_bgr, self.thresholds, self.rules, full_size_map=False, all_colours=False
        )
        # The objects the whole-frame runs have found so far speak for the setting too.
        setting, confidence = self.sequence_setting.update(
            scene.outdoor_evidence, self.object_setting.evidence
        )
        if setting != scene.setting:  # lay the parts out for the video's setting (ceiling, not sky)
            scene = recognise_scene(
                frame_bgr, self.thresholds, self.rules, setting, full_size_map=False, all_colours=False
            )
        return dataclasses.replace(scene, setting=setting, setting_confidence=confidence)

    def mask_boxes(self, detections: list[Detection]) -> list[Detection]:
        """The detections of the last frame found by the second cue, which the mask should show.

        A cue-found object has no motion mask of its own (``cue_mask=none`` leaves it so).
        """
        if self.settings.cue_mask == "none" or not self.cue_track_ids:
            return []
        return [d for d in detections if d.track_id in self.cue_track_ids]

    def draw_learned_objects(
        self, frame_bgr: np.ndarray, detections: list[Detection], mask: np.ndarray
    ) -> np.ndarray:
        """``mask`` (frame size, uint8) with what the learned detector adds to the last frame's objects.

        The cue-found objects: with ``cue_mask=colour`` the pixels of each one's box that have its
        colour rather than its surroundings' (:func:`~.motion_cue.colour_object_mask`), with ``box``
        the whole box. The grown boxes (``object_extent``): the pixels of the box with the object's
        colour that join its motion mask (:func:`~.motion_cue.grown_object_mask`). The boxes shrunk to
        a sole learned object (``cue_sole_objects``): their motion box's pixels outside it cleared.
        Around the boxes drawn, the outline is then moved onto the frame's edges (``learned_mask_snap``; not a filled
        box of ``cue_mask=box``). Returns ``mask`` itself when there is nothing to draw, else a changed
        copy.
        """
        # An object holding a piece beside it is drawn in its own box (the piece has its motion mask).
        detections = [
            dataclasses.replace(d, box=self.joined_from[d.track_id]) if d.track_id in self.joined_from else d
            for d in detections
        ]
        found = self.mask_boxes(detections)
        grown = [d for d in detections if d.track_id in self.grown_track_ids]
        shrunk = [d for d in detections if d.track_id in self.shrunk_from]
        if not found and not grown and not shrunk and not self.left_out_at_border:
            return mask
        out = mask.copy()
        h, w = out.shape[:2]
        if self.left_out_at_border:  # a box left out is not in the mask either, but where another box is
            out = clear_boxes(out, self.left_out_at_border, [d.box for d in detections])
        if shrunk:  # what moved with a sole object (its shadow, wake) leaves its mask too
            cuts = [self.shrunk_from[d.track_id] for d in shrunk]
            out = mask_within(out, [motion for motion, _ in cuts], [kept for _, kept in cuts])
        for det in grown:
            drawn = grown_object_mask(frame_bgr, mask, det.box)
            if drawn is not None:
                x1, y1, x2, y2 = pixel_box(det.box, w, h)  # the rectangle the mask functions answer for
                out[y1:y2, x1:x2][drawn] = 255
        if self.settings.cue_mask == "box":
            return fill_boxes(self._snapped(out, frame_bgr, grown), found)
        for det in found:
            x1, y1, x2, y2 = pixel_box(det.box, w, h)
            drawn = colour_object_mask(frame_bgr, det.box)
            if drawn is None:
                out[y1:y2, x1:x2] = 255
            else:
                out[y1:y2, x1:x2][drawn] = 255
        return self._snapped(out, frame_bgr, grown + found)

    def _snapped(self, mask: np.ndarray, frame_bgr: np.ndarray, detections: list[Detection]) -> np.ndarray:
        """``mask`` with its outline on the frame's edges around ``detections`` (``learned_mask_snap``)."""
        if self.settings.learned_mask_snap <= 0 or self._work_scale is None or not detections:
            return mask
        radius = self.settings.learned_mask_snap * self._work_scale
        return snap_mask_to_edges(mask, frame_bgr, [d.box for d in detections], radius)

    def recognise(
        self,
        frame_bgr: np.ndarray,
        detections: list[Detection],
        camera: CameraMotion | None = None,
        motion: MotionField | None = None,
        gray: np.ndarray | None = None,
    ) -> tuple[list[Detection], dict]:
        """Label ``detections`` (boxes in ``frame_bgr`` pixels) and summarise the scene.

        With a ``motion`` field (its ``scale`` to ``frame_bgr`` pixels) and the second cue on, the
        learned objects of a moving class that move against their surroundings are added
        (:class:`~.motion_cue.LearnedTracks`; their ids are in :attr:`cue_track_ids`, and
        :meth:`mask_boxes` says which of them the mask should show). ``gray`` is ``frame_bgr`` in gray
        where the caller has it already (the cue converts the frame otherwise).

        Returns
        -------
        detections : list of Detection
            Copies with ``label``, ``label_scores`` and ``why`` filled.
        scene : dict
            JSON-able ``setting``, ``setting_confidence`` and ``parts`` (area shares).
        """
        t0 = time.perf_counter()
        if motion is not None:
            self._work_scale = float(max(motion.scale))
        scene = self._scene(frame_bgr)
        t1 = time.perf_counter()
        frame_number = self._frames
        self._frames += 1
        size = (frame_bgr.shape[1], frame_bgr.shape[0])
        cue = self.learned_tracks if motion is not None else None
        whole_frame_run = cue is not None and frame_number % self.settings.cue_every_n_frames == 0
        if whole_frame_run:
            # One whole-frame run feeds the cue and gives every track its evidence.
            found = self.object_model.detect(frame_bgr)
            self.object_evidence.update(frame_number, detections, found, size)
            self.object_setting.observe(found)
            cue.observe(found)
        added: list[Detection] = []
        self.cue_track_ids = set()
        self.shrunk_from = {}
        self.joined_from = {}
        self.left_out_at_border = []
        self._frame_evidence = {}
        sole_objects: dict[int, list[LearnedTrack]] = {}
        t2 = time.perf_counter()
        if cue is not None:
            detections, added, sole_objects = self._cue_detections(
                cue, detections, motion, camera, frame_bgr, gray
            )
        cue_ms = (time.perf_counter() - t2) * 1000
        if self.object_model and not whole_frame_run:
            # The cue's objects compete for the crop looks too: a small object squashed with the whole
            # frame into the detector's input fills a few cells of its grid, and its class is often
            # wrong there (a boat seen from above: person 0.56 on the frame, boat 0.82 on its crop).
            self._look_at_tracks(frame_number, frame_bgr, size, detections + added)
        # The class is decided on the motion box (the case base's shape rules are made for it: a
        # flamingo grown to its legs is tall and narrow), the box reported is the grown one.
        grown: dict[int, tuple[float, float, float, float]] = {}
        if self.object_model is not None and self.settings.object_extent:
            for i, det in enumerate(detections):
                box = self.object_evidence.extended_box(det, size)
                if box is not None and box != det.box:
                    grown[i] = box
        self.grown_track_ids = {detections[i].track_id for i in grown}
        self.last_timings_ms = {
            "scene": (t1 - t0) * 1000,
            "learned": (time.perf_counter() - t1) * 1000 - cue_ms,
            "cue": cue_ms,
        }
        context_map = scene.work_map if scene.work_map is not None else scene.map
        out = []
        for i, det in enumerate(detections):
            evidence = self._evidence(frame_number, det) if self.object_model is not None else None
            track_aspect = self.aspects.update(det.track_id, det.height / max(det.width, 1e-6))
            features = detection_features(
                det, size, camera, detections, context_map, scene.setting, evidence, track_aspect
            )
            decision = evaluate_cases(self.case_base, features)
            scores = self.smoother.update(det.track_id, decision.scores)
            label = max(scores, key=scores.get) if scores else decision.label
            why = decision.why if label == decision.label else f"{label}: track history ({decision.why})"
            box = det.box
            if i in grown:
                box = grown[i]
                why += GROWN_WHY
            if i in sole_objects:
                sole, *group = sole_objects[i]
                label, scores = sole.label, {sole.label: sole.score}
                why = (
                    f"{sole.label}: motion, box and class from the learned detector ({sole.label}, score "
                    f"{sole.score:.2f}), the one object it sees in the motion box; the rest of that box "
                    "moves with it (its shadow, wake or spray)"
                    if not group
                    else _group_why(sole, len(group) + 1)
                )
            out.append(
                dataclasses.replace(
                    det,
                    box=box,
                    label=label,
                    label_scores={k: round(v, 4) for k, v in scores.items()},
                    why=why,
                )
            )
        added = [self._crop_label(frame_number, det) for det in added]
        if self.settings.absorb_parts and added:
            out, added = self._absorb_parts(out, added)
        out, added = self._without_duplicates(out, added)
        reported = out + added
        if self.settings.join_pieces and self.object_model is not None:
            reported = self._join_pieces(frame_number, reported)
        reported = _inside_frame(reported, size)
        if self.settings.unseen_at_border and self.object_model is not None and motion is not None:
            # The default profile's boxes only (those with a motion field): the thesis's are its own.
            reported = self._without_unseen_at_border(frame_number, reported, size)
        return reported, scene.summary()

    def _absorb_parts(
        self, detections: list[Detection], added: list[Detection]
    ) -> tuple[list[Detection], list[Detection]]:
        """One detection per cue-found object that holds motion boxes (:func:`~.motion_cue.parts_of_added_objects`).

        The object is reported as the cue found it (box grown to hold its part, class and ``why``
        from the cue) under the track of the largest motion box inside it, which keeps its motion
        mask; its mask is drawn as a cue-found object's (:meth:`draw_learned_objects`). The motion
        boxes inside it are left out.
        """
        parts = parts_of_added_objects([d.box for d in detections], [d.box for d in added], ENGINE_CUE.inside)
        parts = {j: ks for j, ks in parts.items() if detections[ks[0]].track_id is not None}
        if not parts:
            return detections, added
        detections = list(detections)
        dropped: set[int] = set()
        for j, (host, *rest) in parts.items():
            part, obj = detections[host], added[j]
            detections[host] = dataclasses.replace(
                obj,
                box=enclosing_box([part.box, obj.box]),
                track_id=part.track_id,
                points=part.points,
                motion=part.motion,
                why=f"{obj.why}; holds the motion box of its part (track {part.track_id})",
            )
            self.cue_track_ids.discard(obj.track_id)
            self.cue_track_ids.add(part.track_id)
            self.grown_track_ids.discard(part.track_id)
            dropped.update(rest)
        kept = [d for k, d in enumerate(detections) if k not in dropped]
        return kept, [d for j, d in enumerate(added) if j not in parts]

    def _join_pieces(self, frame_number: int, detections: list[Detection]) -> list[Detection]:
        """The reported ``detections`` with the motion boxes the learned detector sees nothing in
        joined to a seen object beside them that they move with, a motion box's or one the cue found
        (:func:`~.motion_cue.pieces_beside_objects`)."""
        if len(detections) < 2:
            return detections
        seen = [self._seen_by_detector(frame_number, det) is True for det in detections]
        # A cue-found object's motion (its box's core against its ring) is (0, 0) where not measured.
        motions = [None if d.points == 0 and d.motion == (0.0, 0.0) else d.motion for d in detections]
        pieces = pieces_beside_objects([d.box for d in detections], motions, seen)
        if not pieces:
            return detections
        out = list(detections)
        dropped: set[int] = set()
        for i, ks in pieces.items():
            ids = ", ".join(str(detections[k].track_id) for k in ks)
            if detections[i].track_id is not None:
                self.joined_from[detections[i].track_id] = detections[i].box
            out[i] = dataclasses.replace(
                detections[i],
                box=enclosing_box([detections[i].box] + [detections[k].box for k in ks]),
                why=f"{detections[i].why}; holds the motion box beside it that moves with it (track {ids})",
            )
            dropped.update(ks)
        return [d for k, d in enumerate(out) if k not in dropped]

    def _evidence(self, frame_number: int, det: Detection) -> dict[str, float] | None:
        """The detection's learned evidence this frame (:meth:`~.learned.TrackObjectEvidence.evidence`),
        looked up once per track and box."""
        key = (det.track_id, tuple(det.box))
        if key not in self._frame_evidence:
            self._frame_evidence[key] = self.object_evidence.evidence(frame_number, det)
        return self._frame_evidence[key]

    def _seen_by_detector(self, frame_number: int, det: Detection) -> bool | None:
        """Whether the learned detector sees an object in ``det``: a cue-found one, or its learned
        evidence (the track's looks, else the last run's boxes) at least :data:`SEEN_SCORE` for
        some class; None where the detector has not run yet."""
        if det.track_id in self.cue_track_ids:
            return True
        evidence = self._evidence(frame_number, det)
        if evidence is None:
            return None
        return max(evidence.values(), default=0.0) >= SEEN_SCORE

    def _without_unseen_at_border(
        self, frame_number: int, detections: list[Detection], size: tuple[int, int]
    ) -> list[Detection]:
        """``detections`` without the boxes at the frame's border the learned detector has looked at
        and sees nothing in (``unseen_at_border``); their boxes go to :attr:`left_out_at_border`."""
        kept = []
        for det in detections:
            if touches_border(det.box, *size) and self._seen_by_detector(frame_number, det) is False:
                self.left_out_at_border.append(det.box)
            else:
                kept.append(det)
        return kept

    def _without_duplicates(
        self, detections: list[Detection], added: list[Detection]
    ) -> tuple[list[Detection], list[Detection]]:
        """One detection per object where a cue-found object agrees with a motion box as reported.

        The cue adds no box that agrees (IoU >= ``agree_iou``) with a motion box
        (:func:`~.motion_cue.learned_motion_cue`), but it compares them before the motion boxes are
        grown to a learned box of their object (``object_extent``), which may be an older or looser
        one than the cue's track has now (DAVIS rhino: two boxes on the rhino at IoU 0.7). The motion
        detection is kept (its track, motion and class) with the cue's box and mask; the cue's is left
        out.
        """
        detections = list(detections)
        kept = []
        for det in added:
            agree = [
                (iou, k)
                for k, d in enumerate(detections)
                if (iou := iou_and_inside(det.box, d.box)[0]) >= ENGINE_CUE.agree_iou
            ]
            if not agree:
                kept.append(det)
                continue
            k = max(agree)[1]
            motion = detections[k]
            why = motion.why.replace(GROWN_WHY, "")
            detections[k] = dataclasses.replace(
                motion, box=det.box, why=f"{why}; box from the learned detector's track of the object"
            )
            # Its mask is drawn as the cue's object's was (the motion mask's pixels and its colour's).
            self.cue_track_ids.discard(det.track_id)
            self.cue_track_ids.add(motion.track_id)
            self.grown_track_ids.discard(motion.track_id)
        return detections, kept

    def _cue_detections(
        self,
        cue: LearnedTracks,
        detections: list[Detection],
        motion: MotionField,
        camera: CameraMotion | None,
        frame_bgr: np.ndarray,
        gray: np.ndarray | None,
    ) -> tuple[list[Detection], list[Detection], dict[int, list[LearnedTrack]]]:
        """Advance the cue's tracks; the detections (tightened where ``cue_tighten``, shrunk to a sole
        learned object, or a group's first, where ``cue_sole_objects``), those it adds (with a group's
        other members), and the sole objects by index."""
        if gray is None:
            gray = cv2.cvtColor(frame_bgr, cv2.COLOR_BGR2GRAY) if frame_bgr.ndim == 3 else frame_bgr
        transform = camera.transform if camera is not None and camera.reliable else None
        boxes = [d.box for d in detections]
        cue.advance(motion, boxes, gray=gray, transform=transform)
        added: list[Detection] = []
        sole_objects = cue.sole_objects(boxes) if self.settings.cue_sole_objects else {}
        if sole_objects:
            detections = list(detections)
            for k, (first, *rest) in sole_objects.items():
                motion_box = detections[k].box
                if detections[k].track_id is not None:
                    self.shrunk_from[detections[k].track_id] = (
                        motion_box,
                        enclosing_box([first.box] + [t.box for t in rest]),
                    )
                detections[k] = dataclasses.replace(detections[k], box=first.box)
                added.extend(self._group_member(t, detections[k], len(rest) + 1) for t in rest)
        ids = [d.track_id for d in detections]
        for found in cue.cue(boxes, tighten=self.settings.cue_tighten, motion_ids=ids):
            if found.motion_index is not None:
                if self.settings.cue_tighten:
                    detections = list(detections)
                    detections[found.motion_index] = dataclasses.replace(
                        detections[found.motion_index], box=found.box
                    )
                continue
            self.cue_track_ids.add(found.track_id)
            added.append(
                _learned_detection(
                    found.box, found.label, found.score, found.track_id, found.why, found.motion
                )
            )
        return detections, added, sole_objects

    @staticmethod
    def _group_member(track: LearnedTrack, group: Detection, size: int) -> Detection:
        """A learned object of a group that one motion box (``group``) held, other than the first
        (:meth:`_cue_detections`): it moves with the group."""
        why = _group_why(track, size) + (
            f" (motion track {group.track_id})" if group.track_id is not None else ""
        )
        return _learned_detection(track.box, track.label, track.score, track.track_id, why, group.motion)

    def _look_at_tracks(
        self, frame_number: int, frame_bgr: np.ndarray, size: tuple[int, int], detections: list[Detection]
    ) -> None:
        """Run the object model for the tracks :class:`~.learned.TrackObjectEvidence` says are due, if
        any: on the whole frame, on the first one's crop, or on a mosaic of its crop and those of up to
        three more (``object_tiles``). ``size`` is the frame's ``(width, height)``."""
        due = self.object_evidence.due(frame_number, detections, size)
        if not due:
            return
        target = due[0]
        view = self.settings.object_view
        if view == "auto":  # the crop where its square window fits in the frame, else the whole frame
            view = "crop" if crop_fits(size, target.box) else "frame"
        elif view == "alternate":  # a track's 1st, 3rd, ... look is its crop, the others the whole frame
            view = "frame" if self.object_evidence.runs(target) % 2 else "crop"
        if view == "frame":
            self.object_evidence.update(frame_number, detections, self.object_model.detect(frame_bgr), size)
            return
        tiles = self.settings.object_tiles if self.settings.object_view != "alternate" else 1
        tracks = [target] + [d for d in due[1:] if crop_fits(size, d.box)][: tiles - 1]
        if len(tracks) == 1:
            x1, y1, x2, y2 = object_crop(size, target.box)
            found = shift_boxes(self.object_model.detect(frame_bgr[y1:y2, x1:x2]), x1, y1)
        else:
            found = detect_in_mosaic(self.object_model, frame_bgr, [object_crop(size, d.box) for d in tracks])
        self.object_evidence.update(frame_number, tracks, found)
        if self.learned_tracks is not None and self.settings.cue_crop_sightings:
            self.learned_tracks.sighted(found)

    def _crop_label(self, frame_number: int, det: Detection) -> Detection:
        """A cue-found detection labelled by its own crop's evidence where a crop look has seen it.

        The cue found the object on the whole frame, whose class is the less reliable one for a small
        object; the crop's moving class, where it has one, replaces it (the ``why`` says so).
        """
        evidence = self.object_evidence.own_evidence(frame_number, det)
        if not evidence:
            return det
        label = max(MOVING_LABELS, key=lambda k: evidence.get(k, 0.0))
        if evidence.get(label, 0.0) <= 0.0 or label == det.label:
            return det
        return dataclasses.replace(
            det,
            label=label,
            label_scores={label: round(evidence[label], 4)},
            why=f"{label}: {det.why.split(': ', 1)[1]}; class from its crop ({det.label} on the whole frame)",
        )


class StillSceneRecogniser:
    """Scene parts and setting of still images, one at a time (``motionscope scene``; thesis 3.8-3.9.1).

    Unlike :class:`Recogniser` (video: a working-size map refreshed every few frames), every image is
    analysed afresh and its map is at the image's size.

    Parameters
    ----------
    rules : SceneRules, optional
        Colour-rule limits (their ``work_width`` sets the working size).
    parser : object, optional
        A scene model (:func:`~.learned.load_scene_parser`) used instead of the colour rules.
    """

    def __init__(self, rules: SceneRules | None = None, parser=None) -> None:
        self.rules = rules or SceneRules()
        self.parser = parser

    def analyse(self, bgr: np.ndarray) -> Scene:
        """The :class:`~motionscope.results.Scene` of one BGR uint8 image, with its class map."""
        if self.parser is not None:
            scene_map, setting, confidence = self.parser.parse(bgr)
            parts = part_shares(scene_map)
        else:
            result = recognise_scene(bgr, rules=self.rules)
            scene_map, setting, confidence, parts = (
                result.map,
                result.setting,
                result.setting_confidence,
                result.parts,
            )
        return Scene(setting=setting, setting_confidence=float(confidence), parts=dict(parts), map=scene_map)


#: Learned support (:func:`~.learned.box_evidence`) at which a box holds an object the detector sees
#: (its threshold for a box of its own is 0.3): see :meth:`Recogniser._seen_by_detector`.
SEEN_SCORE = 0.3

#: What a detection's ``why`` says when its box was grown to the learned detector's (``object_extent``).
GROWN_WHY = "; box grown to the learned detector's box of the object"


def _inside_frame(detections: list[Detection], size: tuple[int, int]) -> list[Detection]:
    """The detections with their boxes cut to the frame (``size``, width and height), those wholly
    outside it left out: a learned track's box is moved by its flow between detector runs and may
    leave the frame with its object."""
    out = []
    for det in detections:
        box = clip_box(det.box, *size)
        if box[2] > box[0] and box[3] > box[1]:
            out.append(det if box == det.box else dataclasses.replace(det, box=box))
    return out


def _learned_detection(
    box: Box, label: str, score: float, track_id: int, why: str, motion: tuple[float, float] = (0.0, 0.0)
) -> Detection:
    """A detection the learned detector's box, class and score stand for (the second cue's), with its
    own motion as the cue measured it (``(0, 0)`` where it has none)."""
    return Detection(
        box=box,
        score=score,
        label=label,
        label_scores={label: round(score, 4)},
        motion=motion,
        track_id=track_id,
        why=why,
    )


def _group_why(track: LearnedTrack, size: int) -> str:
    """``why`` of one of ``size`` learned objects of a kind that one motion box held (a group moving as one)."""
    return (
        f"{track.label}: motion from the motion box of {size} {track.label} objects moving together, box and "
        f"class from the learned detector (score {track.score:.2f}), which tells them apart"
    )


def validate_settings(settings: RecogniserSettings) -> None:
    """Reject recogniser settings it cannot run with, as one-line :class:`OptionError`s (a models
    folder that is not there, e.g. ``--set models_dir=...``, as an :class:`InputError`)."""
    check_models_folder(settings.models_dir)
    if settings.cue_mask not in CUE_MASKS:
        raise OptionError(f"--set cue_mask: choose one of {', '.join(CUE_MASKS)}")
    if settings.object_view not in OBJECT_VIEWS:
        raise OptionError(f"--set object_view: choose one of {', '.join(OBJECT_VIEWS)}")
    if settings.object_runtime not in RUNTIMES:
        raise OptionError(f"--set object_runtime: choose one of {', '.join(RUNTIMES)}")
    for key in (
        "scene_every_n_frames",
        "object_every_n_frames",
        "object_min_gap",
        "scene_model_every_n_frames",
        "setting_memory",
        "cue_every_n_frames",
    ):
        if getattr(settings, key) < 1:
            raise OptionError(f"--set {key}: must be >= 1, got {getattr(settings, key)}")
    if settings.object_tiles not in (1, 4):
        raise OptionError(f"--set object_tiles: 1 or 4, got {settings.object_tiles}")
    if settings.learned_mask_snap < 0:
        raise OptionError(f"--set learned_mask_snap: must be >= 0, got {settings.learned_mask_snap}")
    if settings.object_setting_weight < 0:
        raise OptionError(f"--set object_setting_weight: must be >= 0, got {settings.object_setting_weight}")
    if settings.cue_fine_px < 0:
        raise OptionError(f"--set cue_fine_px: must be >= 0, got {settings.cue_fine_px}")
    if settings.cue_window < ENGINE_CUE.min_samples:
        raise OptionError(
            f"--set cue_window: at least the cue's {ENGINE_CUE.min_samples} samples, got {settings.cue_window}"
        )
    if not 0 <= settings.cue_appearance_level <= 1:
        raise OptionError(
            f"--set cue_appearance_level: a correlation in [0, 1] (0 = off), got {settings.cue_appearance_level}"
        )
    if settings.threads < 0:
        raise OptionError(f"--set threads: must be >= 0, got {settings.threads}")
    if settings.threads > max_threads():
        raise OptionError(
            f"--set threads: must be at most {max_threads()} ({THREADS_PER_CORE} per core), got {settings.threads}"
        )
    if settings.scene_width < 16:
        raise OptionError(f"--set scene_width: must be >= 16, got {settings.scene_width}")
    if settings.scene_model_alone and settings.models_dir is None:
        # (it was accepted and did nothing: there is no scene model without a models folder)
        raise OptionError("--set scene_model_alone measures the ADE20K model alone: it needs --models DIR")
