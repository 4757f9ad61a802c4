"""The default profile with the default recogniser and with the heuristics alone, on the same frames, in one run.

Both pipelines step through each sequence together, and DIS ULTRAFAST is timed on the same gray frames
in the same loop (as ``motionscope bench`` does for one pipeline), so machine noise hits all three alike.
Prints the median and mean per-frame ratios to DIS of both, the mean of the ``learned`` stage (the packaged
FastestDet, which runs on some frames only) against DIS's mean, and the share of frames it ran on.

    python scripts/bench_recognisers.py [DATA_ROOT] [--max-frames N]

DATA_ROOT defaults to ``../shared/data/davis2016-train``. Single-threaded.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import cv2

from motionscope.bench.speed import find_sequences
from motionscope.pipeline import Pipeline, PipelineSettings
from motionscope.sources import open_source

DEFAULT = Path(__file__).resolve().parents[1].parent / "shared/data/davis2016-train"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("root", nargs="?", type=Path, default=DEFAULT)
    parser.add_argument("--max-frames", type=int)
    parser.add_argument("--warmup", type=int, default=2)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    pipes = {
        "default": Pipeline(PipelineSettings(threads=1)),
        "heuristics": Pipeline(PipelineSettings(threads=1, recogniser="heuristics")),
    }
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST)
    total: dict[str, list[float]] = {k: [] for k in pipes}
    learned: list[float] = []
    dis_ms: list[float] = []
    for _, path in find_sequences(args.root):
        runs = {k: p.run(open_source(path, end=args.max_frames)) for k, p in pipes.items()}
        previous = None
        for i, steps in enumerate(zip(*runs.values(), strict=True)):
            step = dict(zip(runs, steps, strict=True))
            gray = cv2.cvtColor(step["default"].frame.image, cv2.COLOR_BGR2GRAY)
            if previous is not None:
                t0 = time.perf_counter()
                dis.calc(previous, gray, None)
                elapsed = (time.perf_counter() - t0) * 1000
                if i >= args.warmup:
                    dis_ms.append(elapsed)
                    for k in pipes:
                        total[k].append(step[k].result.timings_ms["total"])
                    learned.append(step["default"].result.timings_ms["learned"])
            previous = gray
    median, mean = statistics.median(dis_ms), statistics.fmean(dis_ms)
    report = {"frames": len(dis_ms), "dis_median_ms": round(median, 3), "dis_mean_ms": round(mean, 3)}
    for k, values in total.items():
        report[k] = {
            "median_ratio_to_dis": round(statistics.median(values) / median, 3),
            "mean_ratio_to_dis": round(statistics.fmean(values) / mean, 3),
        }
    report["learned_stage_mean_ratio_to_dis"] = round(statistics.fmean(learned) / mean, 3)
    report["learned_share_of_frames"] = round(sum(v > 0.5 for v in learned) / len(learned), 3)
    print(json.dumps(report, indent=2))


if __name__ == "__main__":
    main()
