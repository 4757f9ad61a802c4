"""The Python API: run a profile over a source and get :class:`FrameResult` objects back, lazily.

Examples
--------
>>> import motionscope as ms
>>> for result in ms.detect("clip.mp4", profile="default", max_side=640):   # doctest: +SKIP
...     print(result.frame_index, [d.label for d in result.detections])
>>> results = ms.read_results("out/")                                      # doctest: +SKIP
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .engine import Engine, EngineSettings
from .errors import InputError, MotionscopeError, OptionError
from .results import FrameResult, read_jsonl
from .sources import FrameSource, SourceFrame, open_source, to_bgr8
from .sources.base import float_range_scale, range_error

#: Keyword options of :func:`detect` that set :class:`~motionscope.engine.EngineSettings` fields.
SETTING_OPTIONS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(EngineSettings) if f.name != "profile"
)

Source = str | int | Path | FrameSource | Iterable[np.ndarray]


class ArraySource(FrameSource):
    """Frames from in-memory images (any iterable of arrays), named by their zero-padded index.

    Parameters
    ----------
    images : iterable of ndarray
        Images in any layout :func:`~motionscope.sources.to_bgr8` accepts (gray, BGR, BGRA, 16-bit,
        float); read lazily, so a generator works.
    start, end, step : int
        Frame slicing, as for :func:`~motionscope.sources.open_source`.
    """

    kind = "arrays"

    def __init__(self, images: Iterable[np.ndarray], start: int = 0, end: int | None = None, step: int = 1):
        super().__init__(start=start, end=end, step=step)
        self._images = images
        total = self.total_frames()
        if total == 0:
            raise InputError("no frames: the sequence of images is empty")
        if total is not None and start >= total:  # as for a folder or a video
            raise range_error("the images", start, total)

    def total_frames(self) -> int | None:
        return len(self._images) if hasattr(self._images, "__len__") else None  # type: ignore[arg-type]

    def _frames(self) -> Iterator[SourceFrame]:
        # Float frames' range is the sequence's: once one has shown values over 1, it is [0, 255] for
        # all later ones (a dark frame of such a sequence is not in [0, 1], to be multiplied by 255).
        # an array of frames tells its range at once (a fade-in from black would open in [0, 1])
        whole = self._images if isinstance(self._images, np.ndarray) else None
        above_one = (
            whole is not None and np.issubdtype(whole.dtype, np.floating) and float_range_scale(whole) == 1.0
        )
        # Integers other than 8 and 16 bits (int32 from some readers): once values over 255 show,
        # the sequence holds 16-bit values (they were clipped to white); negatives are clipped.
        sixteen_bit = whole is not None and _wide_integers(whole) and int(whole.max()) > 255
        for index, image in enumerate(self._images):
            if not isinstance(image, np.ndarray):
                raise InputError(f"frame {index} is a {type(image).__name__}, not a NumPy image array")
            if image.size == 0:  # ("empty image" did not say which)
                raise InputError(f"frame {index} is an empty array (shape {image.shape})")
            scale = None
            if np.issubdtype(image.dtype, np.floating):
                above_one = above_one or float_range_scale(image) == 1.0
                scale = 1.0 if above_one else 255.0
            elif _wide_integers(image):
                sixteen_bit = sixteen_bit or int(image.max()) > 255
                if sixteen_bit:  # read as the 16-bit image it holds (to_bgr8 scales those by 1/257)
                    image = np.clip(image, 0, 65535).astype(np.uint16)
            yield SourceFrame(index=index, name=f"{index:05d}", image=to_bgr8(image, scale))


def _wide_integers(image: np.ndarray) -> bool:
    """An integer image neither 8-bit unsigned nor 16-bit unsigned (nor boolean)."""
    return np.issubdtype(image.dtype, np.integer) and image.dtype not in (np.uint8, np.uint16)


def settings_from_options(profile: str = "default", **options: Any) -> EngineSettings:
    """Build validated :class:`~motionscope.engine.EngineSettings` from keyword options.

    Parameters
    ----------
    profile : str
        Profile name.
    **options
        Any :data:`SETTING_OPTIONS` field (``overrides``, ``pair_gap``, ``resize``, ``max_side``,
        ``threads``, ``recognise``, ``recogniser``, ``models_dir``, ``figures``, ``exposure_floor``,
        ``crop_bars``).

    Raises
    ------
    OptionError
        For an unknown option or a value out of range.
    InputError
        For a models folder (``models_dir``) that is not there.
    """
    unknown = sorted(set(options) - set(SETTING_OPTIONS))
    if unknown:
        raise OptionError(
            f"unknown option(s) {', '.join(unknown)}; known: start, end, step, {', '.join(SETTING_OPTIONS)}"
        )
    if "overrides" in options:  # a copy (any mapping); EngineSettings.validate names a wrong type
        overrides = options["overrides"] or {}
        options["overrides"] = dict(overrides) if isinstance(overrides, Mapping) else overrides
    settings = EngineSettings(profile=profile, **options)
    settings.validate()
    return settings


def as_source(source: Source, *, start: int = 0, end: int | None = None, step: int = 1) -> FrameSource:
    """Open ``source`` as a :class:`~motionscope.sources.FrameSource`.

    Parameters
    ----------
    source : str, int, Path, FrameSource or iterable of ndarray
        Anything :func:`~motionscope.sources.open_source` accepts (video, folder, glob, ``camera:N``,
        URL, camera index), an already opened source (returned as is; slicing must then be left at the
        defaults), or in-memory images.
    start, end, step : int
        Frame slicing.

    Raises
    ------
    InputError
        When the source cannot be opened.
    OptionError
        When slicing is given for an already opened source.
    """
    if isinstance(source, FrameSource):
        if (start, end, step) != (0, None, 1):
            raise OptionError("start/end/step apply when opening a source; slice the FrameSource instead")
        return source
    if isinstance(source, bool):  # an int to Python, but no camera index
        raise InputError(f"cannot read frames from {source!r}")
    if isinstance(source, (str, int, Path)):
        return open_source(source, start=start, end=end, step=step)
    single_image = isinstance(source, np.ndarray) and (
        source.ndim == 2 or (source.ndim == 3 and source.shape[2] in (1, 3, 4))
    )
    if single_image:
        raise InputError("a single image has no motion; give a sequence of at least two frames")
    if isinstance(source, Iterable):
        return ArraySource(source, start=start, end=end, step=step)
    raise InputError(f"cannot read frames from a {type(source).__name__}")


class ResultStream(Iterator[FrameResult]):
    """Iterator over the :class:`FrameResult` of each frame; closes its source when exhausted.

    Use it as a context manager (or call :meth:`close`) to release a video or camera early.

    Attributes
    ----------
    engine : Engine
        The engine producing the results (its ``detector`` and ``settings`` can be inspected);
        ``pipeline`` is its pre-0.2 name.
    source : FrameSource
        The frame source being read.
    """

    def __init__(self, engine: Engine, source: FrameSource):
        self.engine = engine
        self.pipeline = engine
        self.source = source
        self._name = _source_name(source)
        try:  # too short for motion where the source knows its length (a list, a folder, a video)
            engine.check_frame_count(source, self._name)
        except BaseException:
            source.close()
            raise
        self._steps = engine.steps(source)
        self._closed = False
        self._results = 0

    def __iter__(self) -> ResultStream:
        return self

    def __next__(self) -> FrameResult:
        if self._closed:
            raise StopIteration
        try:
            result = next(self._steps).result
        except StopIteration:
            self.close()
            # ... and where it learns its length only by reading it (a generator), at the end
            self.engine.refuse_too_few(self._results, self._name)
            raise
        except ValueError as exc:
            if "already executing" not in str(exc):
                self.close()
                raise
            # (the stream itself goes on in the thread that is reading it)
            raise MotionscopeError("a result stream is read by one thread at a time") from None
        except BaseException:  # a bad frame or Ctrl-C: release the source either way
            self.close()
            raise
        self._results += 1
        return result

    def close(self) -> None:
        """Stop reading and release the source (idempotent)."""
        if not self._closed:
            self._closed = True
            self._steps.close()
            self.source.close()

    def __enter__(self) -> ResultStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _source_name(source: FrameSource) -> str:
    """How messages name ``source``: its file, folder or stream, else "the image sequence"."""
    for attribute in ("path", "description", "target"):
        value = getattr(source, attribute, None)
        if value is not None:
            return str(value)
    return "the image sequence"


def detect(
    source: Source,
    profile: str = "default",
    *,
    start: int = 0,
    end: int | None = None,
    step: int = 1,
    **options: Any,
) -> ResultStream:
    """Detect moving objects in ``source``, yielding one :class:`FrameResult` per frame, lazily.

    Options are checked and the source is opened when this is called (so mistakes raise at once);
    frames are read and processed only as the results are consumed. The first frame has no
    reference frame and so no detections. Boxes are in source-frame pixels.

    Parameters
    ----------
    source : str, int, Path, FrameSource or iterable of ndarray
        Video file, image folder, glob pattern, ``camera:N``, stream URL, camera index, an opened
        :class:`~motionscope.sources.FrameSource`, or in-memory images (BGR, gray, ...).
    profile : str
        Detection profile (``default`` or ``thesis``).
    start, end, step : int
        Process frames ``start, start+step, ...`` before ``end``.
    **options
        :class:`~motionscope.engine.EngineSettings` fields: ``overrides`` (dict of profile and
        recogniser settings, as ``--set``), ``pair_gap``, ``resize`` (``(w, h)``), ``max_side``,
        ``threads``, ``recognise``, ``recogniser`` (``"learned"``, the default, or ``"heuristics"``),
        ``models_dir``, ``figures``.

    Returns
    -------
    ResultStream
        An iterator of :class:`FrameResult`; also a context manager that closes the source. Each
        result carries its frame's motion mask (``result.mask``, source size) and each detection the
        part of it inside its box (``detection.mask``); neither is kept by ``read_results``.

    Raises
    ------
    OptionError
        For an unknown option, profile or setting value.
    InputError
        When the source cannot be opened (bad frames raise it while iterating).

    Examples
    --------
    >>> import motionscope as ms
    >>> with ms.detect("clip.mp4", max_side=640, overrides={"min_area_frac": "0.002"}) as results:  # doctest: +SKIP
    ...     moving = [r for r in results if r.detections]
    """
    engine = Engine(settings_from_options(profile, **options))
    return ResultStream(engine, as_source(source, start=start, end=end, step=step))


def detect_with(
    engine: Engine, source: Source, *, start: int = 0, end: int | None = None, step: int = 1
) -> ResultStream:
    """Like :func:`detect` but with an :class:`~motionscope.engine.Engine` built once and reused.

    The engine's detector is reset at the start of each source, so sources run one after another do
    not share state. One engine runs one source at a time: a stream of it that is still being read
    when another starts raises :class:`~motionscope.errors.MotionscopeError` at its next frame.

    Parameters
    ----------
    engine : Engine
        Built once (loading the learned models once) for many sources.
    source : str, int, Path, FrameSource or iterable of ndarray
        As for :func:`detect`.
    start, end, step : int
        As for :func:`detect`.

    Returns
    -------
    ResultStream
    """
    return ResultStream(engine, as_source(source, start=start, end=end, step=step))


def read_results(path: str | Path) -> list[FrameResult]:
    """Read the results written by ``motionscope detect``.

    Parameters
    ----------
    path : str or Path
        A ``detections.jsonl`` file or the folder holding one.

    Returns
    -------
    list of FrameResult

    Raises
    ------
    InputError
        When the file is missing or a line is malformed (the message names the line).
    """
    target = Path(path)
    if target.is_dir():
        target = target / "detections.jsonl"
    if not target.is_file():
        raise InputError(f"results not found: {target}")
    return read_jsonl(target)
