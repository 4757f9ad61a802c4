"""The pipeline: frames from a source -> profile's detector -> recogniser -> results and files.

The pipeline owns everything around the stages: frame conversion and scaling (results are always in
source pixels), pairing frame t with frame t-k (``pair_gap``), timing, threads, and writing outputs.
Detectors and stages never read files or parse options.
"""

from __future__ import annotations

import platform
import sys
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from . import __version__
from .detector import DetectorOutput, FrameInput
from .errors import InputError, MotionscopeError, OptionError
from .outputs.progress import Progress
from .outputs.writers import JsonlWriter, VideoWriter, ensure_dir, write_json_atomic, write_png_atomic
from .profiles import build_detector, has_setting
from .results import CameraMotion, FrameResult
from .sources import FrameSource, SourceFrame, open_source

#: ``--recogniser`` choices: the learned evidence on top of the heuristics, or the heuristics alone.
RECOGNISERS = ("learned", "heuristics")

#: Frames larger than this on their longer side are processed scaled down unless the user chose a size.
AUTO_MAX_SIDE = 1920


@dataclass
class PipelineSettings:
    """How to run a profile over a source.

    Attributes
    ----------
    profile : str
        Profile name (``default``, ``thesis``).
    overrides : dict
        Profile settings to change (``--set key=value``); keys that are
        :class:`~motionscope.recognition.recogniser.RecogniserSettings` fields go to the recogniser.
    pair_gap : int
        Compare frame t with frame t - pair_gap.
    resize : (width, height) or None
        Process frames at exactly this size.
    max_side : int or None
        Process frames scaled so their longer side is at most this.
    threads : int or None
        OpenCV threads (1 = single-threaded, for benchmarks); None leaves OpenCV's default.
    recognise : bool
        Run the recognition stage (labels and scene) after detection.
    recogniser : str
        ``learned`` (the colour rules and case base with the packaged FastestDet's evidence) or
        ``heuristics`` (the thesis's colour rules and case base alone).
    models_dir : str or None
        Folder with learned models for recognition: its FastestDet replaces the packaged one, its
        ADE20K scene parser is added.
    figures : bool
        Ask the detector for figure data (thesis panels).
    """

    profile: str = "default"
    overrides: dict[str, str] = field(default_factory=dict)
    pair_gap: int = 1
    resize: tuple[int, int] | None = None
    max_side: int | None = None
    threads: int | None = None
    recognise: bool = True
    recogniser: str = "learned"
    models_dir: str | None = None
    figures: bool = False

    def validate(self) -> None:
        if self.pair_gap < 1:
            raise OptionError(f"--pair-gap must be >= 1, got {self.pair_gap}")
        if self.resize is not None and (self.resize[0] < 16 or self.resize[1] < 16):
            raise OptionError(f"--resize must be at least 16x16, got {self.resize[0]}x{self.resize[1]}")
        if self.max_side is not None and self.max_side < 16:
            raise OptionError(f"--max-side must be >= 16, got {self.max_side}")
        if self.resize is not None and self.max_side is not None:
            raise OptionError("give --resize or --max-side, not both")
        if self.threads is not None and self.threads < 0:
            raise OptionError(f"--threads must be >= 0, got {self.threads}")
        if self.recogniser not in RECOGNISERS:
            raise OptionError(
                f"--recogniser: choose one of {', '.join(RECOGNISERS)}, got {self.recogniser!r}"
            )
        if self.recogniser == "heuristics" and self.models_dir is not None:
            raise OptionError("--models adds learned models: it cannot go with --recogniser heuristics")


@dataclass
class ProcessedFrame:
    """One step of :meth:`Pipeline.run`: the result (source pixels) plus what writers need."""

    result: FrameResult
    frame: SourceFrame
    output: DetectorOutput
    mask: np.ndarray | None  # source-size uint8 mask, or None


def _recogniser_keys() -> set[str]:
    from .recognition.recogniser import RecogniserSettings

    return {f.name for f in fields(RecogniserSettings)}


def _recogniser_settings(settings: PipelineSettings):
    """The :class:`RecogniserSettings` of ``settings``, with the ``--set`` keys that are its settings."""
    from .profiles._overrides import apply_overrides
    from .recognition.recogniser import RecogniserSettings, validate_settings

    base = RecogniserSettings(
        models_dir=settings.models_dir,
        use_object_model=settings.recogniser == "learned",
        use_scene_model=settings.recogniser == "learned",
        threads=settings.threads or 0,
    )
    keys = _recogniser_keys()
    recogniser_settings = apply_overrides(base, {k: v for k, v in settings.overrides.items() if k in keys})
    validate_settings(recogniser_settings)
    return recogniser_settings


def check_settings(settings: PipelineSettings) -> None:
    """Raise :class:`OptionError` for a bad profile, ``--set`` value or recogniser option, loading no model."""
    settings.validate()
    keys = _recogniser_keys()
    build_detector(settings.profile, {k: v for k, v in settings.overrides.items() if k not in keys})
    if settings.recognise:
        _recogniser_settings(settings)


def _make_recogniser(settings: PipelineSettings):
    """The recogniser of ``settings``; prints one line per model it could not use."""
    if not settings.recognise:
        return None
    from .recognition.recogniser import Recogniser

    recogniser = Recogniser(_recogniser_settings(settings))
    for message in recogniser.warnings:
        print(f"motionscope: warning: {message}", file=sys.stderr)
    return recogniser


class Pipeline:
    """Run one profile over frame sources.

    Examples
    --------
    >>> pipe = Pipeline(PipelineSettings(profile="default"))      # doctest: +SKIP
    >>> for step in pipe.run(open_source("clip.mp4")):             # doctest: +SKIP
    ...     print(step.result.frame_index, len(step.result.detections))
    """

    def __init__(self, settings: PipelineSettings | None = None):
        self.settings = settings or PipelineSettings()
        self.settings.validate()
        recogniser_keys = _recogniser_keys()
        overrides = {k: v for k, v in self.settings.overrides.items() if k not in recogniser_keys}
        if self.settings.figures and has_setting(self.settings.profile, "figures"):
            overrides.setdefault("figures", True)  # the profile can draw its own panels
        self.detector = build_detector(self.settings.profile, overrides)
        self.recogniser = _make_recogniser(self.settings)

    def processing_size(self, width: int, height: int) -> tuple[int, int]:
        """Size frames are scaled to before the detector."""
        if self.settings.resize is not None:
            return self.settings.resize
        limit = self.settings.max_side or (AUTO_MAX_SIDE if max(width, height) > AUTO_MAX_SIDE else None)
        if limit is None or max(width, height) <= limit:
            return width, height
        s = limit / max(width, height)
        return max(16, int(round(width * s))), max(16, int(round(height * s)))

    def run(self, source: FrameSource) -> Iterator[ProcessedFrame]:
        """Yield one :class:`ProcessedFrame` per source frame, lazily."""
        if self.settings.threads is not None:
            cv2.setNumThreads(self.settings.threads)
        self.detector.reset()
        if self.recogniser is not None:
            self.recogniser.reset()
        history: deque[FrameInput] = deque(maxlen=self.settings.pair_gap)
        first_size: tuple[int, int] | None = None
        proc_size: tuple[int, int] = (0, 0)
        t_decode = time.perf_counter()
        for frame in source:
            decode_ms = (time.perf_counter() - t_decode) * 1000
            h, w = frame.image.shape[:2]
            if first_size is None:
                first_size = (w, h)
                proc_size = self.processing_size(w, h)
            elif (w, h) != first_size:
                raise InputError(
                    f"frame {frame.name} is {w}x{h} but earlier frames are {first_size[0]}x{first_size[1]}; "
                    "all frames of one input must have the same size (results up to here are kept)"
                )
            t0 = time.perf_counter()
            if proc_size == (w, h):
                bgr = frame.image
            else:
                # INTER_AREA averages properly for large reductions but is slow at odd ratios (~3 ms for
                # 854->640); bilinear does not alias to speak of down to half size.
                interp = cv2.INTER_AREA if proc_size[0] <= w / 2 else cv2.INTER_LINEAR
                bgr = cv2.resize(frame.image, proc_size, interpolation=interp)
            current = FrameInput(index=frame.index, bgr=bgr, gray=cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
            prepare_ms = (time.perf_counter() - t0) * 1000
            reference = history[0] if len(history) == history.maxlen else None
            t1 = time.perf_counter()
            output = self.detector.process(current, reference)
            detect_ms = (time.perf_counter() - t1) * 1000
            history.append(current)
            sx, sy = w / proc_size[0], h / proc_size[1]
            detections = [d.scaled(sx, sy) for d in output.detections]
            camera = _camera_to_source(output.camera, sx, sy)
            scene = dict(output.scene)
            recog_ms = 0.0
            if self.recogniser is not None and reference is not None:
                t2 = time.perf_counter()
                detections, scene_summary = self.recogniser.recognise(frame.image, detections, camera)
                scene.update(scene_summary)
                recog_ms = (time.perf_counter() - t2) * 1000
            timings = {"decode": decode_ms, "prepare": prepare_ms}
            timings.update(output.timings_ms)
            timings["detect"] = detect_ms
            if self.recogniser is not None:
                # The object model runs every few frames: its own stage time (0 on the frames between),
                # whose mean is its amortised cost; recognition includes it.
                timings["learned"] = (
                    self.recogniser.last_timings_ms.get("learned", 0.0) if reference is not None else 0.0
                )
                timings["recognition"] = recog_ms
            timings["total"] = prepare_ms + detect_ms + recog_ms
            result = FrameResult(
                frame_index=frame.index,
                frame_name=frame.name,
                width=w,
                height=h,
                camera=camera,
                detections=detections,
                scene=scene,
                timings_ms=timings,
            )
            mask = None
            if output.mask is not None:
                mask = (
                    output.mask
                    if output.mask.shape[:2] == (h, w)
                    else cv2.resize(output.mask, (w, h), interpolation=cv2.INTER_NEAREST)
                )
            yield ProcessedFrame(result=result, frame=frame, output=output, mask=mask)
            t_decode = time.perf_counter()


def _camera_to_source(camera: CameraMotion, sx: float, sy: float) -> CameraMotion:
    """Express a processing-size camera motion in source pixels (T_src = S T_proc S^-1)."""
    if sx == 1.0 and sy == 1.0:
        return camera
    s = np.diag([sx, sy, 1.0])
    t = s @ np.asarray(camera.transform, float) @ np.linalg.inv(s)
    scaled = CameraMotion(**{**asdict(camera), "transform": t.tolist()})
    scaled.shift = camera.shift * (sx + sy) / 2
    return scaled


class MedianSample:
    """Median of a stream of numbers in constant memory.

    Exact while fewer than ``capacity`` values were added; beyond that, the median of a uniform
    reservoir sample of them (so a live stream running for days keeps a fixed-size summary).
    """

    def __init__(self, capacity: int = 2048, seed: int = 0):
        self.values = np.empty(capacity, np.float64)
        self.count = 0
        self._rng = np.random.default_rng(seed)

    def add(self, value: float) -> None:
        cap = len(self.values)
        if self.count < cap:
            self.values[self.count] = value
        else:
            j = int(self._rng.integers(0, self.count + 1))
            if j < cap:
                self.values[j] = value
        self.count += 1

    def median(self) -> float | None:
        n = min(self.count, len(self.values))
        return float(np.median(self.values[:n])) if n else None


@dataclass
class OutputOptions:
    """Which files ``detect`` writes besides ``detections.jsonl`` and ``summary.json``."""

    masks: bool = False
    video: bool = False
    figures_dir: Path | None = None
    scene_maps: bool = False
    progress: str = "bar"  # bar | json | quiet


def detect_to_folder(
    source_spec: str,
    out_dir: Path,
    settings: PipelineSettings,
    outputs: OutputOptions,
    start: int = 0,
    end: int | None = None,
    step: int = 1,
) -> dict[str, Any]:
    """Run ``settings`` over ``source_spec`` and write the result files into ``out_dir``.

    Returns the summary dict (also written to ``out_dir/summary.json``). Whatever happens (bad frame,
    Ctrl-C), the files hold every frame processed until then and the summary's ``status`` says how the
    run ended; the error is re-raised afterwards.
    """
    pipeline = Pipeline(settings)  # validates options before any file is touched
    source = open_source(source_spec, start=start, end=end, step=step)
    out_dir = ensure_dir(Path(out_dir))
    mask_dir = ensure_dir(out_dir / "masks") if outputs.masks else None
    scene_dir = ensure_dir(out_dir / "scene") if outputs.scene_maps else None
    fig_dir = ensure_dir(Path(outputs.figures_dir)) if outputs.figures_dir else None
    jsonl = JsonlWriter(out_dir / "detections.jsonl")
    video = VideoWriter(out_dir / "annotated.mp4", source.fps) if outputs.video else None
    progress = Progress(outputs.progress, total=source.expected_count())
    per_frame_ms = MedianSample()
    stage_ms: dict[str, MedianSample] = {}
    frames = 0
    status = "done"
    error: BaseException | None = None
    t_start = time.perf_counter()
    try:
        for step_result in pipeline.run(source):
            result = step_result.result
            jsonl.write(result)
            frames += 1
            if frames > 1:  # the first frame has no reference: its time is not representative
                per_frame_ms.add(result.timings_ms["total"])
                for k, v in result.timings_ms.items():
                    stage_ms.setdefault(k, MedianSample()).add(v)
            if mask_dir is not None:
                mask = step_result.mask if step_result.mask is not None else _box_mask(result)
                write_png_atomic(mask_dir / f"{result.frame_name}.png", mask)
            if (
                scene_dir is not None
                and pipeline.recogniser is not None
                and getattr(pipeline.recogniser, "scene_map", None) is not None
            ):
                smap = pipeline.recogniser.scene_map
                if smap.shape[:2] != (result.height, result.width):
                    smap = cv2.resize(smap, (result.width, result.height), interpolation=cv2.INTER_NEAREST)
                write_png_atomic(scene_dir / f"{result.frame_name}.png", smap.astype(np.uint8))
            if fig_dir is not None:
                _write_figures(fig_dir, step_result, pipeline.recogniser)
            if video is not None:
                video.write(step_result.frame.image, result)
            progress.update(result.frame_index, len(result.detections), result.timings_ms["total"])
        if frames == 1:
            raise InputError(
                f"{source_spec} has only one frame in the requested range; motion needs at least two"
            )
        if frames == 0:
            raise InputError(f"no frames in the requested range of {source_spec}")
    except KeyboardInterrupt as exc:
        status, error = "interrupted", exc
    except MotionscopeError as exc:
        status, error = "error", exc
    finally:
        jsonl.close()
        if video is not None:
            video.close()
        source.close()
        progress.close(status)
        wall = time.perf_counter() - t_start
        median = per_frame_ms.median()
        summary = {
            "version": __version__,
            "status": status,
            "error": None if error is None or isinstance(error, KeyboardInterrupt) else str(error),
            "input": str(source_spec),
            "settings": _settings_dict(settings, start, end, step),
            "frames": frames,
            "skipped_frames": list(source.skipped_frames),
            "dropped_frames": getattr(source, "dropped_frames", 0),
            "warnings": list(source.warnings) + list(getattr(pipeline.recogniser, "warnings", [])),
            "median_ms_per_frame": None if median is None else round(median, 3),
            "stages_median_ms": {k: round(v.median(), 3) for k, v in stage_ms.items()},
            "fps": None if not median else round(1000.0 / median, 2),
            "wall_s": round(wall, 3),
            "machine": {
                "python": platform.python_version(),
                "opencv": cv2.__version__,
                "platform": platform.platform(),
            },
        }
        write_json_atomic(out_dir / "summary.json", summary)
    if error is not None:
        raise error
    return summary


def _box_mask(result: FrameResult) -> np.ndarray:
    mask = np.zeros((result.height, result.width), np.uint8)
    for d in result.detections:
        x1, y1, x2, y2 = (int(round(v)) for v in d.box)
        mask[max(0, y1) : max(0, y2), max(0, x1) : max(0, x2)] = 255
    return mask


def _write_figures(fig_dir: Path, step: ProcessedFrame, recogniser) -> None:
    """The method's figure panels for one frame: detection panels (thesis) and recognition panels."""
    name = step.result.frame_name
    if "thesis" in step.output.figures:
        from .thesis.figures import render_thesis_panels

        panel = render_thesis_panels(step.frame.image, step.output.figures["thesis"])
        write_png_atomic(fig_dir / f"{name}_detection.png", panel)
    scene = getattr(recogniser, "last_scene", None)
    if scene is not None:
        from .recognition.figures import render_recognition_panels

        panel = render_recognition_panels(
            step.frame.image, scene.colour_masks, recogniser.scene_map, scene.parts, step.result.detections
        )
        write_png_atomic(fig_dir / f"{name}_recognition.png", panel)


def _settings_dict(settings: PipelineSettings, start: int, end: int | None, step: int) -> dict[str, Any]:
    d = asdict(settings)
    d["resize"] = list(settings.resize) if settings.resize else None
    d.update({"start": start, "end": end, "step": step})
    return d
