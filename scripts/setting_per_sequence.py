"""Indoor/outdoor setting per sequence on the video sets, fast: the recogniser on its scene refreshes only.

The video recogniser recomputes the colour rules' scene every ``scene_every_n_frames`` (5) frames and
keeps it in between, so feeding it every 5th frame with a refresh on each reproduces the setting the
engine gives (no detector, no object model). Runs on older code too (without ``setting_memory``). Prints the share of refreshes right and whether the
majority is right, per set, for the tuning half (1st, 3rd, ... sequence in name order) and the check
half (2nd, 4th, ...), and the sequences that are not all right.

    PYTHONPATH=src python scripts/setting_per_sequence.py [--data DIR] [--setting-memory N]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
from pathlib import Path

import cv2
import numpy as np

from motionscope.recognition.recogniser import Recogniser, RecogniserSettings

STRIDE = 5  # RecogniserSettings.scene_every_n_frames
OFFSET = 1  # the engine recognises from the first frame with a reference (pair gap 1) on


def _video_frames(path: Path):
    cap = cv2.VideoCapture(str(path))
    index = 0
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        if index % STRIDE == OFFSET:
            yield frame
        index += 1
    cap.release()


def _folder_frames(folder: Path):
    for name in sorted(folder.glob("*.jpg"))[OFFSET::STRIDE]:
        yield cv2.imread(str(name))


def sequences(data: Path):
    """(set, name, true setting, frame iterator) for every labelled sequence."""
    sets = (
        ("davis2016-train", lambda s: _folder_frames(data / "davis2016-train/JPEGImages/480p" / s)),
        ("davis2016-train-more", lambda s: _video_frames(data / "davis2016-train-more/Videos" / f"{s}.mp4")),
        ("moving-camera-boxes", lambda s: _video_frames(data / "moving-camera-boxes" / s / "video.mp4")),
    )
    for set_name, frames in sets:
        labels = json.loads((data / set_name / "labels.json").read_text())
        for seq in sorted(labels):
            yield set_name, seq, labels[seq]["setting"], frames(seq)
    if (data / "indoor-video/bedroom").is_dir():  # no labels file: indoor by eye
        yield "indoor-video", "bedroom", "indoor", _folder_frames(data / "indoor-video/bedroom")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default_data = os.environ.get("MOTIONSCOPE_DATA") or str(
        Path(__file__).resolve().parents[1].parent / "shared/data"
    )
    parser.add_argument("--data", default=default_data)
    parser.add_argument(
        "--setting-memory", type=int, default=getattr(RecogniserSettings(), "setting_memory", 1)
    )
    args = parser.parse_args()
    options = {"use_object_model": False, "scene_every_n_frames": 1, "setting_memory": args.setting_memory}
    known = {f.name for f in dataclasses.fields(RecogniserSettings)}  # older code: no setting_memory
    rec = Recogniser(RecogniserSettings(**{k: v for k, v in options.items() if k in known}))
    results: dict[str, list[tuple[str, float, bool]]] = {}
    for set_name, seq, truth, frames in sequences(Path(args.data)):
        rec.reset()
        decided = [rec.recognise(frame, [])[1]["setting"] for frame in frames]
        right = np.array([d == truth for d in decided])
        results.setdefault(set_name, []).append((seq, float(right.mean()), bool(right.mean() > 0.5)))
    for set_name, rows in results.items():
        for half, chosen in (("tune (1st, 3rd, ...)", rows[0::2]), ("check (2nd, 4th, ...)", rows[1::2])):
            if chosen:
                share = np.mean([r[1] for r in chosen])
                print(
                    f"{set_name:21s} {half:22s} refreshes right {share:.3f}  "
                    f"majority right {sum(r[2] for r in chosen)} of {len(chosen)}"
                )
        for seq, share, majority in rows:
            if share < 1:
                print(f"    {seq:20s} {share:.2f} {'' if majority else 'WRONG by majority'}")


if __name__ == "__main__":
    main()
