"""Recognition stage: scene, setting and a label for every detection (thesis 3.8-3.9.1, 4.2-4.3).

Puts together colour measurement and scene parts (:mod:`.scene`), the case base (:mod:`.cases`) and,
when a models folder is given, learned evidence (:mod:`.learned`). It is cheap without models: the scene
map is computed at 160 px width and refreshed only every ``scene_every_n_frames`` frames (scenes change
slowly compared with objects), and the case base is a handful of comparisons per detection.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..results import CameraMotion, Detection, Scene
from .cases import (
    CaseBase,
    TrackAspectHistory,
    TrackLabelSmoother,
    detection_features,
    evaluate_cases,
    load_case_base,
)
from .colour import ColourThresholds, load_colour_thresholds
from .learned import box_evidence, load_object_detector, load_scene_parser
from .scene import SceneResult, SceneRules, part_shares, recognise_scene, upsample_map


@dataclass(frozen=True)
class RecogniserSettings:
    """Settings of :class:`Recogniser` (all settable with ``--set``).

    Attributes
    ----------
    models_dir : str or None
        Folder holding ``fastestdet/`` and/or ``deeplabv3-mnv2-ade20k/``; None = colour rules only.
    scene_every_n_frames : int
        Recompute the scene map every this many frames (1 = every frame).
    scene_width : int
        Working width of the colour scene rules.
    use_object_model : bool
        Use FastestDet evidence when ``models_dir`` has it.
    use_scene_model : bool
        Use the ADE20K parser for the scene (needs ``ai-edge-litert``; ~0.2-1 s per frame).
    scene_model_alone : bool
        With the scene model, leave out its combination with the colour rules' texture (for comparison).
    smoothing_window : int
        Frames over which label scores are averaged per track id (1 = off).
    shape_window : int
        Frames over which the box aspect's median is taken per track id (feature ``track_aspect``;
        1 = this frame's aspect).
    """

    models_dir: str | None = None
    scene_every_n_frames: int = 5
    scene_width: int = 160
    use_object_model: bool = True
    use_scene_model: bool = False
    scene_model_alone: bool = False
    smoothing_window: int = 15
    shape_window: int = 25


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
        self.object_model = (
            load_object_detector(s.models_dir) if s.models_dir and s.use_object_model else None
        )
        self.scene_model = (
            load_scene_parser(s.models_dir, s.scene_model_alone)
            if s.models_dir and s.use_scene_model
            else None
        )
        self.smoother = TrackLabelSmoother(s.smoothing_window)
        self.aspects = TrackAspectHistory(s.shape_window)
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
        self.last_scene = None
        self._frame_shape = None
        self._full_map = None
        self._frames = 0

    def _scene(self, frame_bgr: np.ndarray) -> SceneResult:
        stale = (
            self.last_scene is None
            or self._frame_shape != frame_bgr.shape[:2]
            or self._frames % max(self.settings.scene_every_n_frames, 1) == 0
        )
        if stale:
            if self.scene_model is not None:
                part_map, setting, confidence = self.scene_model.parse(frame_bgr, self.thresholds, self.rules)
                self.last_scene = SceneResult(
                    part_map, part_shares(part_map), setting, confidence, work_map=part_map
                )
            else:
                self.last_scene = recognise_scene(
                    frame_bgr, self.thresholds, self.rules, full_size_map=False, all_colours=False
                )
            self._frame_shape = frame_bgr.shape[:2]
            self._full_map = None
        return self.last_scene  # type: ignore[return-value]

    def recognise(
        self, frame_bgr: np.ndarray, detections: list[Detection], camera: CameraMotion | None = None
    ) -> tuple[list[Detection], dict]:
        """Label ``detections`` (boxes in ``frame_bgr`` pixels) and summarise the scene.

        Returns
        -------
        detections : list of Detection
            Copies with ``label``, ``label_scores`` and ``why`` filled.
        scene : dict
            JSON-able ``setting``, ``setting_confidence`` and ``parts`` (area shares).
        """
        scene = self._scene(frame_bgr)
        self._frames += 1
        learned = (
            self.object_model.detect(frame_bgr) if self.object_model is not None and detections else None
        )
        size = (frame_bgr.shape[1], frame_bgr.shape[0])
        context_map = scene.work_map if scene.work_map is not None else scene.map
        out = []
        for det in detections:
            evidence = box_evidence(det.box, learned) if learned is not None else None
            track_aspect = self.aspects.update(det.track_id, det.height / max(det.width, 1e-6))
            features = detection_features(
                det, size, camera, detections, context_map, scene.setting, evidence, track_aspect
            )
            decision = evaluate_cases(self.case_base, features)
            scores = self.smoother.update(det.track_id, decision.scores)
            label = max(scores, key=scores.get) if scores else decision.label
            why = decision.why if label == decision.label else f"{label}: track history ({decision.why})"
            out.append(
                dataclasses.replace(
                    det, label=label, label_scores={k: round(v, 4) for k, v in scores.items()}, why=why
                )
            )
        return out, scene.summary()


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
