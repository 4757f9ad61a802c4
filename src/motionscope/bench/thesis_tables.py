"""Reproduce the thesis's comparison Tables 3-1, 3-2 and 3-3 on DAVIS frame pairs, in one run.

* Table 3-1 (Section 3.2): SURF keypoints per frame with no edge filter and after each edge filter.
* Table 3-2 (Section 3.3): time and keypoint count of Harris, SURF and SIFT.
* Table 3-3 (Section 3.5): time of the four flow methods and the share of their vectors that are
  outliers: a vector is an outlier when its end lies more than ``outlier_px`` (3 px) from where the
  RANSAC similarity camera fit (Section 3.4, from SURF matches of the same pair) sends its start. The
  share is given over all vectors and over *background* vectors only (start outside the dilated DAVIS
  object mask), because vectors on the moving object legitimately disagree with the camera.

OpenCV runs single-threaded (``cv2.setNumThreads(1)``), but NumPy's BLAS keeps its own thread pool
(``OPENBLAS_NUM_THREADS=1`` or ``OMP_NUM_THREADS=1`` before starting limits it), so the process may still
use more than one core: the output says how many threads the process had, and which rows took more CPU
than wall time (proof that a second core worked). Timings are medians per
frame or per pair, as wall time and as process CPU time (the better figure on a shared machine), measured
side by side in the same process, so ratios between rows are meaningful; absolute numbers depend on the
CPU (:func:`cpu_model`). The thesis's numbers (Matlab, 2.5 GHz Windows 7 PC; Table 3-2 on 120x160
frames, the others on 640x360) are printed next to ours.

Method notes for Table 3-3: ``lk`` tracks the centres of the 8 px block grid (a dense field like the
thesis's); ``block_sad`` searches +-32 px, not the whole frame (intractable, see
:mod:`motionscope.thesis.flow`); ``block_xcorr`` searches the whole frame; the keypoint NCC rows use
the SURF keypoints, with the thesis's whole-frame search and with our camera-predicted window. The block
methods are slow, so they run on the first ``heavy_pairs`` pairs only (the table says how many).
"""

from __future__ import annotations

import os
import statistics
import time
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ..sources import read_image_file
from ..thesis import keypoints as keypoint_stage
from ..thesis.camera import apply_transform, estimate_camera_shift
from ..thesis.edges import edge_filter
from ..thesis.flow import block_flow, block_grid, keypoint_flow

EDGE_ROWS = ("none", "sobel", "canny", "prewitt", "zerocross")
DETECTOR_ROWS = ("harris", "surf", "sift")
FLOW_ROWS = (
    ("lk", "pyramidal LK, 4 levels, 3 iterations, on the 8 px block grid"),
    ("block_sad", "full-search block matching, 8 px blocks, SAD, +-32 px"),
    ("block_xcorr", "full-search cross-correlation, 8 px blocks, whole frame"),
    ("ncc_full", "keypoint NCC, 15x15 patch, whole frame (thesis)"),
    ("ncc_window", "keypoint NCC, 15x15 patch, +-24 px around camera prediction (ours)"),
)
HEAVY = {"block_sad", "block_xcorr", "ncc_full"}

#: The thesis's own numbers.
THESIS_TABLE_3_1 = {
    "Shooting": {"none": 306, "sobel": 881, "canny": 2244, "prewitt": 841, "zerocross": 1329},
    "Car": {"none": 467, "sobel": 1206, "canny": 2981, "prewitt": 1176, "zerocross": 2446},
}
THESIS_TABLE_3_2_S = {"harris": 0.14, "surf": 0.18, "sift": 0.31}
THESIS_TABLE_3_3_S = {"lk": 30.9, "block_sad": 101.6, "block_xcorr": 114.6, "ncc_full": 20.4}


def cpu_model() -> str:
    """CPU model name from ``/proc/cpuinfo`` (``unknown`` elsewhere)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def process_threads() -> int | None:
    """Threads of this process now (OS threads, not only Python's), from ``/proc``; None elsewhere."""
    try:
        return len(os.listdir("/proc/self/task"))
    except OSError:
        return None


def threads_note(meta: dict, rows: list[tuple[str, float, float]]) -> str:
    """What the timing rows can claim about threads: OpenCV's setting, the process's threads, and the
    rows (name, wall ms, CPU ms) whose CPU time exceeds their wall time, i.e. that used a second core."""
    parts = [f"OpenCV threads: {meta.get('opencv_threads', 1)}"]
    if meta.get("process_threads") is not None:
        parts.append(f"process threads: {meta['process_threads']} (NumPy's BLAS pool among them)")
    busy = [name for name, wall, cpu in rows if np.isfinite(wall) and np.isfinite(cpu) and cpu > 1.05 * wall]
    if busy:
        parts.append(f"CPU time > wall time (more than one core used) for: {', '.join(busy)}")
    else:
        parts.append("CPU time <= wall time for every row")
    return "; ".join(parts)


def _davis_root(data_root: str | Path) -> Path:
    root = Path(data_root)
    if not (root / "JPEGImages").is_dir() and (root / "davis2016-train" / "JPEGImages").is_dir():
        root = root / "davis2016-train"
    if not (root / "JPEGImages" / "480p").is_dir():
        raise InputError(f"{root} is not a DAVIS folder (no JPEGImages/480p inside)")
    return root


def _frame_file(root: Path, seq: str, index: int) -> Path:
    return root / "JPEGImages" / "480p" / seq / f"{index:05d}.jpg"


def choose_pairs(root: Path, pairs: int, frame: int = 10, gap: int = 1) -> list[tuple[str, int, int]]:
    """``pairs`` (sequence, frame, frame + gap) pairs, one per sequence in name order, then again 5
    frames later; a sequence whose frames end sooner gives no more.

    Raises :class:`InputError` before anything is measured where the data holds fewer pairs than
    asked for (it failed on the first missing frame, after minutes of measuring).
    """
    sequences = sorted(p.name for p in (root / "JPEGImages" / "480p").iterdir() if p.is_dir())
    if not sequences:
        raise InputError(f"no sequences under {root / 'JPEGImages' / '480p'}")
    chosen: list[tuple[str, int, int]] = []
    start = frame
    while len(chosen) < pairs:
        round_ = [
            (seq, start, start + gap) for seq in sequences if _frame_file(root, seq, start + gap).is_file()
        ]
        round_ = [p for p in round_ if _frame_file(root, p[0], start).is_file()]
        if not round_:
            raise InputError(
                f"--pairs {pairs}: {root} holds {len(chosen)} pair(s) of frames {frame}, {frame + 5}, ... "
                "and the frame after each"
            )
        chosen.extend(round_[: pairs - len(chosen)])
        start += 5
    return chosen


def _load(root: Path, seq: str, index: int, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray | None]:
    path = root / "JPEGImages" / "480p" / seq / f"{index:05d}.jpg"
    gray = read_image_file(path, cv2.IMREAD_GRAYSCALE)
    if gray is None:
        raise InputError(f"cannot read {path}")
    gray = cv2.resize(gray, size, interpolation=cv2.INTER_AREA)
    mask = read_image_file(root / "Annotations" / "480p" / seq / f"{index:05d}.png", cv2.IMREAD_GRAYSCALE)
    if mask is not None:
        mask = cv2.resize(mask, size, interpolation=cv2.INTER_NEAREST) > 127
    return gray, mask


def _timed(fn, *args, **kwargs):
    """``(result, (wall ms, CPU ms))``; CPU time is what one core spent, even on a busy machine."""
    c = time.process_time()
    t = time.perf_counter()
    out = fn(*args, **kwargs)
    return out, ((time.perf_counter() - t) * 1e3, (time.process_time() - c) * 1e3)


def _outlier_shares(flow, transform, mask, outlier_px) -> tuple[float, float, int]:
    """(share of all valid vectors, share of background vectors, vectors counted)."""
    valid = flow.valid & np.all(np.isfinite(flow.points2), axis=1)
    p1, p2 = flow.points1[valid], flow.points2[valid]
    if len(p1) == 0:
        return float("nan"), float("nan"), 0
    residual = np.linalg.norm(p2 - apply_transform(transform, p1), axis=1)
    outlier = residual > outlier_px
    background = np.ones(len(p1), bool)
    if mask is not None:
        grown = cv2.dilate(mask.astype(np.uint8), np.ones((11, 11), np.uint8)) > 0
        xy = np.clip(np.round(p1).astype(int), 0, [mask.shape[1] - 1, mask.shape[0] - 1])
        background = ~grown[xy[:, 1], xy[:, 0]]
    bg_share = float(outlier[background].mean()) if background.any() else float("nan")
    return float(outlier.mean()), bg_share, int(len(p1))


def thesis_tables(
    data_root: str | Path,
    pairs: int = 10,
    size: tuple[int, int] = (640, 360),
    heavy_pairs: int = 2,
    outlier_px: float = 3.0,
) -> dict:
    """Measure Tables 3-1, 3-2 and 3-3 on DAVIS frame pairs.

    Parameters
    ----------
    data_root : str or Path
        DAVIS 2016 root (``JPEGImages/480p`` inside), or a folder holding ``davis2016-train``.
    pairs : int
        Frame pairs (one per sequence, consecutive frames 10 and 11).
    size : (width, height)
        Processing size (the thesis used 640x360).
    heavy_pairs : int
        Pairs on which the slow methods (block matching, whole-frame NCC) run.
    outlier_px : float
        Residual from the camera fit above which a vector is an outlier.

    Returns
    -------
    dict
        ``meta``, ``table_3_1``, ``table_3_2``, ``table_3_3`` (lists of row dicts).
    """
    root = _davis_root(data_root)
    chosen = choose_pairs(root, max(1, int(pairs)))
    previous_threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        edge_counts = {m: [] for m in EDGE_ROWS}
        det_times = {m: [] for m in DETECTOR_ROWS}
        det_counts = {m: [] for m in DETECTOR_ROWS}
        flow_times = {m: [] for m, _ in FLOW_ROWS}
        flow_stats = {m: [] for m, _ in FLOW_ROWS}
        for n, (seq, i1, i2) in enumerate(chosen):
            g1, mask1 = _load(root, seq, i1, size)
            g2, _ = _load(root, seq, i2, size)
            for method in EDGE_ROWS:
                image = g1 if method == "none" else edge_filter(g1, method)
                edge_counts[method].append(len(keypoint_stage.detect_keypoints(image, "surf").xy))
            for method in DETECTOR_ROWS:
                kps, ms = _timed(keypoint_stage.detect_keypoints, g1, method)
                det_times[method].append(ms)
                det_counts[method].append(len(kps.xy))
            kp1, d1 = keypoint_stage.describe_keypoints(g1, keypoint_stage.detect_keypoints(g1, "surf"))
            kp2, d2 = keypoint_stage.describe_keypoints(g2, keypoint_stage.detect_keypoints(g2, "surf"))
            camera = estimate_camera_shift(kp1, d1, kp2, d2)
            grid = block_grid(g1.shape, 8)
            for method, _ in FLOW_ROWS:
                if method in HEAVY and n >= heavy_pairs:
                    continue
                if method == "lk":
                    flow, ms = _timed(keypoint_flow, g1, g2, grid, "lk")
                elif method in ("block_sad", "block_xcorr"):
                    flow, ms = _timed(block_flow, g1, g2, method, 8)
                elif method == "ncc_full":
                    flow, ms = _timed(keypoint_flow, g1, g2, kp1.xy, "ncc", 7, "full")
                else:
                    predicted = apply_transform(camera.transform, kp1.xy)
                    flow, ms = _timed(keypoint_flow, g1, g2, kp1.xy, "ncc", 7, "window", None, predicted)
                flow_times[method].append(ms)
                flow_stats[method].append(_outlier_shares(flow, camera.transform, mask1, outlier_px))
    finally:
        cv2.setNumThreads(previous_threads)

    def mean(values) -> float:
        values = [v for v in values if np.isfinite(v)]
        return float(np.mean(values)) if values else float("nan")

    def median(values) -> float:
        return float(statistics.median(values)) if values else float("nan")

    table_3_1 = [
        {
            "edge_filter": m,
            "surf_keypoints_mean": mean(edge_counts[m]),
            "thesis_shooting": THESIS_TABLE_3_1["Shooting"][m],
            "thesis_car": THESIS_TABLE_3_1["Car"][m],
        }
        for m in EDGE_ROWS
    ]
    table_3_2 = [
        {
            "detector": m,
            "time_ms_median": median([t[0] for t in det_times[m]]),
            "cpu_ms_median": median([t[1] for t in det_times[m]]),
            "keypoints_mean": mean(det_counts[m]),
            "thesis_time_s": THESIS_TABLE_3_2_S[m],
        }
        for m in DETECTOR_ROWS
    ]
    table_3_3 = []
    for m, description in FLOW_ROWS:
        stats = flow_stats[m]
        table_3_3.append(
            {
                "method": m,
                "description": description,
                "pairs": len(flow_times[m]),
                "time_ms_median": median([t[0] for t in flow_times[m]]),
                "cpu_ms_median": median([t[1] for t in flow_times[m]]),
                "vectors_mean": mean([s[2] for s in stats]),
                "outlier_share_all": mean([s[0] for s in stats]),
                "outlier_share_background": mean([s[1] for s in stats]),
                "thesis_time_s": THESIS_TABLE_3_3_S.get(m),
            }
        )
    meta = {
        "data_root": str(root),
        "size": list(size),
        "pairs": [list(p) for p in chosen],
        "heavy_pairs": min(heavy_pairs, len(chosen)),
        "outlier_px": outlier_px,
        "opencv_threads": 1,
        "process_threads": process_threads(),
        "cpu": cpu_model(),
    }
    return {"meta": meta, "table_3_1": table_3_1, "table_3_2": table_3_2, "table_3_3": table_3_3}


def _num(value, digits: int = 1) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}"


def format_tables(d: dict) -> str:
    """Markdown rendering of :func:`thesis_tables` output, ours next to the thesis's numbers."""
    meta = d["meta"]
    w, h = meta["size"]
    timed = [(r["detector"], r["time_ms_median"], r["cpu_ms_median"]) for r in d["table_3_2"]]
    timed += [(r["method"], r["time_ms_median"], r["cpu_ms_median"]) for r in d["table_3_3"]]
    lines = [
        f"Frame pairs: {len(meta['pairs'])} DAVIS pairs at {w}x{h} "
        f"({', '.join(f'{s} {a}-{b}' for s, a, b in meta['pairs'])}); CPU: {meta['cpu']}.",
        threads_note(meta, timed) + ".",
        "",
        "Table 3-1: SURF keypoints per frame, without and after each edge filter",
        "",
        "| edge filter | ours (mean) | thesis Shooting | thesis Car |",
        "|---|---:|---:|---:|",
    ]
    for r in d["table_3_1"]:
        lines.append(
            f"| {r['edge_filter']} | {_num(r['surf_keypoints_mean'], 0)} | {r['thesis_shooting']} | {r['thesis_car']} |"
        )
    lines += [
        "",
        "Table 3-2: keypoint detection time per frame and count (thesis: 120x160 frames, Matlab)",
        "",
        "| detector | ours wall (ms, median) | ours CPU (ms, median) | ours keypoints (mean) | thesis time (s) |",
        "|---|---:|---:|---:|---:|",
    ]
    for r in d["table_3_2"]:
        lines.append(
            f"| {r['detector']} | {_num(r['time_ms_median'])} | {_num(r['cpu_ms_median'])} | "
            f"{_num(r['keypoints_mean'], 0)} | "
            f"{_num(r['thesis_time_s'], 2)} |"
        )
    lines += [
        "",
        f"Table 3-3: flow methods per frame pair; outlier = end more than {meta['outlier_px']:g} px from the "
        "RANSAC similarity camera fit (background = start outside the dilated object mask)",
        "",
        "| method | description | pairs | ours wall (ms, median) | ours CPU (ms, median) | vectors | "
        "outliers (all) | outliers (background) | thesis time (s) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for r in d["table_3_3"]:
        lines.append(
            f"| {r['method']} | {r['description']} | {r['pairs']} | {_num(r['time_ms_median'])} | "
            f"{_num(r['cpu_ms_median'])} | "
            f"{_num(r['vectors_mean'], 0)} | {_num(100 * r['outlier_share_all'])} % | "
            f"{_num(100 * r['outlier_share_background'])} % | {_num(r['thesis_time_s'])} |"
        )
    return "\n".join(lines) + "\n"


SPEED_SEQUENCES = ("bmx-bumps", "car-turn", "hockey", "motocross-bumps", "paragliding", "tennis")


def check_speed_sequences(
    data_root: str | Path,
    sequences: tuple[str, ...] = SPEED_SEQUENCES,
    first_frame: int = 10,
    frames: int = 4,
) -> None:
    """:class:`InputError` where a frame :func:`thesis_profile_speed` reads is missing: told before
    the tables are measured (it failed after them, and their output was lost)."""
    root = _davis_root(data_root)
    for seq in sequences:
        for index in range(first_frame, first_frame + frames):
            if not _frame_file(root, seq, index).is_file():
                raise InputError(
                    f"--speed times frames {first_frame}-{first_frame + frames - 1} of "
                    f"{', '.join(sequences)}: {_frame_file(root, seq, index)} is missing"
                )


def thesis_profile_speed(
    data_root: str | Path,
    searches: tuple[str, ...] = ("window", "full"),
    sequences: tuple[str, ...] = SPEED_SEQUENCES,
    first_frame: int = 10,
    frames: int = 4,
    size: tuple[int, int] = (640, 360),
) -> dict:
    """Time the thesis detector per frame pair, one row per flow search, in one run (OpenCV single-threaded).

    Frames are processed as a stream (``frames`` consecutive frames per sequence, ``frames - 1`` pairs),
    so each pair pays for one new frame's keypoints, as in ``motionscope detect``.

    Returns
    -------
    dict
        ``{search: {"pairs", "wall_ms_median", "cpu_ms_median", "stages_ms_median": {...}}}`` plus ``meta``.
    """
    from ..detector import FrameInput
    from ..thesis.detector import ThesisDetector, ThesisSettings

    root = _davis_root(data_root)
    clips = {}
    for seq in sequences:
        clip = []
        for i in range(first_frame, first_frame + frames):
            path = root / "JPEGImages" / "480p" / seq / f"{i:05d}.jpg"
            bgr = read_image_file(path)
            if bgr is None:
                raise InputError(f"cannot read {path}")
            bgr = cv2.resize(bgr, size, interpolation=cv2.INTER_AREA)
            clip.append(FrameInput(i, bgr, cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)))
        clips[seq] = clip
    previous_threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    result: dict = {}
    try:
        for search in searches:
            detector = ThesisDetector(ThesisSettings(flow_search=search))
            wall, cpu, stages = [], [], {}
            for clip in clips.values():
                detector.reset()
                detector.process(clip[0], None)
                for reference, current in zip(clip[:-1], clip[1:], strict=True):
                    out, (w_ms, c_ms) = _timed(detector.process, current, reference)
                    wall.append(w_ms)
                    cpu.append(c_ms)
                    for name, ms in out.timings_ms.items():
                        stages.setdefault(name, []).append(ms)
            result[search] = {
                "pairs": len(wall),
                "wall_ms_median": statistics.median(wall),
                "cpu_ms_median": statistics.median(cpu),
                "stages_ms_median": {k: statistics.median(v) for k, v in stages.items()},
            }
    finally:
        cv2.setNumThreads(previous_threads)
    result["meta"] = {
        "size": list(size),
        "sequences": list(sequences),
        "frames": frames,
        "cpu": cpu_model(),
        "opencv_threads": 1,
        "process_threads": process_threads(),
    }
    return result


def format_speed(d: dict) -> str:
    """Markdown table of :func:`thesis_profile_speed` output."""
    rows = [
        (search, row["wall_ms_median"], row["cpu_ms_median"]) for search, row in d.items() if search != "meta"
    ]
    lines = [
        f"Thesis profile per {d['meta']['size'][0]}x{d['meta']['size'][1]} pair, CPU: {d['meta']['cpu']}",
        threads_note(d["meta"], rows) + ".",
        "",
        "| flow search | pairs | CPU ms (median) | wall ms (median) | stage wall ms (median) |",
        "|---|---:|---:|---:|---|",
    ]
    for search, row in d.items():
        if search == "meta":
            continue
        stages = ", ".join(f"{k} {v:.1f}" for k, v in row["stages_ms_median"].items())
        lines.append(
            f"| {search} | {row['pairs']} | {row['cpu_ms_median']:.1f} | {row['wall_ms_median']:.1f} | {stages} |"
        )
    return "\n".join(lines) + "\n"
