"""The engine: frames from a source -> the profile's detector -> the recogniser -> one result per frame.

The engine owns everything around the methods: frame conversion and scaling (results are always in
source pixels), pairing each frame with the ``pair_gap``-th frame before it among those the source
yields (with a ``step``, ``pair_gap`` x ``step`` source frames back), timing and threads. It yields
:class:`~motionscope.results.FrameResult` objects (:meth:`Engine.run`); files are written by sinks
(:mod:`motionscope.outputs.sinks`) attached with :meth:`Engine.run_into`. The command line
(``detect``, ``batch``, ``scene``), :func:`motionscope.detect` and the benchmarks all go through it.

Detectors and recognition steps never read files or parse options.

Examples
--------
>>> from motionscope.engine import Engine, EngineSettings        # doctest: +SKIP
>>> from motionscope.outputs.sinks import JsonlSink, MaskSink      # doctest: +SKIP
>>> engine = Engine(EngineSettings(profile="default", max_side=640))   # doctest: +SKIP
>>> for result in engine.run(open_source("clip.mp4")):           # doctest: +SKIP
...     print(result.frame_index, len(result.detections), result.mask.shape)
>>> engine.run_into(open_source("clip.mp4"), [MaskSink("out/masks"), JsonlSink("out/d.jsonl")])  # doctest: +SKIP
"""

from __future__ import annotations

import numbers
import os
import time
from collections import deque
from collections.abc import Iterator, Sequence
from dataclasses import asdict, dataclass, field, fields, replace
from functools import partial
from typing import Any, Protocol

import cv2
import numpy as np

from .contrast import ExposureLift
from .detector import DetectorOutput, FrameInput
from .errors import InputError, InterruptGuard, MotionscopeError, OptionError, warn
from .letterbox import ActivePicture
from .outputs.sinks import RunEnd, RunInfo, Sink
from .profiles import DEFAULT_EXPOSURE_FLOOR, DEFAULT_RECOGNISER, build_detector, has_setting
from .results import CameraMotion, Detection, FrameResult, Scene
from .shots import CutDetector
from .sources import FrameSource, SourceFrame
from .sources.base import is_whole_number, range_error
from .threads import THREADS_PER_CORE, max_threads

#: The largest processing size ``--resize`` / ``--max-side`` accept (px a side).
MAX_PROCESSING_SIDE = 16384
#: Frames larger than this on their longer side are processed scaled down unless the user chose a size.
AUTO_MAX_SIDE = 1920

#: ``--recogniser`` choices: the learned evidence on top of the heuristics, or the heuristics alone.
RECOGNISERS = ("learned", "heuristics")


@dataclass
class EngineSettings:
    """How to run a profile over a source.

    Attributes
    ----------
    profile : str
        Profile name (``default``, ``thesis``).
    overrides : dict
        Profile settings to change (``--set key=value``); keys that are
        :class:`~motionscope.recognition.recogniser.RecogniserSettings` fields go to the recogniser.
    pair_gap : int
        Compare each frame with the ``pair_gap``-th frame before it among those processed (with a
        source ``step`` S, ``pair_gap`` x S source frames back).
    resize : (width, height) or None
        Process frames at exactly this size.
    max_side : int or None
        Process frames scaled so their longer side is at most this.
    threads : int or None
        Threads of OpenCV and of the learned models' runtime, at least 1 (1 = single-threaded, for
        benchmarks); None leaves the libraries' defaults.
    recognise : bool
        Run the recognition stage (labels and scene) after detection.
    recogniser : str or None
        ``learned`` (the colour rules and case base with the packaged FastestDet's evidence) or
        ``heuristics`` (the thesis's colour rules and case base alone); None (the default) takes the
        profile's own (:data:`~motionscope.profiles.DEFAULT_RECOGNISER`: ``heuristics`` for ``thesis``,
        ``learned`` otherwise, and ``learned`` when ``models_dir`` is given).
    models_dir : str or None
        Folder with learned models for recognition: its FastestDet replaces the packaged one, its
        ADE20K scene parser is added (not with ``recognise`` off or the ``heuristics`` recogniser).
    figures : bool
        Ask the detector for figure data (thesis panels).
    exposure_floor : float or None
        Brighten underexposed video until its brightest pixels reach this gray level, by one slowly
        varying gain, before the detector and the recogniser see it
        (:class:`~motionscope.contrast.ExposureLift`); 0 = off. None (the default) takes the
        profile's own (:data:`~motionscope.profiles.DEFAULT_EXPOSURE_FLOOR`: 160 for ``default``, off
        for ``thesis``). Outputs drawn on frames show the frames as decoded.
    crop_bars : bool
        Cut black bars (letterbox, pillarbox) found on the first frame off before the profile sees
        the frames, and map its results back onto the whole frame
        (:class:`~motionscope.letterbox.ActivePicture`); not with ``resize``.
    """

    profile: str = "default"
    overrides: dict[str, str] = field(default_factory=dict)
    pair_gap: int = 1
    resize: tuple[int, int] | None = None
    max_side: int | None = None
    threads: int | None = None
    recognise: bool = True
    recogniser: str | None = None
    models_dir: str | None = None
    figures: bool = False
    exposure_floor: float | None = None
    crop_bars: bool = True

    def __post_init__(self) -> None:
        if self.exposure_floor is None:
            self.exposure_floor = DEFAULT_EXPOSURE_FLOOR.get(self.profile, 0.0)
        if self.recogniser is None:  # the profile's own; a --models folder asks for the learned one
            self.recogniser = (
                "learned" if self.models_dir else DEFAULT_RECOGNISER.get(self.profile, "learned")
            )

    def validate(self) -> None:
        for name in ("recognise", "figures", "crop_bars"):
            value = getattr(self, name)
            if not isinstance(value, (bool, np.bool_)):  # a string such as "no" would count as true
                raise OptionError(f"{name} must be True or False, got {value!r}")
            setattr(self, name, bool(value))
        for name in ("pair_gap", "max_side", "threads"):
            value = getattr(self, name)
            if value is None and name != "pair_gap":
                continue
            if not is_whole_number(value):
                raise OptionError(f"--{name.replace('_', '-')} must be a whole number, got {value!r}")
            setattr(self, name, int(value))
        if self.resize is not None:
            if not (
                isinstance(self.resize, (tuple, list, np.ndarray))
                and len(self.resize) == 2
                and all(is_whole_number(v) for v in self.resize)
            ):
                raise OptionError(f"--resize must be (width, height) in whole pixels, got {self.resize!r}")
            self.resize = (int(self.resize[0]), int(self.resize[1]))
        if not isinstance(self.overrides, dict):
            raise OptionError(
                f"overrides must be a dict of setting: value, got {type(self.overrides).__name__}"
            )
        largest = max([*(self.resize or ()), self.max_side or 0])
        if largest > MAX_PROCESSING_SIDE:
            raise OptionError(f"--resize/--max-side: at most {MAX_PROCESSING_SIDE} px a side, got {largest}")
        if self.pair_gap < 1:
            raise OptionError(f"--pair-gap must be >= 1, got {self.pair_gap}")
        if self.resize is not None and (self.resize[0] < 16 or self.resize[1] < 16):
            raise OptionError(f"--resize must be at least 16x16, got {self.resize[0]}x{self.resize[1]}")
        if self.max_side is not None and self.max_side < 16:
            raise OptionError(f"--max-side must be >= 16, got {self.max_side}")
        if self.resize is not None and self.max_side is not None:
            raise OptionError("give --resize or --max-side, not both")
        if self.threads is not None and self.threads < 1:
            # 0 would mean "sequential" to OpenCV and "all cores" to onnxruntime: not one thing.
            raise OptionError(
                f"--threads must be >= 1 (leave it out for the libraries' defaults), got {self.threads}"
            )
        if self.threads is not None and self.threads > max_threads():
            raise OptionError(
                f"--threads must be at most {max_threads()} ({THREADS_PER_CORE} per core of this machine's "
                f"{os.cpu_count() or 1}), got {self.threads}"
            )
        if isinstance(self.exposure_floor, bool) or not isinstance(self.exposure_floor, numbers.Real):
            raise OptionError(f"--exposure-floor must be a gray level in 0..255, got {self.exposure_floor!r}")
        if not 0.0 <= float(self.exposure_floor or 0.0) <= 255.0:
            raise OptionError(f"--exposure-floor must be a gray level in 0..255, got {self.exposure_floor:g}")
        if self.recogniser not in RECOGNISERS:
            raise OptionError(
                f"--recogniser: choose one of {', '.join(RECOGNISERS)}, got {self.recogniser!r}"
            )
        if self.models_dir is not None and not isinstance(self.models_dir, (str, os.PathLike)):
            raise OptionError(f"--models must be a folder's path, got {self.models_dir!r}")
        if self.threads is not None and "threads" in self.overrides:
            raise OptionError(
                "give --threads or --set threads, not both (--set threads won for the learned models, unsaid)"
            )
        if self.models_dir is not None and "models_dir" in self.overrides:
            raise OptionError("give --models or --set models_dir, not both (--set models_dir won, unsaid)")
        if self.recogniser == "heuristics" and "models_dir" in self.overrides:
            raise OptionError(
                "--set models_dir adds learned models: it cannot go with --recogniser heuristics"
            )
        if self.recogniser == "heuristics" and self.models_dir is not None:
            raise OptionError("--models adds learned models: it cannot go with --recogniser heuristics")
        if not self.recognise and self.models_dir is not None:
            raise OptionError("--models gives recognition its models: it cannot go with --no-recognition")
        if self.models_dir is not None:  # (the recognition modules load only when a folder is given)
            from .recognition.learned import check_models_folder

            check_models_folder(self.models_dir)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able settings (for ``summary.json`` and manifests)."""
        d = asdict(self)
        d["resize"] = list(self.resize) if self.resize else None
        return d


class SceneAnalyser(Protocol):
    """Scene recognition of one still image, for the engine's scene-only mode (``motionscope scene``)."""

    def analyse(self, bgr: np.ndarray) -> Scene: ...


@dataclass
class _DistinctResult:
    """What the engine made of the last frame that repeated none before it, for the repeats after it."""

    detections: list[Detection]
    scene_record: dict[str, Any]
    scene_map: Any
    mask: np.ndarray | None
    recognition: Any  # the recogniser's figure of the frame (None when it did not run)


@dataclass
class EngineStep:
    """One step of :meth:`Engine.steps`: the result plus the decoded frame and the detector's raw output.

    Attributes
    ----------
    result : FrameResult
        In source pixels, with the frame's mask (``result.mask``) and scene.
    frame : SourceFrame
        The decoded source frame (sinks draw on it).
    output : DetectorOutput or None
        What the detector returned, in processing pixels of the active picture (the frame less any
        black bars cut off; None in scene-only mode).
    """

    result: FrameResult
    frame: SourceFrame
    output: DetectorOutput | None = None

    @property
    def mask(self) -> np.ndarray | None:
        """The frame's source-size mask (``result.mask``); kept from the pre-0.2 ``ProcessedFrame``."""
        return self.result.mask


def recogniser_keys() -> set[str]:
    """The ``--set`` keys that are recogniser settings (the others go to the profile's detector)."""
    from .recognition.recogniser import RecogniserSettings

    return {f.name for f in fields(RecogniserSettings)}


def recogniser_settings(settings: EngineSettings):
    """The :class:`RecogniserSettings` of ``settings``, with the ``--set`` keys that are its settings."""
    from .profiles._overrides import apply_overrides
    from .recognition.recogniser import RecogniserSettings, validate_settings

    base = RecogniserSettings(
        models_dir=settings.models_dir,
        use_object_model=settings.recogniser == "learned",
        use_scene_model=settings.recogniser == "learned",
        threads=settings.threads or 0,
    )
    keys = recogniser_keys()
    chosen = apply_overrides(base, {k: v for k, v in settings.overrides.items() if k in keys})
    validate_settings(chosen)
    if settings.recogniser == "heuristics":
        learned = [k for k in ("use_object_model", "use_scene_model") if getattr(chosen, k)]
        if learned:  # the run would use a model while its summary says heuristics
            raise OptionError(
                f"--set {', '.join(learned)}: learned models, but --recogniser heuristics has none "
                "(use --recogniser learned)"
            )
    return chosen


def detector_overrides(settings: EngineSettings) -> dict[str, str]:
    """The ``--set`` keys of ``settings`` that belong to the profile's detector.

    A key neither the recogniser nor the profile has is an :class:`OptionError` naming both's keys;
    so is a recogniser key with recognition off (it would be dropped without a word).
    """
    from .profiles import setting_names

    keys = recogniser_keys()
    unused = sorted(k for k in settings.overrides if k in keys) if not settings.recognise else []
    if unused:
        what = "a recognition setting" if len(unused) == 1 else "recognition settings"
        raise OptionError(f"--set {', '.join(unused)}: {what}, but recognition is off (--no-recognition)")
    chosen = {k: v for k, v in settings.overrides.items() if k not in keys}
    profile_keys = setting_names(settings.profile)
    for key in chosen:
        if key not in profile_keys:
            raise OptionError(
                f"unknown setting {key!r}; the {settings.profile} profile has: {', '.join(sorted(profile_keys))}; "
                f"recognition has: {', '.join(sorted(keys))}"
            )
    return chosen


def build_profile_detector(settings: EngineSettings):
    """The profile's detector with its ``--set`` keys; with ``figures`` it draws its own panels where
    it can (an explicit ``--set figures=false`` beside ``--figures`` is an :class:`OptionError`)."""
    overrides = detector_overrides(settings)
    drawn = settings.figures and has_setting(settings.profile, "figures")
    if drawn:
        overrides.setdefault("figures", True)
    detector = build_detector(settings.profile, overrides)
    if drawn and not getattr(getattr(detector, "settings", None), "figures", True):
        raise OptionError(
            f"--figures draws the {settings.profile} profile's panels, but --set figures=false turns them off"
        )
    return detector


def check_settings(settings: EngineSettings) -> None:
    """Raise :class:`OptionError` for a bad profile, ``--set`` value or recogniser option, loading no
    model (:class:`InputError` for a models folder that is not there)."""
    settings.validate()
    build_profile_detector(settings)
    if settings.recognise:
        recogniser_settings(settings)


def make_recogniser(settings: EngineSettings):
    """The recognition stage the settings ask for, or None; prints one line per model it cannot use."""
    if not settings.recognise:
        return None
    from .recognition.recogniser import Recogniser

    recogniser = Recogniser(recogniser_settings(settings))
    for message in recogniser.warnings:
        warn(message)
    return recogniser


def frame_size_error(name: str, size: tuple[int, int], first: tuple[int, int]) -> InputError:
    """The error for frame ``name`` of ``size`` (w, h) in an input whose frames are ``first``."""
    return InputError(
        f"frame {name} is {size[0]}x{size[1]} but earlier frames are {first[0]}x{first[1]}; all frames "
        "of one input must have the same size"
    )


class Engine:
    """Run one profile (or scene recognition alone) over frame sources.

    Parameters
    ----------
    settings : EngineSettings, optional
        Profile and processing settings (validated here, before any file is touched).
    scene_analyser : SceneAnalyser, optional
        Scene-only mode: no detector; each frame (any size, no pairing) gets the analyser's
        :class:`~motionscope.results.Scene` and no detections.

    Attributes
    ----------
    detector : Detector or None
    recogniser : Recogniser or None
    """

    def __init__(
        self, settings: EngineSettings | None = None, *, scene_analyser: SceneAnalyser | None = None
    ):
        if settings is not None and not isinstance(settings, EngineSettings):
            raise OptionError(
                f"Engine takes EngineSettings, got a {type(settings).__name__} "
                "(motionscope.settings_from_options builds them from keyword options)"
            )
        self.settings = settings or EngineSettings()
        self.settings.validate()
        self._run_token: object | None = None  # the source being run (one at a time)
        self.scene_analyser = scene_analyser
        self._forget_last_run()
        if scene_analyser is not None:
            self.detector = None
            self.recogniser = None
            return
        self.detector = build_profile_detector(self.settings)
        self.recogniser = make_recogniser(self.settings)
        self.exposure = ExposureLift(float(self.settings.exposure_floor or 0.0))
        # An explicit --resize is the processing size of the whole frame: no bars cut off then.
        self.picture = ActivePicture(enabled=self.settings.crop_bars and self.settings.resize is None)

    def _forget_last_run(self) -> None:
        """What a run tells of itself, from its start: ``cuts`` (frames where it met a cut,
        :mod:`motionscope.shots`) and ``camera_fits`` (its frames with a camera fit, and how many of
        those were unreliable)."""
        self.cuts: list[int] = []
        self.camera_fits = [0, 0]

    @property
    def min_frames(self) -> int:
        """Frames a run needs: ``pair_gap + 1`` for motion (a frame and its reference), one for scene
        recognition alone."""
        return 1 if self.detector is None else self.settings.pair_gap + 1

    def processing_size(self, width: int, height: int) -> tuple[int, int]:
        """Size frames are scaled to before the detector."""
        if self.settings.resize is not None:
            return self.settings.resize
        limit = self.settings.max_side or (AUTO_MAX_SIDE if max(width, height) > AUTO_MAX_SIDE else None)
        if limit is None or max(width, height) <= limit:
            return width, height
        s = limit / max(width, height)
        return max(16, int(round(width * s))), max(16, int(round(height * s)))

    def run(self, source: FrameSource) -> Iterator[FrameResult]:
        """Yield one :class:`FrameResult` per source frame, lazily."""
        for step in self.steps(source):
            yield step.result

    def steps(self, source: FrameSource) -> Iterator[EngineStep]:
        """Yield one :class:`EngineStep` (result, decoded frame, detector output) per source frame.

        One engine runs one source at a time: once another run of it has started, this one raises a
        :class:`~motionscope.errors.MotionscopeError` at its next frame instead of mixing the two
        sources' state (a run left unfinished, as by ``break``, is simply dropped).
        """
        if not isinstance(source, FrameSource):
            raise InputError(
                f"an Engine runs an opened FrameSource, got a {type(source).__name__} "
                "(motionscope.open_source(path) opens one; motionscope.detect_with(engine, path) does both)"
            )
        token = self._run_token = object()
        threads = cv2.getNumThreads()
        if self.settings.threads is not None:
            cv2.setNumThreads(self.settings.threads)
        try:
            if self.scene_analyser is not None:
                yield from self._scene_steps(source)
            else:
                yield from self._detect_steps(source, token)
        finally:
            if self.settings.threads is not None:  # the process's own setting back
                cv2.setNumThreads(threads)

    def _scene_steps(self, source: FrameSource) -> Iterator[EngineStep]:
        t_decode = time.perf_counter()
        for frame in source:
            decode_ms = (time.perf_counter() - t_decode) * 1000
            h, w = frame.image.shape[:2]
            t0 = time.perf_counter()
            scene = self.scene_analyser.analyse(frame.image)  # type: ignore[union-attr]
            scene_ms = (time.perf_counter() - t0) * 1000
            result = FrameResult(
                frame_index=frame.index,
                frame_name=frame.name,
                width=w,
                height=h,
                scene=scene,
                timings_ms={"decode": decode_ms, "scene": scene_ms, "total": scene_ms},
            )
            yield EngineStep(result=result, frame=frame)
            t_decode = time.perf_counter()

    def _detect_steps(self, source: FrameSource, token: object) -> Iterator[EngineStep]:
        history: deque[FrameInput] = deque(maxlen=self.settings.pair_gap)
        self._forget_last_run()
        shots = CutDetector()
        # Track ids after a restart start past every earlier one's, so an id names one object: the
        # motion tracker's and the cue's (from CUE_FIRST_ID) each past their own.
        offsets, largest = (0, 0), [0, CUE_FIRST_ID - 1]
        last_distinct: _DistinctResult | None = None

        def start_afresh(picture: bool = False) -> None:
            """Detector, recogniser and exposure as at a video's first frame (a cut, a changed picture);
            with ``picture`` the black bars are looked for again too (a new run, a new frame size)."""
            nonlocal last_distinct, offsets
            self.detector.reset()
            self.exposure.reset()
            if picture:
                self.picture.reset()
            if self.recogniser is not None:
                self.recogniser.reset()
            history.clear()
            last_distinct = None
            offsets = (largest[0], largest[1] - CUE_FIRST_ID + 1)

        start_afresh(picture=True)

        first_size: tuple[int, int] | None = None
        proc_size: tuple[int, int] = (0, 0)
        t_decode = time.perf_counter()
        for frame in source:
            decode_ms = (time.perf_counter() - t_decode) * 1000
            if self._run_token is not token:
                raise MotionscopeError(
                    "this engine has started on another source since: one engine runs one source at a "
                    "time (make one Engine per stream that runs at the same time)"
                )
            frame_h, frame_w = frame.image.shape[:2]
            if first_size is not None and (frame_w, frame_h) != first_size and source.kind == "live":
                # a camera reconfigured, or a stream back at another size: a new picture, as at a cut
                source.warn(  # (the stream's warnings go into summary.json)
                    f"frame {frame.name} is {frame_w}x{frame_h}, the stream's frames were "
                    f"{first_size[0]}x{first_size[1]}: the run starts afresh at the new size"
                )
                start_afresh(picture=True)
                first_size = None
            if first_size is not None and (frame_w, frame_h) != first_size:
                raise frame_size_error(frame.name, (frame_w, frame_h), first_size)
            t0 = time.perf_counter()
            # The profile sees the active picture only (black bars cut off); results are mapped back.
            px1, py1, px2, py2 = self.picture.update(frame.image)
            if self.picture.changed:  # bars found only now, or content where they were: start afresh
                start_afresh()
                first_size = None
            picture = frame.image
            if self.picture.cropped:
                picture = frame.image[py1:py2, px1:px2]
                if px1 or px2 < frame_w:
                    picture = np.ascontiguousarray(picture)
            h, w = picture.shape[:2]
            if first_size is None:
                first_size = (frame_w, frame_h)
                proc_size = self.processing_size(w, h)
            if proc_size == (w, h):
                bgr = picture
            else:
                # INTER_AREA averages properly for large reductions but is slow at odd ratios (~3 ms for
                # 854->640); bilinear does not alias to speak of down to half size.
                interp = cv2.INTER_AREA if proc_size[0] <= w / 2 else cv2.INTER_LINEAR
                bgr = cv2.resize(picture, proc_size, interpolation=interp)
            as_decoded = bgr  # its colours tell a cut (before the exposure lift)
            gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
            image = picture  # what the recogniser sees: the decoded picture, lifted where too dark
            self.exposure.update(bgr)
            if self.exposure.applies():
                lifted = self.exposure.apply(bgr)
                image = lifted if bgr is picture else self.exposure.apply(picture)
                bgr, gray = lifted, cv2.cvtColor(lifted, cv2.COLOR_BGR2GRAY)
            current = FrameInput(index=frame.index, bgr=bgr, gray=gray)
            prepare_ms = (time.perf_counter() - t0) * 1000
            reference = history[0] if len(history) == history.maxlen else None
            t1 = time.perf_counter()
            output = self.detector.process(current, reference)
            if shots.check(as_decoded, output.camera is not None and output.camera.reliable, w * h):
                # A cut (motionscope.shots): another scene, which nothing before it is a reference
                # or a track of; this frame is its first, as a video's first frame is.
                start_afresh()
                reference = None
                self.cuts.append(frame.index)
                output = self.detector.process(current, None)
            detect_ms = (time.perf_counter() - t1) * 1000
            history.append(current)
            sx, sy = w / proc_size[0], h / proc_size[1]
            detections = [d.scaled(sx, sy) for d in output.detections]
            camera = _camera_to_source(output.camera, sx, sy)
            if camera is not None and camera.model != "none" and output.repeats is None:
                self.camera_fits[0] += 1
                self.camera_fits[1] += not camera.reliable
            scene_record = output.scene
            scene_map = None
            figures = dict(output.figures)
            recog_ms = 0.0
            # A frame repeating an earlier one gets that frame's result: the recogniser's second cue
            # and its strides count distinct frames, so it does not run on the repeat.
            repeated = last_distinct if output.repeats is not None else None
            if repeated is not None:
                detections = [replace(d, mask=None) for d in repeated.detections]
                scene_record = repeated.scene_record
                scene_map = repeated.scene_map
                if repeated.recognition is not None:
                    figures["recognition"] = repeated.recognition
            elif self.recogniser is not None and reference is not None:
                t2 = time.perf_counter()
                motion_field = output.motion
                if motion_field is not None:  # its scale to source pixels
                    motion_field = replace(
                        motion_field, scale=(motion_field.scale[0] * sx, motion_field.scale[1] * sy)
                    )
                detections, scene_summary = self.recogniser.recognise(
                    image,
                    detections,
                    camera,
                    motion=motion_field,
                    gray=current.gray if proc_size == (w, h) else None,  # the detector's, when unscaled
                )
                scene_record = {**output.scene, **scene_summary}
                last = self.recogniser.last_scene
                # Upsampled to frame size only when a sink or a user reads it.
                scene_map = partial(self.recogniser.full_map, last, (h, w))
                if self.picture.cropped:
                    scene_map = partial(_map_on_frame, scene_map, (px1, py1), (frame_w, frame_h))
                figures["recognition"] = last
                recog_ms = (time.perf_counter() - t2) * 1000
            scene = Scene.from_dict(scene_record)
            if scene_map is not None:
                scene.map = scene_map
            timings = {"decode": decode_ms, "prepare": prepare_ms}
            timings.update(output.timings_ms)
            timings["detect"] = detect_ms
            if self.recogniser is not None:
                # The object model runs every few frames: its own stage time (0 on the frames between),
                # whose mean is its amortised cost; the second cue's work on its tracks is timed apart.
                # Recognition includes both.
                ran = reference is not None and repeated is None
                parts = self.recogniser.last_timings_ms if ran else {}
                timings["learned"] = parts.get("learned", 0.0)
                timings["cue"] = parts.get("cue", 0.0)
                timings["recognition"] = recog_ms
            timings["total"] = prepare_ms + detect_ms + recog_ms
            mask = None
            if repeated is not None:
                mask = repeated.mask
            elif output.mask is not None:
                mask = (
                    output.mask
                    if output.mask.shape[:2] == (h, w)
                    else cv2.resize(output.mask, (w, h), interpolation=cv2.INTER_NEAREST)
                )
                if self.recogniser is not None:
                    # Cue-found objects have no motion mask; grown boxes hold more of their object.
                    t3 = time.perf_counter()
                    mask = self.recogniser.draw_learned_objects(image, detections, mask)
                    cue_mask_ms = (time.perf_counter() - t3) * 1000
                    if "recognition" in timings:
                        timings["recognition"] += cue_mask_ms
                    timings["total"] += cue_mask_ms
            if repeated is None and offsets != (0, 0):
                detections = [
                    d if d.track_id is None else replace(d, track_id=_offset_id(d.track_id, offsets))
                    for d in detections
                ]
            for d in detections:
                if d.track_id is not None:
                    cue = d.track_id >= CUE_FIRST_ID + offsets[1]
                    largest[cue] = max(largest[cue], d.track_id)
            if mask is not None:
                for d in detections:
                    d.mask = _mask_view(mask, d)
            result = FrameResult(
                frame_index=frame.index,
                frame_name=frame.name,
                width=w,
                height=h,
                camera=camera,
                detections=detections,
                scene=scene,
                timings_ms=timings,
                mask=mask,
                figures=figures,
            )
            if repeated is None:
                last_distinct = _DistinctResult(
                    detections, scene_record, scene_map, mask, figures.get("recognition")
                )
            if self.picture.cropped:
                result = _picture_to_frame(result, (px1, py1), (frame_w, frame_h))
            yield EngineStep(result=result, frame=frame, output=output)
            t_decode = time.perf_counter()

    def refuse_too_few(self, frames: int, name: str) -> None:
        """:class:`InputError` for a run of ``frames`` frames, fewer than :attr:`min_frames`."""
        if frames == 0:
            raise InputError(f"no frames in the requested range of {name}")
        if frames < self.min_frames:
            gap = self.settings.pair_gap
            raise InputError(
                f"{name} has only one frame in the requested range; motion needs at least two"
                if gap == 1
                else f"{name} has only {frames} frame(s) in the requested range; motion "
                f"with --pair-gap {gap} needs at least {gap + 1}"
            )

    def check_frame_count(self, source: FrameSource, name: str) -> None:
        """Refuse, before anything is written, a source too short for a run (:meth:`run_into` refuses
        it afterwards). Only where its count says so (an image list's; a video header's, which may be
        an estimate, checked by counting the frames) and nothing where it does not know."""
        if source.end is not None:  # the range alone can tell (a stream's too, whose length is unknown)
            self.refuse_too_few(source.count_in_range(source.end), name)
        expected = source.expected_count()
        if expected is None or expected >= self.min_frames:
            return
        # just enough frames to tell: the range's first min_frames
        total = source.count_frames(source.start + source.step * (self.min_frames - 1) + 1)
        if total is None or source.count_in_range(total) >= self.min_frames:
            return
        if source.start >= total:
            # worded as the source's own (it names a folder as "folder ...")
            raise range_error(getattr(source, "description", None) or name, source.start, total)
        self.refuse_too_few(source.count_in_range(total), name)

    def run_into(self, source: FrameSource, sinks: Sequence[Sink], info: RunInfo | None = None) -> RunEnd:
        """Run over ``source`` handing every result to each of ``sinks`` in order; close them all.

        Whatever happens (bad frame, write error, Ctrl-C), every sink is closed with a :class:`RunEnd`
        saying how the run ended, so the files hold every frame processed until then; the error is
        re-raised afterwards. A run with fewer than :attr:`min_frames` frames ends in an
        :class:`~motionscope.errors.InputError`.

        Returns
        -------
        RunEnd
            ``status`` ``done`` (other endings raise).
        """
        info = info or RunInfo(input=str(getattr(source, "spec", source.kind)), source=source)
        if self.recogniser is not None:
            info.warnings.extend(self.recogniser.warnings)
        self._forget_last_run()  # (also where a sink fails to open, before the steps start)
        opened: list[Sink] = []
        end = RunEnd()
        with InterruptGuard() as guard:  # installed once: holding it for a frame is a flag
            try:
                for sink in sinks:
                    sink.open(info)
                    opened.append(sink)
                for step in self.steps(source):
                    with guard.hold():  # a frame's files all, or none of them
                        for sink in sinks:
                            sink.write(step.result, step.frame)
                        end.frames += 1
                self.refuse_too_few(end.frames, info.input)
                fitted, unreliable = self.camera_fits
                if fitted >= 5 and unreliable > fitted / 2:
                    # Nothing else would say why a run found little or nothing (a clip at 5 fps).
                    message = (
                        f"the camera fit was unreliable on {unreliable} of {fitted} frames: the motion between "
                        "frames may be too large for it (a low frame rate, --step, a fast pan) or the picture "
                        "too flat; the detections there are not to be trusted either"
                    )
                    warn(message)
                    info.warnings.append(message)
            except KeyboardInterrupt as exc:
                end.status, end.error = "interrupted", exc
            except Exception as exc:  # noqa: BLE001 - recorded as the run's ending, then re-raised
                end.status, end.error = "error", exc
            finally:
                # the files are finished whatever comes now; a second Ctrl-C of a run ending by one is
                # the same request (it had stopped the summary half-written)
                with guard.hold(drop=end.status == "interrupted"):
                    end.cuts = list(self.cuts)
                    source.close()
                    for sink in opened:
                        try:
                            sink.close(end)
                        except MotionscopeError as exc:  # keep closing the others (the summary last)
                            if end.error is None:
                                end.status, end.error = "error", exc

        if end.error is not None:
            raise end.error
        return end


#: The first track id of the recogniser's second cue (its LearnedTracks' ``first_id``): the motion
#: tracker's ids are below it.
CUE_FIRST_ID = 1_000_000


def _offset_id(track_id: int, offsets: tuple[int, int]) -> int:
    """A track id of the shot after a restart, past every id of the shots before: the motion
    tracker's by ``offsets[0]``, the cue's (from :data:`CUE_FIRST_ID`) by ``offsets[1]``."""
    return track_id + (offsets[1] if track_id >= CUE_FIRST_ID else offsets[0])


def _mask_view(mask: np.ndarray, detection: Detection) -> np.ndarray:
    """A detection's read-only view of the frame ``mask`` inside its box (overlapping boxes share
    pixels: writing through one would change the others' and the frame's)."""
    h, w = mask.shape[:2]
    x1, y1, x2, y2 = detection.pixel_box(w, h)
    view = mask[y1:y2, x1:x2]
    view.flags.writeable = False
    return view


def _picture_to_frame(result: FrameResult, offset: tuple[int, int], size: tuple[int, int]) -> FrameResult:
    """A result on the active picture, at ``offset`` (x, y) in a frame of ``size`` (w, h), on the frame."""
    dx, dy = offset
    w, h = size
    camera = result.camera
    if camera is not None:
        camera = _camera_in(camera, np.array([[1.0, 0.0, dx], [0.0, 1.0, dy], [0.0, 0.0, 1.0]]))
    mask = None
    if result.mask is not None:
        mask = np.zeros((h, w), result.mask.dtype)
        mask[dy : dy + result.height, dx : dx + result.width] = result.mask
    detections = []
    for d in result.detections:
        x1, y1, x2, y2 = d.box
        moved = replace(d, box=(x1 + dx, y1 + dy, x2 + dx, y2 + dy), mask=None)
        if mask is not None:
            moved.mask = _mask_view(mask, moved)
        detections.append(moved)
    return replace(result, width=w, height=h, camera=camera, detections=detections, mask=mask)


def _map_on_frame(picture_map, offset: tuple[int, int], size: tuple[int, int]) -> np.ndarray | None:
    """The scene-part map ``picture_map()`` of the active picture placed in the frame; bars unlabelled."""
    inner = picture_map()
    if inner is None:
        return None
    full = np.zeros((size[1], size[0]), inner.dtype)
    full[offset[1] : offset[1] + inner.shape[0], offset[0] : offset[0] + inner.shape[1]] = inner
    return full


def _camera_to_source(camera: CameraMotion, sx: float, sy: float) -> CameraMotion:
    """Express a processing-size camera motion in source pixels (T_src = S T_proc S^-1)."""
    if sx == 1.0 and sy == 1.0:
        return camera
    scaled = _camera_in(camera, np.diag([sx, sy, 1.0]))
    scaled.shift = camera.shift * (sx + sy) / 2
    return scaled


def _camera_in(camera: CameraMotion, change: np.ndarray) -> CameraMotion:
    """``camera`` in other pixel coordinates ``p' = change p`` (T' = change T change^-1)."""
    t = change @ np.asarray(camera.transform, float) @ np.linalg.inv(change)
    return CameraMotion(**{**asdict(camera), "transform": t.tolist()})
