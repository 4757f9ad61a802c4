"""Batch runs: one ``detect`` results folder per input, in parallel, resumable, with a manifest.

Layout of ``OUT``::

    OUT/manifest.json          status, frames and error per input; rewritten atomically after each input
    OUT/<input-stem>/          what ``motionscope detect`` writes (detections.jsonl, summary.json, ...)
    OUT/.<stem>.partial-*/     a folder being written; renamed to OUT/<stem>/ when its input finishes

Every input runs through :func:`process_input`, the same function for both engines: ``local`` (a
:class:`concurrent.futures.ProcessPoolExecutor`, one OpenCV thread per worker) and ``ray`` (Ray tasks,
retried when a worker dies). An input whose ``OUT/<stem>/summary.json`` says ``"status": "done"`` is
skipped on the next run where its results are whole (:func:`finished_summary`); any other (error,
interrupted, never finished, damaged) is redone from the start. A
done input whose summary records other settings than this run's (:func:`check_same_settings`) stops
the run with an error before anything starts: skipping it would mix two configurations' results in one
folder, redoing it would throw results away.

Nothing written is thrown away: after Ctrl-C, and on the next run after a kill, an unfinished input's
partial folder is moved into place as ``OUT/<stem>/`` (whole records and their masks; ``summary.json``
says ``interrupted``, or is missing after a kill) unless that input is already done, and stays there
until the input's redo replaces it in one rename.
Inputs whose stems are equal are named after their parent folders instead when those differ
(``clips/biker/video.mp4`` and ``clips/gull/video.mp4`` -> ``biker/``, ``gull/``); names still equal
get ``-2``, ``-3``, ... in the order they first appear. The manifest remembers the assignment, so a
later run with more inputs keeps every folder where it was.
"""

from __future__ import annotations

import contextlib
import glob as globlib
import importlib.util
import json
import multiprocessing
import os
import re
import shutil
import signal
import threading
import time
import uuid
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import cv2

from . import __version__
from . import engine as _engine
from .engine import EngineSettings
from .errors import (
    Interrupted,
    MotionscopeError,
    OptionError,
    interrupts_deferred,
    warn,
    warnings_about,
)
from .jsonio import read_run_summary
from .outputs.writers import ensure_dir, folder_lock, lock_is_held, write_json_atomic
from .pipeline import (
    BATCH_LOCK,
    RUN_LOCK,
    OutputOptions,
    check_outputs,
    detect_to_folder,
    refuse_inside_running_batch,
)
from .sources import IMAGE_SUFFIXES, STREAM_SCHEMES, VIDEO_SUFFIXES, is_pattern
from .sources.base import check_slicing

MANIFEST = "manifest.json"
#: Held (an exclusive lock) by the batch writing into a folder, so a second one refuses to start.
LOCK = BATCH_LOCK
ENGINES = ("local", "ray")
STREAM_PREFIX = re.compile(r"^[a-z][a-z0-9+.-]*://", re.IGNORECASE)


@dataclass
class BatchOptions:
    """What to run on every input: the detect settings, outputs and frame range."""

    settings: EngineSettings = field(default_factory=EngineSettings)
    outputs: OutputOptions = field(default_factory=lambda: OutputOptions(progress="quiet"))
    start: int = 0
    end: int | None = None
    step: int = 1


@dataclass
class BatchItem:
    """One input of a batch and how it went (one entry of ``manifest.json``)."""

    input: str
    folder: str
    status: str = "pending"  # pending | done | error | interrupted
    frames: int = 0
    error: str | None = None
    wall_s: float | None = None
    fps: float | None = None
    attempts: int = 0
    skipped: bool = False  # done in an earlier run, not redone


@dataclass
class BatchResult:
    """All items plus the totals of this run (skipped items do not count towards throughput)."""

    items: list[BatchItem]
    wall_s: float
    engine: str
    workers: int

    @property
    def processed(self) -> list[BatchItem]:
        return [i for i in self.items if i.status == "done" and not i.skipped]

    @property
    def failed(self) -> list[BatchItem]:
        return [i for i in self.items if i.status != "done"]

    def throughput(self) -> dict[str, float | None]:
        """Videos per minute and frames per second over this run's wall time."""
        done = self.processed
        frames = sum(i.frames for i in done)
        if not done or self.wall_s <= 0:
            return {"videos_per_min": None, "frames_per_s": None}
        return {
            "videos_per_min": round(len(done) * 60.0 / self.wall_s, 2),
            "frames_per_s": round(frames / self.wall_s, 2),
        }


# -- folders and the manifest ----------------------------------------------------------------------


def expand_inputs(inputs: Sequence[str]) -> list[str]:
    """The batch's inputs, a glob pattern of videos or folders (quoted, so the shell left it alone)
    expanded into one input each; a pattern of image files stays one input, an image sequence (other
    files it matches are left out, as ``detect`` reads it).

    Raises :class:`OptionError` for a pattern that matches images and videos or folders both.
    """
    out: list[str] = []
    for spec in inputs:
        if spec.lower().startswith(("camera:", *STREAM_SCHEMES)) or not is_pattern(spec):
            out.append(spec)
            continue
        matches = sorted(globlib.glob(spec))
        images = [m for m in matches if Path(m).suffix.lower() in IMAGE_SUFFIXES and Path(m).is_file()]
        if not images:
            out.extend(matches or [spec])  # no match at all: the input's own error
            continue
        others = [m for m in matches if Path(m).is_dir() or Path(m).suffix.lower() in VIDEO_SUFFIXES]
        if others:
            raise OptionError(
                f"{spec!r} matches images and videos or folders (e.g. {others[0]}): give the images as "
                "one pattern (an image sequence) and the videos or folders as others"
            )
        out.append(spec)
    return out


def input_key(spec: str) -> str:
    """The manifest key of an input: absolute path for files and patterns, the URL as is."""
    return spec if STREAM_PREFIX.match(spec) else os.path.abspath(spec)


def input_stem(spec: str) -> str:
    """A folder name for an input: the file stem, folder name, or a cleaned-up URL / pattern."""
    text = spec.rstrip("/\\")
    if STREAM_PREFIX.match(text):
        text = STREAM_PREFIX.sub("", text)
    elif is_pattern(text):
        # The folder it reads from (".../bus/*.jpg" -> bus, as eval names it), not the whole
        # pattern mangled ("work_shared_..._bus_0001_.jpg", a folder named like an image).
        parents = Path(os.path.abspath(text)).parents
        folder = next((p for p in parents if not is_pattern(str(p)) and p.name), None)
        text = folder.name if folder is not None and is_pattern(Path(text).name) else text
    else:  # (an existing clip[1].mp4 is a file, as open_source reads it)
        # a folder keeps its whole name (cam.01 is not a file "cam" of type ".01")
        text = Path(text).stem if Path(text).suffix and not Path(text).is_dir() else Path(text).name
    stem = re.sub(r"[^A-Za-z0-9._-]+", "_", text).strip("._") or "input"
    return stem[:80]


def _parent_stem(spec: str) -> str | None:
    """The cleaned-up name of a file input's parent folder (``None`` for patterns, URLs, no parent)."""
    text = spec.rstrip("/\\")
    if STREAM_PREFIX.match(text) or is_pattern(text):
        return None
    parent = re.sub(r"[^A-Za-z0-9._-]+", "_", Path(os.path.abspath(text)).parent.name).strip("._")
    return parent[:80] or None


def assign_folders(
    inputs: Sequence[str], previous: dict[str, str] | None = None, taken: Iterable[str] = ()
) -> list[str]:
    """One folder name per input: its stem, or its parent folder's name when stems are equal.

    The parent folders' names are used for a group of equal stems when they tell every input of the
    group apart (``a/video.mp4``, ``b/video.mp4`` -> ``a``, ``b``; ``clip.mp4``, ``clip.avi`` -> ``clip``,
    ``clip-2``).
    Names still equal are made unique with ``-2``, ``-3``... in input order. ``previous`` (input key
    -> folder, from an earlier run) keeps earlier assignments; ``taken`` folders (holding another
    input's results) are given to no other input.
    """
    previous = dict(previous or {})
    keys = [input_key(s) for s in inputs]
    used = set(taken) | {previous[k] for k in keys if k in previous}
    parents_by_stem: dict[str, list[str | None]] = {}
    for spec in inputs:
        parents_by_stem.setdefault(input_stem(spec), []).append(_parent_stem(spec))
    folders: list[str] = []
    for spec, key in zip(inputs, keys, strict=True):
        if key in previous:
            folders.append(previous[key])
            continue
        stem = input_stem(spec)
        parents = parents_by_stem[stem]
        if len(parents) > 1 and None not in parents and len(set(parents)) == len(parents):
            # e.g. many <clip>/video.mp4: the folder names the clip ("video-7" would name nothing)
            stem = _parent_stem(spec)
        name, n = stem, 1
        while name in used:
            n += 1
            name = f"{stem}-{n}"
        used.add(name)
        previous[key] = name
        folders.append(name)
    return folders


def folders_in_use(out_dir: Path) -> dict[str, str | None]:
    """The results folders in ``out_dir``: folder name -> the input key its ``summary.json`` records
    (None where it records none). What a folder holds is read from it, not from the manifest: the
    manifest lists only its last run's inputs, and their paths as typed (relative to where it ran)."""
    out: dict[str, str | None] = {}
    for folder in sorted(out_dir.iterdir()):
        if not folder.is_dir() or folder.name.startswith("."):
            continue
        recorded = (read_run_summary(folder) or {}).get("input_path")
        out[folder.name] = input_key(recorded) if isinstance(recorded, str) and recorded else None
    return out


def batch_lock(out_dir: Path):
    """Hold ``out_dir``'s lock for one batch: a second batch writing there at the same time would
    take the first one's unfinished folders for a killed run's and move them under it."""
    return folder_lock(
        out_dir / LOCK, f"another batch is writing into {out_dir}: wait for it to end, or give another --out"
    )


def lacks_outputs(folder: Path, outputs: OutputOptions) -> bool:
    """Whether a done input's folder lacks a file asked for now (it was made without it)."""
    return (
        (outputs.masks and not (folder / "masks").is_dir())
        or (outputs.video and not (folder / "annotated.mp4").is_file())
        or (outputs.scene_maps and not (folder / "scene").is_dir())
    )


def read_manifest(out_dir: Path) -> dict[str, Any] | None:
    """The manifest of an earlier run, or ``None`` (missing or unreadable: then nothing is reused)."""
    try:
        data = json.loads((Path(out_dir) / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("inputs"), list) else None


def finished_summary(folder: Path) -> dict[str, Any] | None:
    """``folder/summary.json`` when it says the run finished (status ``done``) and its results are whole,
    else ``None`` (the input is redone).

    Whole: the summary's ``frames`` is a count, its ``settings`` (where recorded) a mapping, and
    ``detections.jsonl`` holds that many complete lines. (A record file cut to part of one line, or a
    summary whose settings were garbled, which skipped the settings check, passed for done.)
    """
    summary = read_run_summary(folder)
    if summary is None or summary.get("status") != "done":
        return None
    frames = summary.get("frames")
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 0:
        return None
    if not isinstance(summary.get("settings", {}), dict):
        return None
    try:
        lines, whole = _count_lines(Path(folder) / "detections.jsonl")
    except OSError:
        return None
    return summary if lines == frames and whole else None


def _count_lines(path: Path, chunk: int = 1 << 20) -> tuple[int, bool]:
    """Newlines in a file and whether it ends with one (or is empty), read a chunk at a time: a
    resume checks every done input's records, which may be hundreds of MB each."""
    lines, last = 0, b"\n"
    with open(path, "rb") as f:
        while block := f.read(chunk):
            lines += block.count(b"\n")
            last = block[-1:]
    return lines, last == b"\n"


#: Settings that do not change what a run writes: a done input made with other values is still done.
SETTINGS_THAT_DO_NOT_MATTER = frozenset({"threads"})


def run_settings(options: BatchOptions) -> dict[str, Any]:
    """The settings each input's ``summary.json`` records for a run with ``options`` (JSON types)."""
    settings = options.settings.to_dict()
    settings.update({"start": options.start, "end": options.end, "step": options.step})
    return json.loads(json.dumps(settings))


def check_same_settings(folder: Path, summary: dict[str, Any], wanted: dict[str, Any]) -> None:
    """Refuse to count ``folder`` as done when its results were made with other settings.

    Skipping it would mix results of two configurations in one output folder without a word (a rerun
    with another ``--set`` would report the old figures); redoing it would throw results away. A
    summary without recorded settings (an older version) is taken as it is.
    """
    recorded = summary.get("settings")
    if not isinstance(recorded, dict):
        return
    for key in sorted(set(recorded) | set(wanted)):
        if key in SETTINGS_THAT_DO_NOT_MATTER or recorded.get(key) == wanted.get(key):
            continue
        if key == "overrides" and _same_overrides(recorded.get(key), wanted.get(key)):
            continue
        raise OptionError(
            f"{folder} holds results made with other settings ({key}: {json.dumps(recorded.get(key))} "
            f"there, {json.dumps(wanted.get(key))} now); give another --out, or delete that folder to redo it"
        )


def _same_overrides(recorded: Any, wanted: Any) -> bool:
    """Whether two ``--set`` mappings give the same settings: they are kept as typed (``6`` and
    ``6.0``, ``true`` and ``True`` are one value; a rerun with the other was refused)."""

    def value(raw: Any) -> Any:
        text = str(raw).strip()
        if text.lower() in ("true", "false"):
            return text.lower() == "true"
        try:
            return float(text)
        except ValueError:
            return text

    if not isinstance(recorded, dict) or not isinstance(wanted, dict) or set(recorded) != set(wanted):
        return False
    return all(value(recorded[k]) == value(wanted[k]) for k in recorded)


def write_manifest(out_dir: Path, result: BatchResult, options: BatchOptions) -> None:
    counts: dict[str, int] = {}
    for item in result.items:
        counts[item.status] = counts.get(item.status, 0) + 1
    settings = run_settings(options)
    write_json_atomic(
        out_dir / MANIFEST,
        {
            "version": __version__,
            "updated": datetime.now(UTC).isoformat(timespec="seconds"),
            "engine": result.engine,
            "workers": result.workers,
            "settings": settings,
            "counts": counts,
            "wall_s": round(result.wall_s, 3),
            "throughput": result.throughput(),
            "inputs": [asdict(i) for i in result.items],
        },
    )


# -- one input -------------------------------------------------------------------------------------


def _move_into_place(tmp: Path, final: Path) -> None:
    """Replace ``final`` by ``tmp`` (a rename; an old ``final`` is renamed away first, then removed)."""
    old = None
    if final.exists():
        old = final.with_name(f".{final.name}.old-{uuid.uuid4().hex[:8]}")
        os.replace(final, old)
    os.replace(tmp, final)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def partial_target(partial: Path) -> Path:
    """``OUT/<stem>`` for a partial folder ``OUT/.<stem>.partial-<pid>-<id>``."""
    return partial.with_name(partial.name[1:].rsplit(".partial-", 1)[0])


def _manifest_entry(final: Path) -> dict[str, Any]:
    """``input`` and ``settings`` of the batch manifest beside ``final`` for that folder's input
    (nothing where the manifest does not have it)."""
    manifest = read_manifest(final.parent) or {}
    for item in manifest["inputs"] if manifest else []:
        if isinstance(item, dict) and item.get("folder") == final.name and isinstance(item.get("input"), str):
            settings = manifest.get("settings")
            entry = {"input": item["input"], **({"settings": settings} if isinstance(settings, dict) else {})}
            # The absolute path tells a later batch, from another folder, which input this is (it
            # redid it into "<stem>-2" beside the kept one); only where it names the input from here.
            key = input_key(item["input"])
            return {**entry, "input_path": key} if STREAM_PREFIX.match(key) or os.path.exists(key) else entry
    return {}


def keep_partial(partial: Path, final: Path) -> None:
    """Keep an unfinished input's results: move ``partial`` into place unless ``final`` is done.

    A partial folder of an input that finished meanwhile (or one with nothing in it) is removed.
    """
    if not partial.is_dir():
        return
    # A worker ended by the batch (SIGTERM) did not remove its run's lock: no part of the results.
    with contextlib.suppress(OSError):
        (partial / RUN_LOCK).unlink()
    if finished_summary(final) is not None or not any(partial.iterdir()):
        shutil.rmtree(partial, ignore_errors=True)
        return
    try:
        records = partial / "detections.jsonl"
        frames = _count_lines(records)[0] if records.exists() else 0
        if not (partial / "summary.json").exists():  # the worker was stopped before it could say so
            write_json_atomic(
                partial / "summary.json",
                {
                    "version": __version__,
                    **_manifest_entry(final),  # what report and eval read of a run: its input, settings
                    "status": "interrupted",
                    "error": None,
                    "frames": frames,
                },
            )
        if frames < int((read_run_summary(final) or {}).get("frames") or 0):
            # a redo stopped before it came as far as the results kept from an earlier stop
            shutil.rmtree(partial, ignore_errors=True)
            return
        _move_into_place(partial, final)
    except (OSError, MotionscopeError):
        shutil.rmtree(partial, ignore_errors=True)


def keep_partials(out_dir: Path) -> None:
    """:func:`keep_partial` for every partial folder in ``out_dir``, oldest first (the newest wins)."""

    def mtime(p: Path) -> float:
        try:
            return p.stat().st_mtime
        except OSError:
            return 0.0

    for partial in sorted(out_dir.glob(".*.partial-*"), key=mtime):
        keep_partial(partial, partial_target(partial))


def process_input(spec: str, out_dir: str, folder: str, options: BatchOptions) -> dict[str, Any]:
    """Run detect on one input into ``out_dir/folder``, atomically; never raises for a bad input.

    The results are written into a hidden temporary folder beside the final one and renamed into place
    when the input finishes (also when it ends in an error: the folder then holds the frames done so
    far and ``summary.json`` says ``error``). This is the per-video function of both engines.

    Returns
    -------
    dict
        ``status`` (done | error | interrupted), ``frames``, ``error``, ``wall_s``, ``fps``.
    """
    cv2.setNumThreads(1)  # one worker = one core: parallelism comes from the workers
    root = Path(out_dir)
    tmp = root / f".{folder}.partial-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    t0 = time.perf_counter()
    outputs = replace(options.outputs, progress="quiet")
    outcome: dict[str, Any] = {"status": "error", "frames": 0, "error": None, "fps": None}
    try:
        with warnings_about(folder):
            summary = detect_to_folder(
                spec,
                tmp,
                options.settings,
                outputs,
                start=options.start,
                end=options.end,
                step=options.step,
                in_batch=True,
            )
        outcome.update(status="done", frames=summary["frames"], fps=summary.get("fps"))
    except KeyboardInterrupt:
        keep_partial(tmp, root / folder)
        return {**outcome, "status": "interrupted", "wall_s": round(time.perf_counter() - t0, 3)}
    except MotionscopeError as exc:
        outcome["error"] = str(exc)
    except Exception as exc:  # noqa: BLE001 - one broken input must not end the batch
        outcome["error"] = f"internal error: {type(exc).__name__}: {exc}"
    if tmp.exists():
        outcome["frames"] = (read_run_summary(tmp) or {}).get("frames", outcome["frames"])
        _move_into_place(tmp, root / folder)
    outcome["wall_s"] = round(time.perf_counter() - t0, 3)
    return outcome


def _mark_interrupted(items: Sequence[BatchItem], out_dir: Path, since: float) -> int:
    """After an interrupt, the inputs still pending: ``interrupted`` with the frames their folder
    holds (``done`` where this run finished it just before). Returns how many of those frames this
    run wrote: the folders whose summary it wrote (since ``since``).

    A redo stopped before it came as far as an earlier stop is not kept (:func:`keep_partial`): its
    folder holds the earlier stop's frames, which the manifest now says (it said 0)."""
    written = 0
    for item in items:
        if item.status != "pending":
            continue
        folder = out_dir / item.folder
        summary = read_run_summary(folder)
        try:
            # (a second of slack for file systems that keep whole seconds)
            fresh = summary is not None and (folder / "summary.json").stat().st_mtime >= since - 1.0
        except OSError:
            fresh = False
        kept = summary or {}
        item.status = "done" if fresh and kept.get("status") == "done" else "interrupted"
        item.frames = int(kept.get("frames") or 0)
        written += item.frames if fresh else 0
    return written


def _worker_init() -> None:
    cv2.setNumThreads(1)
    # Ctrl-C is the main process's business: it stops the workers itself (see _stop_workers), so a
    # worker never half-handles an interrupt and then picks up the next queued input.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_exit_with_parent, args=(os.getppid(),), daemon=True).start()


def _exit_with_parent(parent: int, every_s: float = 1.0) -> None:
    """End this worker once the batch that started it is gone (killed with SIGKILL, it cannot stop
    its workers, which went on with its queue); what it had written is kept by the next batch."""
    while os.getppid() == parent:
        time.sleep(every_s)
    os._exit(1)


def _stop_workers(pool: ProcessPoolExecutor, out_dir: Path) -> None:
    """Cancel queued inputs, end the worker processes now, and keep what they had written."""
    # shutdown() forgets the processes, so take them first (Python >= 3.14 has terminate_workers()).
    processes = list((getattr(pool, "_processes", None) or {}).values())
    terminate = getattr(pool, "terminate_workers", None)
    if terminate is not None:
        terminate()
    for process in processes:
        process.terminate()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.join(timeout=5)
    keep_partials(out_dir)


def _default_context():
    """The local engine's multiprocessing context: ``spawn``, everywhere.

    Not ``fork`` (Linux's default before Python 3.14): a child forked after the parent has used
    OpenCV's thread pool (any cv2.resize of a large image will do) hangs in its first OpenCV call.
    """
    return multiprocessing.get_context("spawn")


# -- engines ---------------------------------------------------------------------------------------

Update = Callable[[BatchItem], None]
#: The per-input function's signature: (input, out_dir, folder, options) -> outcome dict.
Process = Callable[[str, str, str, BatchOptions], dict[str, Any]]


def _apply(item: BatchItem, outcome: dict[str, Any]) -> None:
    item.status = outcome["status"]
    item.frames = int(outcome.get("frames") or 0)
    item.error = outcome.get("error")
    item.wall_s = outcome.get("wall_s")
    item.fps = outcome.get("fps")


def _run_local(
    todo: list[BatchItem], out_dir: Path, options: BatchOptions, workers: int, max_retries: int,
    done_cb: Update, process: Process, mp_context=None,
) -> None:  # fmt: skip
    pending = list(todo)
    while pending:
        crashed: list[BatchItem] = []
        pool = ProcessPoolExecutor(
            max_workers=workers, initializer=_worker_init, mp_context=mp_context or _default_context()
        )
        futures: dict[Future, BatchItem] = {}
        try:
            for item in pending:
                item.attempts += 1
                futures[pool.submit(process, item.input, str(out_dir), item.folder, options)] = item
            waiting = set(futures)
            while waiting:
                finished, waiting = wait(waiting, return_when=FIRST_COMPLETED)
                for fut in finished:
                    item = futures[fut]
                    try:
                        _apply(item, fut.result())
                    except BrokenProcessPool:
                        # A worker died (crash, out of memory): every unfinished input of this pool
                        # fails with it. Try those again in a fresh pool, up to max_retries times.
                        crashed.append(item)
                        continue
                    done_cb(item)
        except KeyboardInterrupt:
            # a second Ctrl-C while the workers are stopped and their folders kept is the same
            # request: it had left the folders hidden and the count at 0
            with interrupts_deferred(drop=True):
                _stop_workers(pool, out_dir)
            raise
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
        pending = []
        for item in crashed:
            if item.attempts > max_retries:
                item.status, item.error = "error", f"worker process died ({item.attempts} attempt(s))"
                done_cb(item)
            else:
                pending.append(item)


def _run_ray(
    todo: list[BatchItem], out_dir: Path, options: BatchOptions, workers: int, max_retries: int,
    done_cb: Update, process: Process, address: str | None,
) -> None:  # fmt: skip
    try:
        import ray
    except ImportError:
        raise OptionError("--engine ray needs Ray: pip install 'motionscope[ray]'") from None
    started_here = not ray.is_initialized()
    if started_here:
        if address:
            # A real cluster: OUT must be a folder every node can write (shared storage).
            ray.init(address=address, logging_level="WARNING", log_to_driver=False)
        else:
            # Local run: keep every Ray service on loopback (no traffic to this machine's other addresses).
            ray.init(
                num_cpus=workers,
                include_dashboard=False,
                logging_level="WARNING",
                log_to_driver=False,
                _node_ip_address="127.0.0.1",
            )
    try:
        task = ray.remote(num_cpus=1, max_retries=max_retries)(process)
        refs = {}
        for item in todo:
            item.attempts += 1
            refs[task.remote(item.input, str(out_dir), item.folder, options)] = item
        waiting = list(refs)
        while waiting:
            finished, waiting = ray.wait(waiting, num_returns=1)
            item = refs[finished[0]]
            try:
                _apply(item, ray.get(finished[0]))
            except ray.exceptions.RayError as exc:
                # Ray already retried a dead worker max_retries times.
                item.status, item.error = "error", f"ray task failed: {type(exc).__name__}: {exc}"
            done_cb(item)
    finally:
        if started_here:
            ray.shutdown()


def run_batch(
    inputs: Sequence[str],
    out_dir: Path,
    options: BatchOptions | None = None,
    *,
    workers: int = 1,
    engine: str = "local",
    address: str | None = None,
    max_retries: int = 2,
    on_done: Update | None = None,
    process: Process | None = None,
    mp_context=None,
) -> BatchResult:
    """Run detect over ``inputs``, one results folder each under ``out_dir``.

    Parameters
    ----------
    inputs : sequence of str
        Video files, image folders or glob patterns (anything ``motionscope detect`` takes).
    out_dir : Path
        Batch folder: ``<stem>/`` per input plus ``manifest.json``.
    options : BatchOptions
        Detect settings shared by every input.
    workers : int
        Parallel processes (local) or Ray CPUs (ray, when it starts Ray itself).
    engine : {"local", "ray"}
    address : str or None
        Ray cluster address (``ray://host:10001`` or ``auto``); ``None`` starts Ray on this machine.
    max_retries : int
        How often an input is tried again after its worker process died.
    on_done : callable, optional
        Called with each :class:`BatchItem` as it finishes (after the manifest is written).
    process : callable, optional
        The per-input function (default :func:`process_input`; tests wrap it to inject failures). It
        must be picklable: a module-level function (local engine), or any function (Ray).
    mp_context : multiprocessing context, optional
        For the local engine (default ``spawn``; see :func:`_default_context`).

    Returns
    -------
    BatchResult
        Per-input outcome; the same is in ``out_dir/manifest.json``. Ctrl-C writes the manifest with
        unfinished inputs marked ``interrupted`` and re-raises.
    """
    if getattr(multiprocessing.current_process(), "_inheriting", False):
        # A spawned worker imports the script that started the batch (as multiprocessing's own
        # check for starting processes knows it): a batch started at its top level would start again
        # in every worker and find the batch's lock taken.
        raise OptionError(
            "run_batch was called while a batch worker imported the script that started it: "
            "call it under `if __name__ == '__main__':`"
        )
    options = options or BatchOptions()
    process = process or process_input  # looked up now, so tests can replace the module's function
    options.settings.validate()
    if engine not in ENGINES:
        raise OptionError(f"unknown --engine {engine!r}; choose one of: {', '.join(ENGINES)}")
    if workers < 1:
        raise OptionError(f"--workers must be >= 1, got {workers}")
    if max_retries < 0:
        raise OptionError(f"--max-retries must be >= 0, got {max_retries}")
    if not inputs:
        raise OptionError("no inputs given")
    if address and engine != "ray":
        raise OptionError("--address is for --engine ray")
    if engine == "ray" and importlib.util.find_spec("ray") is None:  # before a manifest is written
        raise OptionError("--engine ray needs Ray: pip install 'motionscope[ray]'")
    for spec in inputs:
        if STREAM_PREFIX.match(spec) or spec.startswith("camera:"):
            raise OptionError(f"batch takes recorded inputs, not live streams: {spec}")
    # A bad profile, --set value or frame range fails here, once, not in every worker.
    _engine.check_settings(options.settings)
    check_slicing(options.start, options.end, options.step)
    check_outputs(options.settings, options.outputs)
    out_dir = ensure_dir(Path(out_dir))
    refuse_inside_running_batch(out_dir)
    with batch_lock(out_dir):
        keep_partials(out_dir)  # left by a run that was killed: kept in place until redone
        old = read_manifest(out_dir) or {}
        in_use = folders_in_use(out_dir)
        previous = {
            input_key(e["input"]): e["folder"]
            for e in old.get("inputs", [])
            if "input" in e and "folder" in e and in_use.get(e["folder"]) in (None, input_key(e["input"]))
        }
        # a folder's own summary says whose results it holds, wherever the earlier batch ran from
        previous.update({key: folder for folder, key in in_use.items() if key is not None})
        seen: set[str] = set()
        unique = [s for s in inputs if not (input_key(s) in seen or seen.add(input_key(s)))]
        folders = assign_folders(unique, previous, taken=in_use)
        items = [BatchItem(input=s, folder=f) for s, f in zip(unique, folders, strict=True)]
        todo = []
        wanted = run_settings(options)
        for item in items:
            summary = finished_summary(out_dir / item.folder)
            if summary is not None:
                check_same_settings(out_dir / item.folder, summary, wanted)
                if lacks_outputs(out_dir / item.folder, options.outputs):
                    summary = None  # done without files asked for now (masks, video): done again, with them
            if summary is not None:
                item.status, item.skipped, item.frames = "done", True, int(summary.get("frames") or 0)
                item.fps, item.wall_s = summary.get("fps"), summary.get("wall_s")
            elif lock_is_held(out_dir / item.folder / RUN_LOCK):
                # A detect is writing there: redone, the folder was renamed away under it and its
                # frames lost. The input fails now, the others go on.
                item.status = "error"
                item.error = f"another run is writing into {out_dir / item.folder}: not redone"
                warn(f"{item.folder}: {item.error}")
            else:
                todo.append(item)
        t0, started = time.perf_counter(), time.time()
        result = BatchResult(items=items, wall_s=0.0, engine=engine, workers=workers)

        def done(item: BatchItem) -> None:
            result.wall_s = time.perf_counter() - t0
            write_manifest(out_dir, result, options)
            if on_done is not None:
                on_done(item)

        write_manifest(out_dir, result, options)
        try:
            if todo and engine == "local":
                _run_local(todo, out_dir, options, workers, max_retries, done, process, mp_context)
            elif todo:
                _run_ray(todo, out_dir, options, workers, max_retries, done, process, address)
            keep_partials(out_dir)  # what a worker that died left (its input was retried) goes now
        except KeyboardInterrupt as exc:
            # this run's frames: inputs done in an earlier run were not written now
            frames = sum(i.frames for i in result.items if i.status == "done" and not i.skipped)
            with interrupts_deferred(drop=True):  # (as in _run_local)
                frames += _mark_interrupted(result.items, out_dir, started)
            # what was kept is named only when this run wrote something (README, Reliability)
            raise Interrupted(str(out_dir) if frames else None, frames) from exc
        finally:
            result.wall_s = time.perf_counter() - t0
            with interrupts_deferred(drop=True):  # the manifest is written whole, whatever comes
                write_manifest(out_dir, result, options)
        return result
