"""Sinks: everything that writes results somewhere is attached to the engine as a :class:`Sink`.

The engine (:class:`motionscope.engine.Engine`) yields one :class:`~motionscope.results.FrameResult`
per frame; :meth:`~motionscope.engine.Engine.run_into` hands each to every sink, in the order given,
together with the decoded source frame (for sinks that draw on it). A sink is opened once before the
first frame and closed once at the end with a :class:`RunEnd` saying how the run ended (also after an
error or Ctrl-C), so every sink can leave whole files behind.

Writing order matters for a results folder: the frame's own files (masks, scene maps, figures, video)
are written before its record in ``detections.jsonl``, so every record has its files; ``summary.json``
is written last, so its presence with ``"status": "done"`` means the run finished.
"""

from __future__ import annotations

import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

import cv2
import numpy as np

from .. import __version__
from ..results import FrameResult, fill_boxes
from ..sources import FrameSource, SourceFrame
from .progress import Progress
from .writers import DEFAULT_FPS, JsonlWriter, VideoWriter, ensure_dir, write_json_atomic, write_png_atomic


@dataclass
class RunInfo:
    """What sinks learn when a run starts.

    Attributes
    ----------
    input : str
        The input as the user named it (for the summary).
    source : FrameSource
        The opened source (``fps``, ``step``, ``expected_count()``, and at the end ``skipped_frames``,
        ``warnings``).
    settings : dict
        JSON-able settings of the run (for the summary).
    warnings : list of str
        Warnings of the run's own set-up (a model that could not be used), for the summary.
    """

    input: str
    source: FrameSource
    settings: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)


@dataclass
class RunEnd:
    """How a run ended, handed to :meth:`Sink.close`.

    Attributes
    ----------
    status : str
        ``done``, ``error`` or ``interrupted`` (Ctrl-C).
    error : BaseException or None
        The error that ended the run (``KeyboardInterrupt`` when interrupted).
    frames : int
        Frames handed to the sinks.
    cuts : list of int
        Frames where a new shot began (:mod:`motionscope.shots`): the run started afresh there.
    """

    status: str = "done"
    error: BaseException | None = None
    frames: int = 0
    cuts: list[int] = field(default_factory=list)

    @property
    def message(self) -> str | None:
        """The error as one line for users, or None (no error, or an interrupt)."""
        if self.error is None or isinstance(self.error, KeyboardInterrupt):
            return None
        return str(self.error)


@runtime_checkable
class Sink(Protocol):
    """Receives the results of one run: ``open`` once, ``write`` per frame, ``close`` once."""

    def open(self, run: RunInfo) -> None: ...

    def write(self, result: FrameResult, frame: SourceFrame) -> None: ...

    def close(self, end: RunEnd) -> None: ...


class FolderSink:
    """Base of the sinks that write one file per frame into a folder: made on open, nothing to close."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)

    def open(self, run: RunInfo) -> None:
        ensure_dir(self.folder)

    def close(self, end: RunEnd) -> None:
        pass


class JsonlSink:
    """``detections.jsonl``: one :meth:`FrameResult.to_json` line per frame, flushed as it goes."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._writer: JsonlWriter | None = None

    def open(self, run: RunInfo) -> None:
        ensure_dir(self.path.parent)  # as the folder sinks make theirs
        self._writer = JsonlWriter(self.path)

    def write(self, result: FrameResult, frame: SourceFrame) -> None:
        self._writer.write(result)  # type: ignore[union-attr]

    def close(self, end: RunEnd) -> None:
        if self._writer is not None:
            self._writer.close()


def box_mask(result: FrameResult) -> np.ndarray:
    """A frame mask from the boxes alone, for detectors that make no mask."""
    return fill_boxes(np.zeros((result.height, result.width), np.uint8), result.detections)


class MaskSink(FolderSink):
    """``masks/<frame>.png``: the frame's motion mask (255 = moving); the boxes filled when it has none."""

    def write(self, result: FrameResult, frame: SourceFrame) -> None:
        mask = result.mask if result.mask is not None else box_mask(result)
        write_png_atomic(self.folder / f"{result.frame_name}.png", mask)


class SceneMapSink(FolderSink):
    """``scene/<frame>.png``: the scene-part class ids at frame size, for frames that have a scene map."""

    def write(self, result: FrameResult, frame: SourceFrame) -> None:
        smap = result.scene.map
        if smap is None:
            return
        if smap.shape[:2] != (result.height, result.width):
            smap = cv2.resize(smap, (result.width, result.height), interpolation=cv2.INTER_NEAREST)
        write_png_atomic(self.folder / f"{result.frame_name}.png", smap.astype(np.uint8))


class SceneLegendSink(FolderSink):
    """``legend/<frame>.png``: the frame with its scene parts coloured and named (``scene --legend``)."""

    def write(self, result: FrameResult, frame: SourceFrame) -> None:
        from ..recognition.figures import render_scene_legend

        scene = result.scene
        if scene.map is None:
            return
        legend = render_scene_legend(
            frame.image, scene.map, scene.setting or "", scene.setting_confidence or 0.0
        )
        write_png_atomic(self.folder / f"{result.frame_name}.png", legend)


class SceneRecordSink(JsonlSink):
    """``scene.jsonl``: one :meth:`Scene.to_record` line per image (``motionscope scene``)."""

    def write(self, result: FrameResult, frame: SourceFrame) -> None:
        self._writer.write_line(result.scene.to_record(result.frame_name))  # type: ignore[union-attr]


def render_thesis_figure(frame: SourceFrame, result: FrameResult, data: Any) -> np.ndarray:
    """The thesis profile's four panels (flow, kept vectors, clusters, boxes)."""
    from ..thesis.figures import render_thesis_panels

    return render_thesis_panels(frame.image, data)


def render_recognition_figure(frame: SourceFrame, result: FrameResult, data: Any) -> np.ndarray:
    """Colour masks, scene parts and the labelled detections (``data`` is the recogniser's scene)."""
    from ..recognition.figures import render_recognition_panels

    return render_recognition_panels(
        frame.image, data.colour_masks, result.scene.map, data.parts, result.detections
    )


#: Figure renderer: (source frame, its result, the figure data) -> BGR panel image.
FigureRenderer = Callable[[SourceFrame, FrameResult, Any], np.ndarray]

#: Which panels :class:`FigureSink` draws: key of :attr:`FrameResult.figures` -> (file suffix, renderer),
#: in drawing order. A detector that fills ``DetectorOutput.figures[key]`` gets its panels by adding
#: an entry here (or by giving ``FigureSink`` its own table).
FIGURE_RENDERERS: dict[str, tuple[str, FigureRenderer]] = {
    "thesis": ("detection", render_thesis_figure),
    "recognition": ("recognition", render_recognition_figure),
}


class FigureSink(FolderSink):
    """``FIGDIR/<frame>_<suffix>.png``: one figure per kind of figure data the frame carries.

    By default ``<frame>_detection.png`` (the thesis profile's panels) and ``<frame>_recognition.png``
    (see :data:`FIGURE_RENDERERS`).
    """

    def __init__(self, folder: Path, renderers: dict[str, tuple[str, FigureRenderer]] | None = None):
        self.folder = Path(folder)
        self.renderers = FIGURE_RENDERERS if renderers is None else renderers

    def write(self, result: FrameResult, frame: SourceFrame) -> None:
        for key, (suffix, render) in self.renderers.items():
            data = result.figures.get(key)
            if data is not None:
                write_png_atomic(
                    self.folder / f"{result.frame_name}_{suffix}.png", render(frame, result, data)
                )


class VideoSink:
    """``annotated.mp4``: each source frame with its boxes, labels and motion arrows."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self._video: VideoWriter | None = None

    def open(self, run: RunInfo) -> None:
        # Every step-th frame is written: at the source's rate the video would play step times too
        # fast (a folder of images has no rate: the one assumed for it). A live stream's video plays
        # at the rate its frames are processed: what was dropped to keep up is not in it.
        live = run.source.kind == "live"
        self._video = VideoWriter(self.path, (run.source.fps or DEFAULT_FPS) / run.source.step, measure=live)

    def write(self, result: FrameResult, frame: SourceFrame) -> None:
        self._video.write(frame.image, result)  # type: ignore[union-attr]

    def close(self, end: RunEnd) -> None:
        if self._video is not None:
            self._video.close()


class ProgressSink:
    """Progress on stderr (``bar``, ``json`` or ``quiet``), see :class:`~.progress.Progress`."""

    def __init__(self, mode: str = "bar"):
        self.mode = mode
        self._progress: Progress | None = None

    def open(self, run: RunInfo) -> None:
        self._progress = Progress(self.mode, total=run.source.expected_count())

    def write(self, result: FrameResult, frame: SourceFrame) -> None:
        self._progress.update(result.frame_index, len(result.detections), result.timings_ms["total"])  # type: ignore[union-attr]

    def close(self, end: RunEnd) -> None:
        if self._progress is not None:
            self._progress.close(end.status, end.message)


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


def _local_path(spec: str) -> str | None:
    """The absolute path of an input that is a local file, folder or glob pattern, else None (a
    stream, a camera, in-memory frames)."""
    from ..sources import STREAM_SCHEMES, is_pattern

    if spec.lower().startswith(STREAM_SCHEMES) or not (is_pattern(spec) or Path(spec).exists()):
        return None
    return str(Path(spec).absolute())


class SummarySink:
    """``summary.json``: how the run ended, frame counts, source warnings, median timings, machine.

    Written at close, atomically, whatever the ending; :attr:`summary` holds the same dict.
    """

    def __init__(self, path: Path, outputs: dict[str, bool] | None = None):
        self.path = Path(path)
        #: which of the folder's optional files the run writes (``masks``, ``video``, ``scene_maps``):
        #: a rerun removes those only, not a user's files of those names beside them
        self.outputs = outputs
        self.summary: dict[str, Any] | None = None
        self._run: RunInfo | None = None
        self._per_frame = MedianSample()
        self._stages: dict[str, MedianSample] = {}
        self._frames = 0
        self._t_start = 0.0

    def open(self, run: RunInfo) -> None:
        self._run = run
        self._t_start = time.perf_counter()

    def write(self, result: FrameResult, frame: SourceFrame) -> None:
        self._frames += 1
        if self._frames > 1:  # the first frame has no reference: its time is not representative
            self._per_frame.add(result.timings_ms["total"])
            for k, v in result.timings_ms.items():
                self._stages.setdefault(k, MedianSample()).add(v)

    def close(self, end: RunEnd) -> None:
        run = self._run
        if run is None:
            return
        source = run.source
        median = self._per_frame.median()
        self.summary = {
            "version": __version__,
            "status": end.status,
            "error": end.message,
            "input": run.input,
            # The same input from anywhere (export finds the image names by it); None for a stream.
            "input_path": _local_path(run.input),
            "settings": run.settings,
            **({"outputs": dict(self.outputs)} if self.outputs is not None else {}),
            "frames": self._frames,
            "skipped_frames": list(source.skipped_frames),
            "scene_cuts": list(end.cuts),
            "dropped_frames": getattr(source, "dropped_frames", 0),
            "reconnects": getattr(source, "reconnects", 0),
            "warnings": list(run.warnings) + list(source.warnings),
            "median_ms_per_frame": None if median is None else round(median, 3),
            "stages_median_ms": {k: round(v.median(), 3) for k, v in self._stages.items()},
            "fps": None if not median else round(1000.0 / median, 2),
            "wall_s": round(time.perf_counter() - self._t_start, 3),
            "machine": {
                "python": platform.python_version(),
                "opencv": cv2.__version__,
                "platform": platform.platform(),
            },
        }
        write_json_atomic(self.path, self.summary)
