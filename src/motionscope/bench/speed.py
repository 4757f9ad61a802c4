"""Speed benchmark: a profile's per-frame time next to OpenCV's DIS optical flow, measured in one run.

Machines here are noisy, so absolute milliseconds mean little across runs. Each frame is timed twice in
the same loop: once through the whole pipeline (conversion, detector, recogniser: everything a user runs,
decoding excluded) and once through the reference, ``cv2.DISOpticalFlow`` with ``PRESET_ULTRAFAST`` on
the same two gray frames at source size. The figure reported is the ratio of the medians. The published
moving-camera detector whose outputs are in ``shared/baselines/fastmcd`` takes about 1.9x that reference
per 854x480 frame on these machines, so ``ratio / 1.9`` is our time as a multiple of that detector.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import cv2

from .. import __version__
from ..engine import AUTO_MAX_SIDE, Engine, EngineSettings, EngineStep
from ..errors import InputError
from ..sources import VIDEO_SUFFIXES, open_source

#: Stages that run on some frames only, reported by their mean (amortised) cost as well.
AMORTISED = ("learned", "cue", "recognition")


def stage_nesting(names: list[str]) -> str:
    """How the stage times add up (they are listed flat: summing every listed one double-counts).

    ``names`` are the stage keys in the order a frame's ``timings_ms`` gives them: the profile's
    own steps come between ``prepare`` and ``detect`` (the thesis profile's are not the default's),
    the recogniser's between ``detect`` and ``recognition``.
    """

    def between(first: str, last: str) -> list[str]:
        if first not in names or last not in names:
            return []
        inner = names[names.index(first) + 1 : names.index(last)]
        return [n for n in inner if not n.endswith("_long")]

    def listed(parts: list[str]) -> str:
        return ", ".join(parts[:-1]) + f" and {parts[-1]}" if len(parts) > 1 else "".join(parts)

    steps, recognition = between("prepare", "detect"), between("detect", "recognition")
    long = " (and their _long parts)" if any(n.endswith("_long") for n in names) else ""
    text = "total = prepare + detect + recognition"
    text += f"; detect holds {listed(steps)}{long}" if steps else ""
    text += f"; recognition holds {listed(recognition)}" if recognition else ""
    return text + "; decode is outside the total"


#: fastMCD's time per 854x480 frame as a multiple of DIS ULTRAFAST (shared/baselines/fastmcd/README.md).
FASTMCD_DIS_RATIO = 1.9
FASTMCD_SIZE = (854, 480)


@dataclass
class SequenceTiming:
    name: str
    frames: int
    size: tuple[int, int] | None = None  # the frames' (w, h)
    ms: list[float] = field(default_factory=list)
    dis_ms: list[float] = field(default_factory=list)
    stages: dict[str, list[float]] = field(default_factory=dict)

    def summary(self) -> dict:
        med, ref = statistics.median(self.ms), statistics.median(self.dis_ms)
        return {
            "sequence": self.name,
            "frames": self.frames,
            "frames_timed": len(self.ms),
            "size": list(self.size) if self.size else None,
            "median_ms": round(med, 3),
            "dis_median_ms": round(ref, 3),
            "ratio_to_dis": round(med / ref, 3),
        }


def find_sequences(root: Path) -> list[tuple[str, Path]]:
    """Sequences of a dataset root: DAVIS layout (JPEGImages/480p/<seq>), sub-folders of images, videos
    in a Videos/ folder or in the root, or sub-folders holding one ``video.mp4`` each (moving-camera-boxes)."""
    root = Path(root)
    if not root.exists():
        raise InputError(f"dataset not found: {root}")
    davis = root / "JPEGImages" / "480p"
    base = davis if davis.is_dir() else root
    if (root / "Videos").is_dir() and not davis.is_dir():
        base = root / "Videos"
    seqs = []
    for p in sorted(base.iterdir()):
        if p.is_dir():
            clip = p / "video.mp4"
            seqs.append((p.name, clip if clip.is_file() else p))
        elif p.suffix.lower() in VIDEO_SUFFIXES:
            seqs.append((p.stem, p))
    if not seqs:
        raise InputError(f"no sequences (sub-folders of images or videos) in {base}")
    return seqs


def _naming(name: str, steps: Iterator[EngineStep]) -> Iterator[EngineStep]:
    """``steps``, an input error prefixed by the sequence's name (it did not say which one)."""
    try:
        yield from steps
    except InputError as exc:
        raise InputError(f"sequence {name}: {exc}") from None


def bench_profile(
    root: Path,
    settings: EngineSettings,
    sequences: list[str] | None = None,
    max_frames: int | None = None,
    warmup: int = 2,
) -> dict:
    """Time ``settings`` over a dataset single-threaded, next to DIS ULTRAFAST; returns a JSON-able report."""
    cv2.setNumThreads(1)
    settings.threads = 1
    available = find_sequences(root)
    if sequences:
        unknown = sorted(set(sequences) - {n for n, _ in available})
        if unknown:
            raise InputError(f"unknown sequence(s) {', '.join(unknown)} in {root}")
        available = [(n, p) for n, p in available if n in sequences]
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST)
    engine = Engine(settings)
    timings: list[SequenceTiming] = []
    for name, path in available:
        seq = SequenceTiming(name=name, frames=0)
        prev_gray = None
        for i, step in enumerate(_naming(name, engine.steps(open_source(path, end=max_frames)))):
            gray = cv2.cvtColor(step.frame.image, cv2.COLOR_BGR2GRAY)
            seq.size = (gray.shape[1], gray.shape[0])
            if prev_gray is not None:
                t0 = time.perf_counter()
                dis.calc(prev_gray, gray, None)
                dis_ms = (time.perf_counter() - t0) * 1000
                if i >= warmup:
                    seq.ms.append(step.result.timings_ms["total"])
                    seq.dis_ms.append(dis_ms)
                    for k, v in step.result.timings_ms.items():
                        seq.stages.setdefault(k, []).append(v)
            prev_gray = gray
            seq.frames += 1
        if seq.ms:
            timings.append(seq)
    if not timings:
        raise InputError("no sequence had enough frames to time")
    all_ms = [v for s in timings for v in s.ms]
    all_dis = [v for s in timings for v in s.dis_ms]
    stages: dict[str, list[float]] = {}
    for s in timings:
        for k, v in s.stages.items():
            stages.setdefault(k, []).extend(v)
    ratio = statistics.median(all_ms) / statistics.median(all_dis)
    mean_dis = statistics.fmean(all_dis)
    # A stage that runs every few frames (the learned object model) has a median near 0: its cost is its
    # mean over all frames, set against DIS's mean on the same frames.
    amortised = {k: round(statistics.fmean(v) / mean_dis, 3) for k, v in stages.items() if k in AMORTISED}
    per_seq_ratios = [s.summary()["ratio_to_dis"] for s in timings]
    # fastMCD's factor was measured on 854x480 frames: said only where every frame is that size
    at_fastmcd_size = all(s.size == FASTMCD_SIZE for s in timings)
    return {
        "version": __version__,
        "profile": settings.profile,
        "settings": settings.to_dict(),
        "data": str(root),
        "max_frames": max_frames,
        "warmup_frames": warmup,
        "threads": 1,
        "processing": {"resize": settings.resize, "max_side": settings.max_side},
        "frames_timed": len(all_ms),
        "median_ms": round(statistics.median(all_ms), 3),
        "dis_median_ms": round(statistics.median(all_dis), 3),
        "ratio_to_dis": round(ratio, 3),
        "ratio_to_fastmcd": round(ratio / FASTMCD_DIS_RATIO, 3) if at_fastmcd_size else None,
        "per_sequence_ratio_range": [min(per_seq_ratios), max(per_seq_ratios)],
        "stages_median_ms": {k: round(statistics.median(v), 3) for k, v in stages.items()},
        "stages_mean_ms": {k: round(statistics.fmean(v), 3) for k, v in stages.items()},
        "dis_mean_ms": round(mean_dis, 3),
        "mean_ratio_to_dis": round(statistics.fmean(all_ms) / mean_dis, 3),
        "amortised_ratio_to_dis": amortised,
        "sequences": [s.summary() for s in timings],
        "note": "single-threaded (cv2.setNumThreads(1)); pipeline time excludes decoding; DIS ULTRAFAST on the "
        "same gray frames at source size; first frames (warm-up) not timed",
        "stage_nesting": stage_nesting(list(stages)),
    }


def _processing_text(processing: dict) -> str:
    """``--resize`` / ``--max-side`` as a user gives them, or the source size (frames over
    :data:`~motionscope.engine.AUTO_MAX_SIDE` scaled down, as ``detect`` does)."""
    if processing.get("resize"):
        w, h = processing["resize"]
        return f"--resize {w}x{h}"
    if processing.get("max_side"):
        return f"--max-side {processing['max_side']}"
    return f"source, scaled to {AUTO_MAX_SIDE} px a side where larger"


def format_report(report: dict) -> str:
    lines = [
        f"profile {report['profile']}  (processing size: {_processing_text(report['processing'])})",
        "",
        f"{'sequence':<20}{'frames':>7}{'timed':>7}{'ms/frame':>10}{'DIS ms':>9}{'ratio':>8}",
    ]
    for s in report["sequences"]:
        lines.append(
            f"{s['sequence']:<20}{s['frames']:>7}{s['frames_timed']:>7}{s['median_ms']:>10.2f}"
            f"{s['dis_median_ms']:>9.2f}{s['ratio_to_dis']:>8.2f}"
        )
    fastmcd = report.get("ratio_to_fastmcd")
    means = f"means: {report['mean_ratio_to_dis']:.2f}x DIS per frame (DIS {report['dis_mean_ms']:.2f} ms)"
    if report["amortised_ratio_to_dis"]:
        means += "; amortised " + ", ".join(
            f"{k} {report['stages_mean_ms'][k]:.2f} ms = {v:.3f}x DIS"
            for k, v in report["amortised_ratio_to_dis"].items()
        )
    lines += [
        "",
        f"median {report['median_ms']:.2f} ms/frame vs DIS ULTRAFAST {report['dis_median_ms']:.2f} ms: "
        f"{report['ratio_to_dis']:.2f}x DIS"
        + (f" = {fastmcd:.2f}x fastMCD (which is ~{FASTMCD_DIS_RATIO}x DIS at 854x480)" if fastmcd else ""),
        "stages (median ms): " + ", ".join(f"{k} {v:.2f}" for k, v in report["stages_median_ms"].items()),
        f"  ({report['stage_nesting']})",
        means,
        report["note"],
    ]
    return "\n".join(lines)
