"""How the default profile holds up on footage unlike its data: a data set rewritten under other conditions.

Each condition rewrites a set into a temporary folder, frames and ground truth alike, then runs
``motionscope batch ... --masks --workers N`` and ``motionscope eval`` on it. The set is DAVIS
(``JPEGImages/480p/<seq>/*.jpg`` or ``Videos/<seq>.mp4``, with ``Annotations/480p/<seq>/*.png`` and
``labels.json``), or clips with a box per frame (``<clip>/video.mp4`` and ``<clip>/gt.txt``, as
moving-camera-boxes; re-encoded with OpenCV's mp4v, so "normal" is the figure to compare with; the
boxes are moved with the picture where a condition moves it). The conditions:

- ``normal``: the frames as they are (re-encoded as JPEG quality 92 like the others);
- ``dim``: every value times 0.35 (an underexposure by 1.5 stops: dusk, indoors);
- ``dark``: gamma 2.2 then times 0.6 (shadows crushed to a few gray levels);
- ``haze``: half the contrast, lifted towards white (``0.5 x + 110``: fog, haze, a washed-out sensor);
- ``noisy``: Gaussian noise of 6 gray levels added (a high sensor gain), the same on every run;
- ``dim-noisy``: ``dim`` with noise of 3 gray levels added after it (low light: the noise does not
  dim with the scene);
- ``flicker``: the brightness changing by up to 15 % over each second (gain 1 + 0.15 sin(2 pi k /
  25) on frame k: a camera's automatic exposure hunting);
- ``exposure-steps``: the brightness stepping down by 20 % and back every 10 frames (a camera
  whose automatic exposure jumps);
- ``blocky``: coded as JPEG at quality 25 (a low bit rate's blocks and ringing);
- ``soft``: blurred (Gaussian, sigma 2 px: a soft lens, a focus missed, a cheap camera's optics);
- ``flip``: mirrored left to right (the method has no preferred direction);
- ``sideways``: turned a quarter (480x854 portrait frames; the world turns with them, so the
  learned detector sees people lying down: the class figure means little there);
- ``letterbox``: black bars of 80 px above and below (854x640: a wide film shown in a taller frame);
- ``pillarbox``: bars of gray level 16 (video black) 160 px wide left and right (1174x480);
- ``half-rate``: every second frame (12 fps instead of 24-25, or ``--step 2``);
- ``dropped-frames``: one frame in ten left out (frames 9, 19, 29, ...: a stream or recorder that
  drops frames, so the camera moves twice as far between some pairs);
- ``shake``: zoomed in 6 % and shaken as a hand holds a camera (a 2 Hz sway of 6 px and a 5 Hz
  tremor of 3 px each way, a roll of 0.3 degrees at 3 Hz), on top of the camera's own motion;
- ``jitter``: zoomed in 6 % and jittered by up to 8 px and 0.4 degrees, new every frame (a worst
  case: a shake faster than the frame rate, which no prediction of the camera's motion follows);
- ``zoom``: zooming in about the centre by 0.6 % a frame;
- ``tripod``: the camera's motion taken out, as seen from a camera that stands still: each sequence
  in segments of 25 frames, warped into the segment's first view and cropped to what every frame of
  it covers (:func:`write_tripod`; only DAVIS data: the camera is fitted off the masks);
- ``segments``: the same segments and crops of the frames as they are, the camera moving: what
  ``tripod`` is to be compared with;
- ``360p``: scaled to 640x360.

    python scripts/conditions_check.py [--data ../shared/data/davis2016-train] [--conditions dim,dark]
        [--workers 2] [--keep DIR] [--lossless] [-- extra batch options, e.g. --exposure-floor 0]

``--lossless`` writes PNG frames instead of JPEG 92 / mp4v, so that only the condition differs from
the data (``normal`` then gives the data's own figures).

Prints one line per condition: frames, J, TP / FP / FN, recall, precision, box F1, class. The
``half-rate`` line counts every frame of its shorter clips, so its first frames without output (the
warm-up) weigh twice as much as in the others.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import cv2
import numpy as np

from motionscope.errors import InputError
from motionscope.evaluate.groundtruth import parse_corner_box_line
from motionscope.sources import open_source


def _dark(a: np.ndarray) -> np.ndarray:
    return (255.0 * (a / 255.0) ** 2.2 * 0.6).astype(np.uint8)


def _letterbox(a: np.ndarray) -> np.ndarray:
    return cv2.copyMakeBorder(a, 80, 80, 0, 0, cv2.BORDER_CONSTANT, value=0)


def _pillarbox(a: np.ndarray, level: int = 16) -> np.ndarray:
    return cv2.copyMakeBorder(a, 0, 0, 160, 160, cv2.BORDER_CONSTANT, value=(level,) * 3)


_NOISE = np.random.default_rng(0)


def _noisy(a: np.ndarray, sigma: float) -> np.ndarray:
    return np.clip(a + _NOISE.normal(0.0, sigma, a.shape), 0, 255).astype(np.uint8)


class _Flicker:
    """Frame k times ``gain(k)``, counting the frames it is called on per sequence."""

    def __init__(self, gain) -> None:
        self.gain = gain
        self.k = 0

    def reset(self) -> None:
        self.k = 0

    def __call__(self, a: np.ndarray) -> np.ndarray:
        gain = self.gain(self.k)
        self.k += 1
        return np.clip(a * gain, 0, 255).astype(np.uint8)


def _identity(m: np.ndarray) -> np.ndarray:
    return m


class _CameraMotion:
    """Frame k (and its mask) warped by the affine ``matrix(k, w, h)``: motion the camera adds.

    ``frame`` and ``mask`` are the condition's two transforms; the mask of frame k is warped by the
    matrix its frame was, and each sequence starts again at k = 0 (``reset``).
    """

    def __init__(self, matrix) -> None:
        self.matrix = matrix
        self.reset()

    def reset(self) -> None:
        self.k, self.last = 0, None

    def frame(self, a: np.ndarray) -> np.ndarray:
        h, w = a.shape[:2]
        self.last = self.matrix(self.k, w, h)
        self.k += 1
        return cv2.warpAffine(a, self.last, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)

    def mask(self, m: np.ndarray) -> np.ndarray:
        h, w = m.shape[:2]
        return cv2.warpAffine(m, self.last, (w, h), flags=cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT)


def _shake_matrix(k: int, w: int, h: int) -> np.ndarray:
    """Zoomed in 6 % (no border shows) and shaken as a hand holds a camera: a 2 Hz sway of 6 px and a
    5 Hz tremor of 3 px each way, and a roll of 0.3 degrees at 3 Hz (at 25 fps)."""
    phase = 2.0 * np.pi * k / 25.0
    dx = 6.0 * np.sin(2.0 * phase) + 3.0 * np.sin(5.0 * phase + 1.0)
    dy = 6.0 * np.sin(2.0 * phase + 2.0) + 3.0 * np.sin(5.0 * phase + 4.0)
    matrix = cv2.getRotationMatrix2D((w / 2, h / 2), 0.3 * np.sin(3.0 * phase), 1.06)
    matrix[:, 2] += (dx, dy)
    return matrix


def _zoom_matrix(k: int, w: int, h: int) -> np.ndarray:
    """Zooming in about the centre by 0.6 % a frame (1.5x after 70 frames)."""
    return cv2.getRotationMatrix2D((w / 2, h / 2), 0.0, 1.006**k)


def _jitter_matrix(k: int, w: int, h: int) -> np.ndarray:
    """Zoomed in 6 % and jittered: up to 8 px and 0.4 degrees, new every frame."""
    rng = np.random.default_rng(1000 + k)
    matrix = cv2.getRotationMatrix2D((w / 2, h / 2), rng.uniform(-0.4, 0.4), 1.06)
    matrix[:, 2] += rng.uniform(-8.0, 8.0, 2)
    return matrix


_SHAKE = _CameraMotion(_shake_matrix)
_JITTER = _CameraMotion(_jitter_matrix)
_ZOOM = _CameraMotion(_zoom_matrix)


#: name -> (frame transform, mask transform, keep frame k?)
CONDITIONS = {
    "normal": (lambda a: a, _identity, lambda k: True),
    "dim": (lambda a: (a * 0.35).astype(np.uint8), _identity, lambda k: True),
    "dark": (_dark, _identity, lambda k: True),
    "haze": (lambda a: (a * 0.5 + 110).astype(np.uint8), _identity, lambda k: True),
    "noisy": (lambda a: _noisy(a.astype(np.float32), 6.0), _identity, lambda k: True),
    "dim-noisy": (lambda a: _noisy(a * 0.35, 3.0), _identity, lambda k: True),
    "flicker": (_Flicker(lambda k: 1.0 + 0.15 * np.sin(2.0 * np.pi * k / 25.0)), _identity, lambda k: True),
    "exposure-steps": (_Flicker(lambda k: 1.0 if (k // 10) % 2 == 0 else 0.8), _identity, lambda k: True),
    "blocky": (
        lambda a: cv2.imdecode(cv2.imencode(".jpg", a, [cv2.IMWRITE_JPEG_QUALITY, 25])[1], cv2.IMREAD_COLOR),
        _identity,
        lambda k: True,
    ),
    "soft": (lambda a: cv2.GaussianBlur(a, (0, 0), 2.0), _identity, lambda k: True),
    "flip": (lambda a: a[:, ::-1].copy(), lambda m: m[:, ::-1].copy(), lambda k: True),
    "sideways": (
        lambda a: np.ascontiguousarray(np.rot90(a)),
        lambda m: np.ascontiguousarray(np.rot90(m)),
        lambda k: True,
    ),
    "letterbox": (_letterbox, _letterbox, lambda k: True),
    "pillarbox": (_pillarbox, lambda m: _pillarbox(m, 0), lambda k: True),
    "half-rate": (lambda a: a, _identity, lambda k: k % 2 == 0),
    "dropped-frames": (lambda a: a, _identity, lambda k: k % 10 != 9),
    "shake": (_SHAKE.frame, _SHAKE.mask, lambda k: True),
    "jitter": (_JITTER.frame, _JITTER.mask, lambda k: True),
    "zoom": (_ZOOM.frame, _ZOOM.mask, lambda k: True),
    "360p": (
        lambda a: cv2.resize(a, (640, 360), interpolation=cv2.INTER_AREA),
        lambda m: cv2.resize(m, (640, 360), interpolation=cv2.INTER_NEAREST),
        lambda k: True,
    ),
}


#: Conditions written segment by segment (:func:`write_tripod`): name -> the camera's motion taken out?
SEGMENT_CONDITIONS = {"tripod": True, "segments": False}

#: Every condition's name, in the order they run by default.
NAMES = [*CONDITIONS, *SEGMENT_CONDITIONS]


def _new_sequence(frame_fn) -> None:
    """Reset the per-sequence state behind a frame transform (a frame counter, a camera path): each
    sequence starts from the same phase."""
    state = getattr(frame_fn, "__self__", frame_fn)  # a bound method's object, or the callable itself
    if hasattr(state, "reset"):
        state.reset()


def _davis_sequences(data: Path) -> list[tuple[Path, str]]:
    """(frames folder or mp4, sequence name) of a DAVIS set: ``JPEGImages/480p/<seq>`` or ``Videos/<seq>.mp4``."""
    if (data / "JPEGImages/480p").is_dir():
        return [(p, p.name) for p in sorted((data / "JPEGImages/480p").iterdir())]
    return [(p, p.stem) for p in sorted((data / "Videos").glob("*.mp4"))]


def _step_homography(orb, previous, current, objects) -> np.ndarray | None:
    """Homography from gray frame ``previous`` to ``current`` fitted to ORB matches off the
    ``objects`` (their masks, grown; the two frames' masks), or None."""
    grown = cv2.dilate(objects[0] | objects[1], np.ones((31, 31), np.uint8)) == 0
    (p0, d0), (p1, d1) = (orb.detectAndCompute(g, grown.astype(np.uint8)) for g in (previous, current))
    if d0 is None or d1 is None:
        return None
    matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(d0, d1)
    if len(matches) < 12:
        return None
    src = np.float32([p0[m.queryIdx].pt for m in matches])
    dst = np.float32([p1[m.trainIdx].pt for m in matches])
    step, _ = cv2.findHomography(src, dst, cv2.RANSAC, 3.0)
    return step


def _inner_rectangle(transforms, width: int, height: int) -> tuple[int, int, int, int]:
    """The largest axis-aligned rectangle inside every frame warped by its transform (x1, y1, x2, y2)."""
    x1, y1, x2, y2 = 0.0, 0.0, float(width), float(height)
    corners = np.float64([[[0, 0]], [[width, 0]], [[width, height]], [[0, height]]])
    for t in transforms:
        c = cv2.perspectiveTransform(corners, t).reshape(4, 2)
        x1, x2 = max(x1, c[0, 0], c[3, 0]), min(x2, c[1, 0], c[2, 0])
        y1, y2 = max(y1, c[0, 1], c[1, 1]), min(y2, c[2, 1], c[3, 1])
    return int(np.ceil(x1)), int(np.ceil(y1)), int(np.floor(x2)), int(np.floor(y2))


def write_tripod(data: Path, out: Path, segment: int = 25, min_share: float = 0.4, warp: bool = True) -> None:
    """DAVIS ``data`` as seen from a camera on a tripod: the camera's motion taken out.

    Each sequence is cut into segments of ``segment`` frames (a last shorter one of at least 15 is
    kept); each frame of a segment is warped into its first frame's view (homographies fitted to ORB
    matches off the annotated object and chained) and all are cropped to the rectangle every warped
    frame covers, so no border moves. A segment whose rectangle is under ``min_share`` of the frame
    (the camera panned too far) is left out. Segments are written as sequences ``<seq>-<first>``.
    Without ``warp`` the same segments and rectangles are cut from the frames as they are (the
    camera still moving): the figures to compare with.
    """
    labels = json.loads((data / "labels.json").read_text())
    out_labels = {}
    orb = cv2.ORB_create(2000)
    for seq, seq_name in _davis_sequences(data):
        frames = [frame.image for frame in open_source(seq)]
        masks = [cv2.imread(str(m), 0) for m in sorted((data / "Annotations/480p" / seq_name).glob("*.png"))]
        n = min(len(frames), len(masks))
        grays = [cv2.cvtColor(f, cv2.COLOR_BGR2GRAY) for f in frames[:n]]
        steps = [None] + [
            _step_homography(orb, grays[k - 1], grays[k], (masks[k - 1], masks[k])) for k in range(1, n)
        ]
        height, width = grays[0].shape
        for start in range(0, n, segment):
            stop = min(start + segment, n)
            if stop - start < 15:
                continue
            transforms = [np.eye(3)]  # frame k -> the segment's first frame
            for k in range(start + 1, stop):
                step = steps[k] if steps[k] is not None else np.eye(3)
                transforms.append(transforms[-1] @ np.linalg.inv(step))
            x1, y1, x2, y2 = _inner_rectangle(transforms, width, height)
            if x2 <= x1 or y2 <= y1 or (x2 - x1) * (y2 - y1) < min_share * width * height:
                continue
            name = f"{seq_name}-{start:02d}"
            (out / "JPEGImages/480p" / name).mkdir(parents=True)
            (out / "Annotations/480p" / name).mkdir(parents=True)
            for j, (k, t) in enumerate(zip(range(start, stop), transforms, strict=True)):
                t = t if warp else np.eye(3)
                frame = cv2.warpPerspective(frames[k], t, (width, height), flags=cv2.INTER_LINEAR)[
                    y1:y2, x1:x2
                ]
                mask = cv2.warpPerspective(masks[k], t, (width, height), flags=cv2.INTER_NEAREST)[
                    y1:y2, x1:x2
                ]
                cv2.imwrite(
                    str(out / "JPEGImages/480p" / name / f"{j:05d}.jpg"),
                    frame,
                    [cv2.IMWRITE_JPEG_QUALITY, 92],
                )
                cv2.imwrite(str(out / "Annotations/480p" / name / f"{j:05d}.png"), mask)
            out_labels[name] = labels[seq_name]
    (out / "labels.json").write_text(json.dumps(out_labels, indent=1))


def _moved_box_line(line: str, mask_fn, shape: tuple[int, int]) -> str:
    """A ``gt.txt`` line (``x1,y1,x2,y2``) moved as the condition moves its frame: the box drawn as a
    mask of the frame's ``shape`` (its ends rounded to pixels), moved by ``mask_fn``, boxed again;
    NaN where none of it is in the frame. Lines that are not a box (NaN, zero or negative size, not
    four numbers) are left for ``eval`` to judge."""
    try:
        box = parse_corner_box_line(line, "gt.txt")
    except InputError:
        return line
    if box is None:
        return line
    h, w = shape
    x1, y1 = (min(max(0, round(v)), limit) for v, limit in ((box[0], w), (box[1], h)))
    x2, y2 = (min(max(0, round(v)), limit) for v, limit in ((box[2], w), (box[3], h)))
    mask = np.zeros((h, w), np.uint8)
    mask[y1:y2, x1:x2] = 255
    ys, xs = np.nonzero(mask_fn(mask))
    if len(xs) == 0:
        return "nan,nan,nan,nan"
    return f"{xs.min()},{ys.min()},{xs.max() + 1},{ys.max() + 1}"


def _write_frame(stem: Path, image: np.ndarray, lossless: bool) -> None:
    """``stem``.png (lossless) or ``stem``.jpg at quality 92."""
    if lossless:
        cv2.imwrite(str(stem.with_suffix(".png")), image, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    else:
        cv2.imwrite(str(stem.with_suffix(".jpg")), image, [cv2.IMWRITE_JPEG_QUALITY, 92])


def write_condition(data: Path, out: Path, name: str, lossless: bool = False) -> None:
    """``data`` rewritten under condition ``name`` into ``out``.

    DAVIS data (JPEG frames under ``JPEGImages/480p`` or mp4 under ``Videos``, masks under
    ``Annotations/480p``) is written in the JPEG layout with renumbered frames; box data
    (``<clip>/video.mp4`` and ``<clip>/gt.txt``) as mp4 (OpenCV's mp4v) with its ``gt.txt`` lines,
    each box moved as its frame is where the condition moves the picture (:func:`_moved_box_line`).
    With ``lossless`` the frames are PNG files instead (a box clip's beside its ``gt.txt``), so that
    only the condition differs from the data: ``normal`` then gives the data's own figures.
    """
    if name in SEGMENT_CONDITIONS:
        if not ((data / "JPEGImages/480p").is_dir() or (data / "Videos").is_dir()):
            raise SystemExit(f"condition {name!r} needs DAVIS data (it fits the camera off the masks)")
        write_tripod(data, out, warp=SEGMENT_CONDITIONS[name])
        return
    frame_fn, mask_fn, keep = CONDITIONS[name]
    if (data / "JPEGImages/480p").is_dir() or (data / "Videos").is_dir():
        for seq, seq_name in _davis_sequences(data):
            masks = sorted((data / "Annotations/480p" / seq_name).glob("*.png"))
            (out / "JPEGImages/480p" / seq_name).mkdir(parents=True)
            (out / "Annotations/480p" / seq_name).mkdir(parents=True)
            _new_sequence(frame_fn)
            j = 0
            # By the source's frame index, not by count: a frame it skips (corrupt) moves no mask.
            for frame in open_source(seq):
                k, image = frame.index, frame.image
                if k >= len(masks):
                    break
                m = masks[k]
                if not keep(k):
                    continue
                _write_frame(out / "JPEGImages/480p" / seq_name / f"{j:05d}", frame_fn(image), lossless)
                cv2.imwrite(
                    str(out / "Annotations/480p" / seq_name / f"{j:05d}.png"), mask_fn(cv2.imread(str(m), 0))
                )
                j += 1
        shutil.copy(data / "labels.json", out / "labels.json")
        return
    for clip in sorted(d for d in data.iterdir() if (d / "video.mp4").is_file()):
        (out / clip.name).mkdir(parents=True)
        fps = cv2.VideoCapture(str(clip / "video.mp4")).get(cv2.CAP_PROP_FPS) or 25.0
        lines = (clip / "gt.txt").read_text().splitlines()
        _new_sequence(frame_fn)
        writer, kept, written = None, [], 0
        for frame in open_source(clip / "video.mp4"):
            k, image = frame.index, frame.image  # gt.txt has a line per frame index
            if not keep(k):
                continue
            shape = image.shape[:2]
            image = frame_fn(image)
            if lossless:
                _write_frame(out / clip.name / f"{written:05d}", image, lossless)
            else:
                if writer is None:
                    size = (image.shape[1], image.shape[0])
                    writer = cv2.VideoWriter(
                        str(out / clip.name / "video.mp4"), cv2.VideoWriter_fourcc(*"mp4v"), fps, size
                    )
                writer.write(image)
            written += 1
            if k < len(lines):
                kept.append(lines[k] if mask_fn is _identity else _moved_box_line(lines[k], mask_fn, shape))
        if writer is not None:
            writer.release()
        (out / clip.name / "gt.txt").write_text("\n".join(kept) + "\n")
    for f in data.iterdir():
        if f.is_file():
            shutil.copy(f, out / f.name)


def run_condition(root: Path, run: Path, workers: int, extra: list[str]) -> str:
    """Batch and eval on ``root``; the eval's ``overall`` line."""
    if (root / "JPEGImages/480p").is_dir():
        inputs = [str(p) for p in sorted((root / "JPEGImages/480p").iterdir())]
    else:
        clips = sorted(d for d in root.iterdir() if (d / "gt.txt").is_file())
        # each clip's mp4, or (--lossless) the folder of its frames beside its gt.txt
        inputs = [str(d / "video.mp4") if (d / "video.mp4").is_file() else str(d) for d in clips]
    cli = [sys.executable, "-m", "motionscope.cli.main"]
    subprocess.run(
        [*cli, "batch", *inputs, "--out", str(run), "--masks", "--workers", str(workers), "--quiet", *extra],
        check=True,
        stdout=subprocess.DEVNULL,
    )
    report = subprocess.run(
        [*cli, "eval", "--gt", str(root), "--pred", str(run)], check=True, capture_output=True, text=True
    ).stdout
    return next(line for line in report.splitlines() if line.startswith("overall"))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--data", default="../shared/data/davis2016-train")
    p.add_argument("--conditions", default=",".join(NAMES))
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--keep", help="write the conditions and runs here (kept) instead of a temporary folder")
    p.add_argument(
        "--lossless",
        action="store_true",
        help="write the frames as PNG (only the condition differs from the data)",
    )
    args, extra = p.parse_known_args()
    extra = [a for a in extra if a != "--"]
    names = args.conditions.split(",")
    unknown = sorted(set(names) - set(NAMES))
    if unknown:
        p.error(f"unknown condition(s) {', '.join(unknown)}; choose from {', '.join(NAMES)}")
    with tempfile.TemporaryDirectory() as tmp:
        base = Path(args.keep) if args.keep else Path(tmp)
        print(
            f"{'condition':10s} frames J TP FP FN recall precision F1 class   (batch options: {' '.join(extra) or 'none'})"
        )
        for name in names:
            root, run = base / f"{Path(args.data).name}-{name}", base / f"{Path(args.data).name}-{name}-run"
            if not root.exists():
                write_condition(Path(args.data), root, name, lossless=args.lossless)
            shutil.rmtree(run, ignore_errors=True)
            print(
                f"{name:10s} " + " ".join(run_condition(root, run, args.workers, extra).split()[1:]),
                flush=True,
            )


if __name__ == "__main__":
    main()
