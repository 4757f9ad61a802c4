"""Overlays fixed in the image on real footage: boxes on a burnt-in clock and a bonnet, model on and off.

DAVIS train sequences are written to mp4 (in a temporary folder) twice: with a white clock burnt in
at the top right (``2026-12-24 12:00:SS``, the seconds counting at 25 fps), and with the bottom 15 %
of the first frame pasted over every frame (the bonnet of the car the camera rides on) as well as
the clock. Each is run through the default profile with the image-fixed model off (``fixed_frames=0``),
with its working-size test alone (``fixed_fine=false``) and with both tests (the default); the boxes
lying mostly (half their area or more) on the clock and on the bonnet are counted.

    python scripts/overlay_check.py [--data ../shared/data/davis2016-train] [--sequences a,b,...]

Prints one line per overlay and setting.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2

import motionscope as ms
from motionscope.boxes import iou_and_inside

SEQUENCES = (
    "bmx-bumps,car-turn,drift-turn,hockey,motocross-bumps,paragliding,scooter-gray,surf,tennis,dog-agility"
)


def write_overlaid(frames_dir: Path, out: Path, bonnet: bool) -> None:
    """``frames_dir``'s JPEG frames with the clock (and the bonnet) drawn on, as an mp4 at 25 fps."""
    files = sorted(frames_dir.glob("*.jpg"))
    first = cv2.imread(str(files[0]))
    h, w = first.shape[:2]
    band = first[int(0.85 * h) :].copy()
    writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), 25, (w, h))
    for k, f in enumerate(files):
        image = cv2.imread(str(f))
        if bonnet:
            image[int(0.85 * h) :] = band
        text = f"2026-12-24 12:00:{k // 25:02d}"
        for colour, thickness in (((0, 0, 0), 4), ((255, 255, 255), 2)):
            cv2.putText(
                image, text, (w - 330, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.8, colour, thickness, cv2.LINE_AA
            )
        writer.write(image)
    writer.release()


#: The settings compared: the image-fixed model off, its working-size test alone, and both tests.
SETTINGS = (
    ("off", {"fixed_frames": "0"}),
    ("working size", {"fixed_fine": "false"}),
    ("both tests", {}),
)


def count_on_overlays(video: Path, overrides: dict[str, str]) -> tuple[int, int]:
    """Boxes lying mostly on the clock and on the bonnet band over the whole video."""
    clock = bonnet = 0
    for result in ms.detect(str(video), overrides=overrides, threads=1):
        w, h = result.width, result.height
        for det in result.detections:
            clock += iou_and_inside(det.box, (w - 345, 0, w, 45))[1] >= 0.5
            bonnet += iou_and_inside(det.box, (0, 0.85 * h, w, h))[1] >= 0.5
    return clock, bonnet


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    default = Path(__file__).resolve().parents[2] / "shared" / "data" / "davis2016-train"
    parser.add_argument("--data", type=Path, default=default)
    parser.add_argument("--sequences", default=SEQUENCES)
    args = parser.parse_args()
    frames_root = args.data / "JPEGImages" / "480p"
    missing = [n for n in args.sequences.split(",") if not sorted((frames_root / n).glob("*.jpg"))]
    if missing:
        raise SystemExit(f"overlay_check: no JPEG frames under {frames_root} for {', '.join(missing)}")
    with tempfile.TemporaryDirectory() as tmp:
        for bonnet in (False, True):
            videos = []
            for name in args.sequences.split(","):
                video = Path(tmp) / f"{name}-{'bonnet' if bonnet else 'clock'}.mp4"
                write_overlaid(frames_root / name, video, bonnet)
                videos.append(video)
            for name, overrides in SETTINGS:
                totals = [count_on_overlays(v, overrides) for v in videos]
                clock, band = sum(t[0] for t in totals), sum(t[1] for t in totals)
                overlay = "clock and bonnet" if bonnet else "clock"
                print(f"{overlay:16s} {name:12s}: boxes on the clock {clock}, on the bonnet {band}")


if __name__ == "__main__":
    main()
