"""A ``detect`` results folder: the engine plus the sinks the output options ask for.

:func:`detect_to_folder` is what ``motionscope detect``, ``demo`` and every input of ``batch`` run: an
:class:`~motionscope.engine.Engine` with :mod:`~motionscope.outputs.sinks` attached (mask PNGs, scene
maps, figure panels, annotated video, ``detections.jsonl``, progress, ``summary.json``).

The pre-0.2 names of the engine live on here for one release: :class:`Pipeline` (use
:class:`~motionscope.engine.Engine`; its ``run`` yields :class:`ProcessedFrame` steps, the engine's
:class:`~motionscope.engine.EngineStep`), :class:`PipelineSettings` (the same class as
:class:`~motionscope.engine.EngineSettings`) and :class:`MedianSample`.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import warnings
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .engine import (
    AUTO_MAX_SIDE,
    RECOGNISERS,
    Engine,
    EngineSettings,
    EngineStep,
    check_settings,
    frame_size_error,
)
from .errors import Interrupted, OptionError, OutputError
from .jsonio import read_run_summary
from .outputs.export import EXPORT_FORMATS
from .outputs.sinks import (
    FIGURE_RENDERERS,
    FigureSink,
    JsonlSink,
    MaskSink,
    MedianSample,
    ProgressSink,
    RunInfo,
    SceneMapSink,
    Sink,
    SummarySink,
    VideoSink,
)
from .outputs.writers import ensure_dir, folder_lock, lock_is_held
from .profiles import has_setting
from .sources import FrameSource, open_source

__all__ = [
    "AUTO_MAX_SIDE",
    "MedianSample",
    "OutputOptions",
    "Pipeline",
    "PipelineSettings",
    "ProcessedFrame",
    "RECOGNISERS",
    "check_settings",
    "clear_earlier_run",
    "clear_owned",
    "clear_results",
    "clear_scene_results",
    "refuse_inside_running_batch",
    "run_lock",
    "detect_to_folder",
    "folder_sinks",
]

#: Files of a results folder that motionscope writes (``detect``, ``report``, ``export``).
OWNED_FILES: tuple[str, ...] = ("detections.jsonl", "summary.json", "annotated.mp4", "report.html") + tuple(
    EXPORT_FORMATS.values()
)
#: Folders of a results folder whose ``*.png`` files motionscope writes.
OWNED_FOLDERS: tuple[str, ...] = ("masks", "scene")
#: The lock a batch holds on its output folder (:func:`motionscope.batch.batch_lock`).
BATCH_LOCK = ".batch.lock"
#: The lock a run holds on its results folder while it writes there (removed when it ends).
RUN_LOCK = ".motionscope.lock"

#: Pre-0.2 name of :class:`~motionscope.engine.EngineSettings` (the same class).
PipelineSettings = EngineSettings
#: Pre-0.2 name of :class:`~motionscope.engine.EngineStep` (the same class).
ProcessedFrame = EngineStep


class Pipeline(Engine):
    """Pre-0.2 name of :class:`~motionscope.engine.Engine`, kept for one release.

    ``Pipeline.run`` yields :class:`ProcessedFrame` steps (``.result``, ``.frame``, ``.output``,
    ``.mask``) as before; :meth:`Engine.run` yields the results themselves.
    """

    def __init__(self, settings: EngineSettings | None = None):
        warnings.warn(
            "motionscope.Pipeline is now motionscope.engine.Engine (Engine.run yields FrameResult; "
            "Engine.steps yields what Pipeline.run did); the old name goes in 0.3",
            DeprecationWarning,
            stacklevel=2,
        )
        super().__init__(settings)

    def run(self, source: FrameSource) -> Iterator[EngineStep]:  # type: ignore[override]
        return self.steps(source)


@dataclass
class OutputOptions:
    """Which files ``detect`` writes besides ``detections.jsonl`` and ``summary.json``.

    Attributes
    ----------
    masks : bool
        ``masks/<frame>.png``: each frame's motion mask.
    video : bool
        ``annotated.mp4``: the frames with their boxes and labels.
    figures_dir : Path or None
        Folder for per-frame figures (the thesis's panels, recognition figures); None: none.
    scene_maps : bool
        ``scene/<frame>.png``: each frame's scene-part map.
    progress : str
        ``bar`` (a progress bar on stderr), ``json`` (JSON events) or ``quiet``.
    """

    masks: bool = False
    video: bool = False
    figures_dir: Path | None = None
    scene_maps: bool = False
    progress: str = "bar"  # bar | json | quiet


def folder_sinks(out_dir: Path, outputs: OutputOptions) -> tuple[list[Sink], SummarySink]:
    """The sinks of a results folder, in writing order, and the summary sink among them.

    A frame's own files (masks, scene map, figures, video frame) come before its record in
    ``detections.jsonl``; ``summary.json`` is written last.
    """
    out_dir = Path(out_dir)
    sinks: list[Sink] = []
    if outputs.masks:
        sinks.append(MaskSink(out_dir / "masks"))
    if outputs.scene_maps:
        sinks.append(SceneMapSink(out_dir / "scene"))
    if outputs.figures_dir:
        sinks.append(FigureSink(Path(outputs.figures_dir)))
    if outputs.video:
        sinks.append(VideoSink(out_dir / "annotated.mp4"))
    sinks.append(JsonlSink(out_dir / "detections.jsonl"))
    sinks.append(ProgressSink(outputs.progress))
    written = {"masks": outputs.masks, "video": outputs.video, "scene_maps": outputs.scene_maps}
    summary = SummarySink(out_dir / "summary.json", written)
    sinks.append(summary)
    return sinks, summary


def _owned_files(out_dir: Path, files: tuple[str, ...], folders: tuple[str, ...]) -> list[Path]:
    """An earlier run's files in ``out_dir`` that :func:`clear_earlier_run` removes: ``files`` and the
    ``*.png`` of ``folders``, with their ``.tmp`` leftovers, where they are."""
    out_dir = Path(out_dir)
    named = [out_dir / n for name in files for n in (name, f"{name}.tmp")]
    pngs = [
        png
        for name in folders
        if (out_dir / name).is_dir()
        for png in [*(out_dir / name).glob("*.png"), *(out_dir / name).glob("*.png.tmp")]
    ]
    return [p for p in named + pngs if p.is_file() or p.is_symlink()]


def _remove_owned(paths: list[Path], emptied: list[Path]) -> list[Path]:
    """Remove ``paths`` (from :func:`_owned_files`), then each of the ``emptied`` folders with nothing
    else left in it; returns the paths removed.

    Every folder the files lie in is checked for write access first: a removal that fails part-way
    (a ``masks/`` it cannot empty) had removed the earlier run's ``detections.jsonl`` and
    ``summary.json`` already.
    """
    for parent in dict.fromkeys(p.parent for p in paths):
        if not os.access(parent, os.W_OK | os.X_OK):
            raise OutputError(f"cannot remove the earlier run's files in {parent}: permission denied")
    for path in paths:
        try:
            path.unlink()
        except FileNotFoundError:
            pass
        except OSError as exc:
            raise OutputError(f"cannot remove {path} of an earlier run: {exc.strerror or exc}") from None
    for folder in emptied:
        if folder.is_dir() and not any(folder.iterdir()):
            shutil.rmtree(folder, ignore_errors=True)
    return paths


def _check_same_size(source: FrameSource) -> None:
    """The engine's error for frames of two sizes, where the first frames already show it (a
    camera or stream starts afresh at a new size instead): said before the last results go."""
    frames = source.prefetched()
    if source.kind == "live" or not frames:
        return
    h, w = frames[0].image.shape[:2]
    for frame in frames[1:]:
        if frame.image.shape[:2] != (h, w):
            raise frame_size_error(frame.name, frame.image.shape[1::-1], (w, h))


def _input_files(source: FrameSource) -> list[Path]:
    """The files a source reads (a video's, a folder's or a glob's images); none for a camera or stream."""
    files = getattr(source, "files", None)
    if files is not None:
        return list(files)
    path = getattr(source, "path", None)
    return [Path(path)] if path is not None else []


def clear_earlier_run(
    out_dir: Path,
    markers: tuple[str, ...],
    owned: list[Path],
    emptied: list[Path],
    written: Sequence[Path],
    inputs: Sequence[Path] = (),
    always: Sequence[Path] = (),
) -> list[Path]:
    """Remove the ``owned`` files of an earlier run from ``out_dir``; returns the paths removed.

    Only where ``out_dir`` holds an earlier run (one of the ``markers`` files is there): in any
    other folder files of those names are the user's. There an :class:`OutputError` is raised where
    the run would write over one of them (it is, or lies in, one of the ``written`` paths), and
    nothing is removed. Nor is one of the run's ``inputs`` ever removed or written over: an
    :class:`OutputError` says so before anything is touched.

    Parameters
    ----------
    out_dir : Path
    markers : tuple of str
        Files only such a run writes (``summary.json``, ``detections.jsonl``).
    owned : list of Path
        The earlier run's files (:func:`_owned_files`).
    emptied : list of Path
        Folders removed when nothing else is left in them.
    written : list of Path
        The files and folders this run writes.
    inputs : list of Path
        The files the run reads.
    always : list of Path
        Files removed whether or not ``out_dir`` holds an earlier run (the figures folder's panels).
    """
    out_dir = Path(out_dir)
    earlier = any((out_dir / n).is_file() or (out_dir / f"{n}.tmp").is_file() for n in markers)
    targets = [Path(os.path.abspath(p)) for p in written]

    def written_over(path: Path) -> Path | None:
        """The written file or folder ``path`` is or lies in, if any."""
        path = Path(os.path.abspath(path))
        return next((t for t in targets if path == t or t in path.parents), None)

    def option(target: Path | None) -> str:
        """The option that names where ``target`` is written (the figures folder is apart)."""
        home = Path(os.path.abspath(out_dir))
        return "--out" if target is None or target == home or home in target.parents else "--figures"

    removed = [*(owned if earlier else []), *always]
    for source in inputs:
        real = Path(os.path.realpath(source))
        gone = next((Path(os.path.abspath(p)) for p in removed if real == Path(os.path.realpath(p))), None)
        target = written_over(source) or written_over(real) or gone
        if target is not None:
            raise OutputError(
                f"the input {source} lies among the files a run writes (into {target.parent}): "
                f"choose another {option(target)}"
            )
    if not earlier:
        in_the_way = next((p for p in owned if written_over(p)), None)
        if in_the_way is not None:
            raise OutputError(
                f"{in_the_way} is in the way: {out_dir} holds no earlier motionscope run, so it is "
                f"not removed; move it or choose another {option(written_over(in_the_way))}"
            )
    return _remove_owned(removed, emptied if earlier else [])


def clear_scene_results(out_dir: Path, inputs: Sequence[Path] = (), legend: bool = False) -> list[Path]:
    """:func:`clear_earlier_run` for ``motionscope scene``: ``scene.jsonl``, ``scene/`` and ``legend/``."""
    out_dir = Path(out_dir)
    folders = ("scene", "legend")
    written = [out_dir / "scene.jsonl", out_dir / "scene"] + ([out_dir / "legend"] if legend else [])
    return clear_earlier_run(
        out_dir,
        ("scene.jsonl",),
        _owned_files(out_dir, ("scene.jsonl",), folders),
        [out_dir / name for name in folders],
        written,
        inputs,
    )


def clear_owned(out_dir: Path, files: tuple[str, ...], folders: tuple[str, ...]) -> list[Path]:
    """Remove ``files`` and the ``*.png`` of ``folders`` (with their ``.tmp`` leftovers) from
    ``out_dir``, whether or not a run wrote them; a folder goes too when nothing else is left in it.

    The pre-0.2 helper, kept for one release: :func:`clear_results` (``detect``) and
    :func:`clear_scene_results` (``scene``) remove only an earlier run's files, never the input.
    """
    return _remove_owned(_owned_files(out_dir, files, folders), [Path(out_dir) / name for name in folders])


def clear_results(out_dir: Path, outputs: OutputOptions, inputs: Sequence[Path] = ()) -> list[Path]:
    """Remove an earlier ``detect`` run's files from ``out_dir`` (only the files motionscope writes there).

    A results folder holds one run's files: a new run would otherwise leave, say, the last run's
    ``masks/``, ``annotated.mp4`` or ``report.html`` beside its own ``detections.jsonl``. Files the
    tool does not write are left alone (a folder of masks with other files in it is kept, emptied of
    its PNGs), and so is every file of a folder that holds no earlier run, or that the run reads
    (:func:`clear_earlier_run`). Nothing is removed unless all of it can be (the figures folder's
    panels too). Returns the paths removed.
    """
    out_dir = Path(out_dir)
    # What the earlier run says it wrote (masks/, scene/, annotated.mp4) is its; a file of those
    # names it did not write is the user's (a first run left masks/gt0.png alone, a second removed it).
    wrote = (read_run_summary(out_dir) or {}).get("outputs")
    if isinstance(wrote, dict):
        skip = {"masks": not wrote.get("masks"), "scene": not wrote.get("scene_maps")}
        folders = tuple(name for name in OWNED_FOLDERS if not skip.get(name))
        files = tuple(n for n in OWNED_FILES if n != "annotated.mp4" or wrote.get("video"))
    else:  # a run of an earlier version: all of them, as it was
        folders, files = OWNED_FOLDERS, OWNED_FILES
    paths = _owned_files(out_dir, files, folders)
    figures_dir = outputs.figures_dir
    panels: list[Path] = []
    if figures_dir is not None and Path(figures_dir).is_dir():
        # Panels are replaced whatever --out holds: runs into several results folders may share one
        # FIGDIR, and the panels' names (<frame>_detection.png, _recognition.png) are the tool's.
        names = tuple(
            p.name for s, _ in FIGURE_RENDERERS.values() for p in Path(figures_dir).glob(f"*_{s}.png")
        )
        panels = _owned_files(Path(figures_dir), names, ())
    written = [out_dir / "detections.jsonl", out_dir / "summary.json"]
    written += [out_dir / "masks"] if outputs.masks else []
    written += [out_dir / "scene"] if outputs.scene_maps else []
    written += [out_dir / "annotated.mp4"] if outputs.video else []
    written += [Path(figures_dir)] if figures_dir is not None else []
    emptied = [out_dir / name for name in OWNED_FOLDERS]
    return clear_earlier_run(
        out_dir, ("detections.jsonl", "summary.json"), paths, emptied, written, inputs, always=panels
    )


def run_lock(out_dir: Path, busy: str | None = None):
    """The lock a run holds on its results folder while it writes there (``OUT/.motionscope.lock``,
    removed when it ends): a second run into the folder is refused with ``busy``. Two runs into one
    folder removed each other's files and mixed their masks (``detect``, ``scene``, ``demo`` alike)."""
    busy = busy or f"another run is writing into {out_dir}: wait for it to end, or give another --out"
    return folder_lock(Path(out_dir) / RUN_LOCK, busy, remove=True, required=False)


def refuse_inside_running_batch(out_dir: Path) -> None:
    """:class:`OutputError` where ``out_dir`` is a folder of a batch that is running (resolved: a link
    to it is that folder): the batch's end removed what was written there."""
    parent = Path(out_dir).resolve().parent
    if lock_is_held(parent / BATCH_LOCK):
        raise OutputError(f"a batch is writing into {parent}: wait for it to end, or give another --out")


def refuse_files_in_the_way(out_dir: Path, folders: Sequence[str]) -> None:
    """:class:`OutputError` where a file stands where the run writes one of ``folders``: said before
    an earlier run's files are removed (it failed after)."""
    for name in folders:
        folder = Path(out_dir) / name
        if folder.exists() and not folder.is_dir():
            raise OutputError(f"cannot write {folder}/: a file of that name is in the way")


def check_writable(out_dir: Path, outputs: OutputOptions) -> None:
    """:class:`OutputError` where something is in the way of the files a run writes into ``out_dir``.

    Checked before :func:`clear_results` removes anything, so that such a run stops with the earlier
    run's files intact: a file where the run needs a folder (``masks``, ``scene``, the figures folder)
    or a folder where it writes a file (``annotated.mp4``, ``detections.jsonl``, ``summary.json``).
    (Each of these used to remove the earlier ``detections.jsonl`` and ``summary.json`` first and fail
    after.)
    """
    out_dir = Path(out_dir)
    refuse_files_in_the_way(
        out_dir, [n for n, on in (("masks", outputs.masks), ("scene", outputs.scene_maps)) if on]
    )
    written = ["detections.jsonl", "summary.json"] + (["annotated.mp4"] if outputs.video else [])
    for name in written:
        if (out_dir / name).is_dir():
            raise OutputError(f"cannot write {out_dir / name}: a folder of that name is in the way")
    figures = outputs.figures_dir
    if figures is not None and Path(figures).exists() and not Path(figures).is_dir():
        raise OutputError(f"cannot write figures into {figures}: it is a file")


def check_outputs(settings: EngineSettings, outputs: OutputOptions) -> None:
    """:class:`OptionError` for outputs the settings cannot give (nothing would be written)."""
    if outputs.scene_maps and not settings.recognise:
        raise OptionError("--scene-maps draws the recognised scene parts: it cannot go with --no-recognition")
    if (
        outputs.figures_dir is not None
        and not settings.recognise
        and not has_setting(settings.profile, "figures")
    ):
        # (the recognition panels are this profile's only figures: FIGDIR stayed empty)
        raise OptionError(
            f"--figures draws the {settings.profile} profile's recognition panels: it cannot go with "
            "--no-recognition"
        )


def detect_to_folder(
    source_spec: str,
    out_dir: Path,
    settings: EngineSettings,
    outputs: OutputOptions,
    start: int = 0,
    end: int | None = None,
    step: int = 1,
    partial_images: bool = False,
    in_batch: bool = False,
) -> dict[str, Any]:
    """Run ``settings`` over ``source_spec`` and write the result files into ``out_dir``.

    Returns the summary dict (also written to ``out_dir/summary.json``). Whatever happens (bad frame,
    write error, Ctrl-C), the files hold every frame processed until then (each record after its
    frame's files, whole lines only) and the summary's ``status`` says how the run ended; the error is
    re-raised afterwards (Ctrl-C as :class:`~motionscope.errors.Interrupted`, saying what was kept).

    An earlier run's files in ``out_dir`` are removed first (:func:`clear_results`), once the
    options and the input have been checked, so a mistyped option never costs the last results.

    Parameters
    ----------
    source_spec : str
        Anything :func:`~motionscope.sources.open_source` opens (video, folder, glob, camera, URL).
    out_dir : Path
        The results folder (made when missing).
    settings : EngineSettings
        Profile and options.
    outputs : OutputOptions
        Which files to write besides ``detections.jsonl`` and ``summary.json``.
    start, end, step : int
        Frame slicing.
    partial_images : bool
        Use the decodable part of a cut-short JPEG instead of skipping it.
    in_batch : bool
        Run for a batch, into its folder (the batch's own lock on the folder above is no other
        writer's).

    Returns
    -------
    dict
        The run's summary.

    Raises
    ------
    InputError, OptionError, OutputError
        Bad input, options, or an unwritable folder (before anything is removed where they can be
        told up front).
    Interrupted
        On Ctrl-C or SIGTERM, after the files of every finished frame are written.
    """
    check_outputs(settings, outputs)
    engine = Engine(settings)  # validates options before any file is touched
    source = open_source(source_spec, start=start, end=end, step=step, partial_images=partial_images)
    out_dir = Path(out_dir)
    with contextlib.ExitStack() as held:
        try:
            # The first frames are decoded before the last results go: an input cut short, past its
            # end with --start, of one frame or of broken images fails while they are still there.
            engine.refuse_too_few(source.prefetch(engine.min_frames), str(source_spec))
            _check_same_size(source)
            ensure_dir(out_dir)
            if not in_batch:
                refuse_inside_running_batch(out_dir)
            held.enter_context(run_lock(out_dir))
            check_writable(out_dir, outputs)
            clear_results(out_dir, outputs, _input_files(source))
            sinks, summary = folder_sinks(out_dir, outputs)
        except BaseException:
            source.close()
            raise
        run_settings = settings.to_dict()
        run_settings.update({"start": start, "end": end, "step": step})
        try:
            engine.run_into(
                source, sinks, RunInfo(input=str(source_spec), source=source, settings=run_settings)
            )
        except KeyboardInterrupt as exc:
            frames = (summary.summary or {}).get("frames", 0)
            raise Interrupted(str(out_dir) if summary.summary is not None else None, frames) from exc
    return summary.summary  # type: ignore[return-value]
