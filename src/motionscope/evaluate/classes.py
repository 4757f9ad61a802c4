"""Object-class accuracy on DAVIS ground-truth boxes (measures thesis 3.9-3.9.1 / 4.3 recognition).

The recogniser is given, on every ``step``-th annotated frame, one detection whose box is the bounding
box of the ground-truth mask. By default it has no motion (speed features are 0); with ``motion=True``
it carries the motion a detector would report for that object (:func:`ground_truth_motion`: the mean
dense flow of the mask's pixels minus the background's, with the background's as the camera shift).
Its label counts as correct when it is in the sequence's ``accept`` set of ``labels.json``. This
isolates the labelling (scene context, case base, optional learned evidence) from detection quality.
Sequences may be JPEG folders (davis2016-train), videos with masks (davis2016-train-more) or clips
with one box per frame (``<clip>/video.mp4`` and ``<clip>/gt.txt``, moving-camera-boxes).

Run it with ``python -m motionscope.evaluate.classes [--heuristics] [--models DIR] [--data DIR] [--step N]
[--motion]``; it prints per-sequence and overall accuracy. ``--data`` may also be a folder of clips with
box ground truth (``<clip>/video.mp4`` and ``gt.txt``, moving-camera-boxes), where the box stands in for the mask.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ..results import CameraMotion, Detection
from ..sources import read_image_file
from .groundtruth import load_labels
from .metrics import mask_bbox


def default_davis_root() -> Path:
    """``$MOTIONSCOPE_DATA/davis2016-train`` or ``<repo>/../shared/data/davis2016-train``."""
    env = os.environ.get("MOTIONSCOPE_DATA")
    if env:
        return Path(env) / "davis2016-train"
    return Path(__file__).resolve().parents[3].parent / "shared" / "data" / "davis2016-train"


@dataclass
class SequenceClassScore:
    """Labelling result of one sequence.

    Attributes
    ----------
    name : str
    accept : tuple of str
        Labels counted correct.
    correct : int
        Frames whose label is in ``accept``.
    frames : int
        Frames scored.
    predicted : dict
        How often each label was given.
    """

    name: str
    accept: tuple[str, ...]
    correct: int = 0
    frames: int = 0
    predicted: dict[str, int] = field(default_factory=dict)

    @property
    def accuracy(self) -> float | None:
        """Share of frames labelled correctly (None when no frame was scored)."""
        return self.correct / self.frames if self.frames else None


@dataclass
class ClassAccuracy:
    """Object-class accuracy over sequences.

    Attributes
    ----------
    sequences : list of SequenceClassScore
    step : int
        Every ``step``-th annotated frame was scored.
    models_dir : str or None
        Models folder used (None: the packaged FastestDet, or nothing with ``learned=False``).
    motion : bool
        Whether the boxes carried ground-truth motion.
    learned : bool
        Whether the learned object model was used (False: colour rules and case base only).
    """

    sequences: list[SequenceClassScore]
    step: int
    models_dir: str | None = None
    motion: bool = False
    learned: bool = True

    @property
    def correct(self) -> int:
        return sum(s.correct for s in self.sequences)

    @property
    def frames(self) -> int:
        return sum(s.frames for s in self.sequences)

    @property
    def accuracy(self) -> float | None:
        """Frames correct / frames scored, pooled over all sequences."""
        return self.correct / self.frames if self.frames else None

    @property
    def mean_sequence_accuracy(self) -> float | None:
        """Mean of the per-sequence accuracies (each sequence weighs the same)."""
        scores = [s.accuracy for s in self.sequences if s.accuracy is not None]
        return sum(scores) / len(scores) if scores else None

    def subset(self, names: Sequence[str]) -> ClassAccuracy:
        """The same result restricted to the named sequences (for held-out reporting)."""
        wanted = set(names)
        return ClassAccuracy(
            [s for s in self.sequences if s.name in wanted],
            self.step,
            self.models_dir,
            self.motion,
            self.learned,
        )


def _video_path(root: Path, sequence: str) -> Path:
    """The sequence's video: ``Videos/<seq>.mp4`` (davis2016-train-more) or ``<seq>/video.mp4`` (clips)."""
    clip = root / sequence / "video.mp4"
    return clip if clip.is_file() else root / "Videos" / f"{sequence}.mp4"


def _clip_boxes(root: Path, sequence: str) -> list[tuple[int, tuple[float, ...] | None]]:
    """(frame index, box or None) per line of ``<seq>/gt.txt`` (``x1,y1,x2,y2``; ``nan`` = not in view)."""
    from .groundtruth import CORNER_BOX_FILE_NAME, read_box_file

    boxes = read_box_file(root / sequence / CORNER_BOX_FILE_NAME, corners=True)
    return [(i, None if box is None else tuple(float(v) for v in box)) for i, box in enumerate(boxes)]


def _annotated_frames(root: Path, sequence: str) -> list[tuple[Path | int, Path | tuple[float, ...] | None]]:
    """(image, annotation) pairs of a sequence, in frame order; InputError if the folder is missing.

    The image is a JPEG path (``JPEGImages/480p/<seq>/``, davis2016-train) or, where the sequence comes
    as a video (``Videos/<seq>.mp4``, davis2016-train-more; ``<seq>/video.mp4``, moving-camera-boxes),
    the frame index. The annotation is a mask path, or for a clip with ``<seq>/gt.txt`` the box (None
    where the target is out of view).
    """
    if (root / sequence / "gt.txt").is_file() and (root / sequence / "video.mp4").is_file():
        return list(_clip_boxes(root, sequence))
    ann_dir = root / "Annotations" / "480p" / sequence
    img_dir = root / "JPEGImages" / "480p" / sequence
    video = root / "Videos" / f"{sequence}.mp4"
    if not ann_dir.is_dir() or not (img_dir.is_dir() or video.is_file()):
        raise InputError(f"sequence {sequence}: {img_dir} (or {video}) or {ann_dir} does not exist")
    pairs: list[tuple[Path | int, Path | tuple[float, ...] | None]] = []
    for ann in sorted(ann_dir.glob("*.png")):
        if img_dir.is_dir():
            img = img_dir / f"{ann.stem}.jpg"
            if img.is_file():
                pairs.append((img, ann))
        elif ann.stem.isdecimal():  # (isdigit took '²' for a number; int() refused it)
            pairs.append((int(ann.stem), ann))
    return pairs


class _FrameReader:
    """Reads a sequence's frames by JPEG path or, for a video, by frame index (decoded once, in order)."""

    def __init__(self, root: Path, sequence: str, wanted: set[int]) -> None:
        self._frames: dict[int, np.ndarray] = {}
        video = _video_path(root, sequence)
        if not wanted or (root / "JPEGImages" / "480p" / sequence).is_dir():
            return
        cap = cv2.VideoCapture(str(video))
        index, last = 0, max(wanted)
        while index <= last:
            ok, frame = cap.read()
            if not ok:
                break
            if index in wanted:
                self._frames[index] = frame
            index += 1
        cap.release()

    def read(self, ref: Path | int) -> np.ndarray | None:
        if isinstance(ref, Path):
            return read_image_file(ref, cv2.IMREAD_COLOR)
        return self._frames.get(ref)


#: Working scale of the dense flow in :func:`ground_truth_motion` (half size: 427x240 for DAVIS 480p).
MOTION_FLOW_SCALE = 0.5


def ground_truth_motion(
    frame_bgr: np.ndarray, other_bgr: np.ndarray, mask: np.ndarray, forward: bool = True
) -> tuple[tuple[float, float], float]:
    """Own motion of a ground-truth object and the camera shift, as a detector would measure them.

    Dense Farneback flow from ``frame_bgr`` to ``other_bgr`` (the next frame, or the previous one with
    ``forward=False``) at :data:`MOTION_FLOW_SCALE`. The camera's motion is the median flow outside the
    mask's box grown by a quarter of its size on each side (the background); the object's own motion is
    the mean flow of the mask's pixels minus it, as the default detector reports the mean residual flow
    of its segmented pixels.

    Parameters
    ----------
    frame_bgr, other_bgr : ndarray
        The frame of the mask and a neighbouring frame of the same size.
    mask : ndarray
        Nonzero on the object in ``frame_bgr``.
    forward : bool
        False when ``other_bgr`` is the previous frame (the flow is then negated).

    Returns
    -------
    motion : tuple of float
        ``(dx, dy)`` own motion in source pixels per frame.
    camera_shift : float
        Length of the background's motion in source pixels per frame.
    """
    s = MOTION_FLOW_SCALE
    a, b = (
        cv2.resize(cv2.cvtColor(im, cv2.COLOR_BGR2GRAY), None, fx=s, fy=s, interpolation=cv2.INTER_AREA)
        for im in (frame_bgr, other_bgr)
    )
    flow = cv2.calcOpticalFlowFarneback(a, b, None, 0.5, 3, 15, 3, 5, 1.2, 0)
    if not forward:
        flow = -flow
    obj = cv2.resize((mask != 0).astype(np.uint8), (a.shape[1], a.shape[0]), interpolation=cv2.INTER_NEAREST)
    obj = obj.astype(bool)
    box = mask_bbox(obj)
    if box is None:
        return (0.0, 0.0), 0.0
    x1, y1, x2, y2 = (int(v) for v in box)
    gx, gy = (x2 - x1) // 4, (y2 - y1) // 4
    background = np.ones(obj.shape, bool)
    background[max(0, y1 - gy) : y2 + gy, max(0, x1 - gx) : x2 + gx] = False
    # With the object filling the frame there is no background left: take the camera as still.
    camera = np.median(flow[background], axis=0) if background.any() else np.zeros(2)
    own = (flow[obj].mean(axis=0) - camera) / s
    return (float(own[0]), float(own[1])), float(np.hypot(*camera)) / s


def default_recogniser_factory(
    models_dir: str | None, step: int = 1, learned: bool = True
) -> Callable[[], object]:
    """A factory of fresh recognisers that look at every frame afresh and do not smooth labels.

    Smoothing is off, and the scene and the object model run on every frame given, so that every
    scored frame is a decision of its own. The box shape over the track (``track_aspect``) covers the
    same stretch of video as in the pipeline: the default ``shape_window`` frames, of which the
    recogniser sees every ``step``-th. ``learned=False``: colour rules and case base alone.
    """
    from ..recognition.recogniser import Recogniser, RecogniserSettings

    window = max(1, round(RecogniserSettings.shape_window / max(step, 1)))
    settings = RecogniserSettings(
        models_dir=models_dir,
        scene_every_n_frames=1,
        smoothing_window=1,
        shape_window=window,
        use_object_model=learned,
        use_scene_model=False,
        object_every_n_frames=1,
        object_min_gap=1,
    )

    def make():
        return Recogniser(settings)

    return make


def evaluate_object_classes(
    root: str | Path | None = None,
    models_dir: str | Path | None = None,
    step: int = 5,
    sequences: Sequence[str] | None = None,
    recogniser_factory: Callable[[], object] | None = None,
    motion: bool = False,
    learned: bool = True,
) -> ClassAccuracy:
    """Label the ground-truth box of every ``step``-th frame and score it against ``labels.json``.

    Parameters
    ----------
    root : path, optional
        DAVIS folder with ``JPEGImages/480p`` (or ``Videos/<seq>.mp4``), ``Annotations/480p`` and
        ``labels.json``; default
        :func:`default_davis_root`.
    models_dir : path, optional
        Models folder whose FastestDet replaces the packaged one; None = the packaged one.
    step : int
        Score frames 0, step, 2*step, ... of each sequence.
    sequences : sequence of str, optional
        Sequences to score (default: all of ``labels.json``, in name order).
    recogniser_factory : callable, optional
        Returns a fresh object with ``recognise(frame, detections, camera)`` per sequence (default:
        :func:`default_recogniser_factory`).
    motion : bool
        Give each box the own motion and camera shift of :func:`ground_truth_motion` (flow to the next
        annotated frame, or from the previous one on the last), so that the motion cases can fire;
        False: no motion, as before.
    learned : bool
        Use the learned object model (False: colour rules and case base alone).

    Returns
    -------
    ClassAccuracy
    """
    if step < 1:
        raise InputError(f"step must be >= 1, got {step}")
    root = Path(root) if root is not None else default_davis_root()
    labels = load_labels(root / "labels.json")
    names = sorted(labels) if sequences is None else list(sequences)
    unknown = [n for n in names if n not in labels]
    if unknown:
        raise InputError(f"sequences not in {root / 'labels.json'}: {', '.join(unknown)}")
    models = str(models_dir) if models_dir is not None else None
    factory = recogniser_factory or default_recogniser_factory(models, step, learned)
    results = []
    for name in names:
        accept = tuple(sorted(labels[name]["accept"]))
        score = SequenceClassScore(name, accept)
        recogniser = factory()
        pairs = _annotated_frames(root, name)
        scored = range(0, len(pairs), step)
        needed = {j for i in scored for j in ((i - 1, i, i + 1) if motion else (i,)) if 0 <= j < len(pairs)}
        wanted = {pairs[j][0] for j in needed if isinstance(pairs[j][0], int)}
        reader = _FrameReader(root, name, wanted)  # type: ignore[arg-type]
        for index in scored:
            img_path, ann = pairs[index]
            frame = reader.read(img_path)
            if isinstance(ann, Path):
                mask = read_image_file(ann, cv2.IMREAD_GRAYSCALE)
                box = mask_bbox(mask) if mask is not None else None
            else:
                mask, box = None, ann
            if frame is None or (isinstance(ann, Path) and mask is None):
                raise InputError(f"cannot read {img_path} or {ann}")
            if box is None:  # the object is out of view in this frame: nothing to label
                continue
            if mask is None:  # a box annotation: its motion is that of the pixels in the box
                mask = np.zeros(frame.shape[:2], np.uint8)
                x1, y1, x2, y2 = (int(round(v)) for v in box)
                mask[max(y1, 0) : max(y2, 0), max(x1, 0) : max(x2, 0)] = 255
            own, camera = (0.0, 0.0), CameraMotion()
            if motion and len(pairs) > 1:
                forward = index + 1 < len(pairs)
                other_path = pairs[index + 1 if forward else index - 1][0]
                other = reader.read(other_path)
                if other is None or other.shape != frame.shape:
                    raise InputError(f"cannot read {other_path} or its size differs from {img_path}")
                own, shift = ground_truth_motion(frame, other, mask, forward)
                camera = CameraMotion(shift=shift)
            # The sequence's one annotated object is one track.
            detection = Detection(box=tuple(float(v) for v in box), motion=own, track_id=1)
            labelled, _ = recogniser.recognise(frame, [detection], camera)
            label = labelled[0].label
            score.frames += 1
            score.correct += label in accept
            score.predicted[label] = score.predicted.get(label, 0) + 1
        results.append(score)
    return ClassAccuracy(results, step, models, motion, learned)


def format_class_report(result: ClassAccuracy) -> str:
    """Per-sequence and overall accuracy as aligned text lines."""
    if not result.learned:
        source = "heuristics alone"
    else:
        source = f"FastestDet from {result.models_dir}" if result.models_dir else "packaged FastestDet"
    if result.motion:
        source += ", with ground-truth motion"
    lines = [f"object classes on ground-truth boxes, every {result.step}th frame, {source}"]
    for s in result.sequences:
        given = ", ".join(f"{k} {v}" for k, v in sorted(s.predicted.items(), key=lambda kv: -kv[1]))
        acc = "  n/a" if s.accuracy is None else f"{s.accuracy:5.3f}"
        lines.append(
            f"  {s.name:18s} {s.correct:3d}/{s.frames:<3d} {acc}  accept {'|'.join(s.accept)}  given {given}"
        )
    overall = "n/a" if result.accuracy is None else f"{result.accuracy:.3f}"
    mean = "n/a" if result.mean_sequence_accuracy is None else f"{result.mean_sequence_accuracy:.3f}"
    lines.append(f"  overall {result.correct}/{result.frames} = {overall}; mean per sequence {mean}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``python -m motionscope.evaluate.classes``."""
    parser = argparse.ArgumentParser(
        prog="python -m motionscope.evaluate.classes",
        description="Object-class accuracy of the recogniser on DAVIS ground-truth boxes.",
    )
    parser.add_argument(
        "--models", metavar="DIR", help="models folder whose FastestDet replaces the packaged one"
    )
    parser.add_argument(
        "--heuristics", action="store_true", help="colour rules and case base alone (no learned evidence)"
    )
    parser.add_argument(
        "--data",
        metavar="DIR",
        help="DAVIS folder, or clips with <clip>/video.mp4 and gt.txt (default: the shared DAVIS train)",
    )
    parser.add_argument("--step", type=int, default=5, help="score every Nth frame (default 5)")
    parser.add_argument("--sequences", metavar="A,B", help="comma-separated sequences (default: all)")
    parser.add_argument(
        "--motion",
        action="store_true",
        help="give each box the own motion measured with dense flow (default: no motion)",
    )
    args = parser.parse_args(argv)
    sequences = args.sequences.split(",") if args.sequences else None
    try:
        result = evaluate_object_classes(
            args.data, args.models, args.step, sequences, motion=args.motion, learned=not args.heuristics
        )
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(format_class_report(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
