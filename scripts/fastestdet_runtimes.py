"""Time one FastestDet forward with onnxruntime and with OpenCV's dnn, one thread, in the same run.

The packaged detector's runtime was chosen with this (README, "Dependencies"). Both runtimes see the
same frames, interleaved, so machine noise hits both alike; DIS ULTRAFAST on the same frames (gray, source
size) is timed alongside as the project's speed reference.

    python scripts/fastestdet_runtimes.py [FRAME_FOLDER] [--repeats N]

FRAME_FOLDER defaults to ``../shared/data/davis2016-train/JPEGImages/480p/bus``; without it, random
854x480 frames are used.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import cv2
import numpy as np
import onnxruntime

from motionscope.recognition.learned import FastestDetector

DEFAULT = Path(__file__).resolve().parents[1].parent / "shared/data/davis2016-train/JPEGImages/480p/bus"


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("frames", nargs="?", type=Path, default=DEFAULT)
    parser.add_argument("--repeats", type=int, default=40)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    paths = sorted(args.frames.glob("*.jpg"))[:20] if args.frames.is_dir() else []
    rng = np.random.default_rng(0)
    frames = [cv2.imread(str(p)) for p in paths] or [
        rng.integers(0, 255, (480, 854, 3), dtype=np.uint8) for _ in range(20)
    ]
    detectors = {
        "onnxruntime": FastestDetector(runtime="onnxruntime", threads=1),
        "opencv": FastestDetector(runtime="opencv"),
    }
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST)
    times: dict[str, list[float]] = {name: [] for name in (*detectors, "DIS ULTRAFAST")}
    for k in range(args.repeats + 2):
        frame, other = frames[k % len(frames)], frames[(k + 1) % len(frames)]
        for name, det in detectors.items():
            t0 = time.perf_counter()
            det.forward(frame)
            if k >= 2:  # the first calls allocate
                times[name].append((time.perf_counter() - t0) * 1000)
        g0, g1 = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY), cv2.cvtColor(other, cv2.COLOR_BGR2GRAY)
        t0 = time.perf_counter()
        dis.calc(g0, g1, None)
        if k >= 2:
            times["DIS ULTRAFAST"].append((time.perf_counter() - t0) * 1000)
    print(
        f"onnxruntime {onnxruntime.__version__}, OpenCV {cv2.__version__}, one thread, {args.repeats} frames"
    )
    for name, values in times.items():
        print(f"  {name:14s} median {statistics.median(values):7.2f} ms")
    ratio = statistics.median(times["opencv"]) / statistics.median(times["onnxruntime"])
    print(f"  OpenCV dnn / onnxruntime: {ratio:.1f}x")


if __name__ == "__main__":
    main()
