"""Optional learned evidence for recognition (thesis 3.9.1 and 4.3: a trained network in place of colours).

The thesis retrained Inception with TensorFlow to recognise scene attributes (wall, ceiling, floor,
grass, road, ...). Here two small pretrained models play that role, both optional and only used when a
models folder is given:

* :class:`FastestDetector` -- FastestDet (COCO-80 objects, ONNX, run with ``cv2.dnn``), whose classes
  are mapped to person / vehicle / animal / other and matched to detection boxes
  (:func:`box_evidence`); the case base takes the result as ``learned_<label>`` features.
* :class:`AdeSceneParser` -- DeepLabv3 MobileNetV2 trained on ADE20K (tflite), whose 150 classes are
  mapped to the scene-part ids of :mod:`.scene`. It needs the ``ai-edge-litert`` package; without it
  :func:`load_scene_parser` raises a clear :class:`~motionscope.errors.InputError`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from importlib import resources
from importlib.resources.abc import Traversable
from pathlib import Path

import cv2
import numpy as np

from ..boxes import iou_and_inside
from ..errors import InputError, OptionError
from .colour import ColourThresholds
from .motion_cue import MOVING_LABELS
from .scene import CLASS_IDS, SceneRules

COCO_TO_LABEL: dict[str, str] = {
    "person": "person",
    **{n: "vehicle" for n in ("bicycle", "car", "motorbike", "aeroplane", "bus", "train", "truck", "boat")},
    **{
        n: "animal"
        for n in ("bird", "cat", "dog", "horse", "sheep", "cow", "elephant", "bear", "zebra", "giraffe")
    },
}

#: COCO classes seen almost only outdoors (road traffic and its furniture, farm and wild animals,
#: outdoor sports gear) or only indoors (furniture, appliances): what the learned detector finds in a
#: frame is evidence for its setting (:class:`ObjectSettingEvidence`). Classes found on both sides
#: (person, dog, cat, bird, bench, chair, bottle, clock, vase, potted plant, ...) are not evidence;
#: nor are those FastestDet calls often where they are not (clock and vase from above).
OUTDOOR_OBJECTS = frozenset(
    [
        *("bicycle", "car", "motorbike", "aeroplane", "bus", "train", "truck", "boat"),
        *("traffic light", "fire hydrant", "stop sign", "parking meter"),
        *("horse", "sheep", "cow", "elephant", "bear", "zebra", "giraffe"),
        *("kite", "skis", "snowboard", "surfboard"),
    ]
)
INDOOR_OBJECTS = frozenset(
    [
        *("sofa", "bed", "toilet", "tvmonitor", "laptop", "mouse", "remote", "keyboard", "book"),
        *("microwave", "oven", "toaster", "sink", "refrigerator"),
    ]
)


class ObjectSettingEvidence:
    """Outdoor evidence of a video from the objects the learned detector has found in it so far.

    Each confident box (score >= ``min_score``) of an :data:`OUTDOOR_OBJECTS` class counts for
    outdoors, of an :data:`INDOOR_OBJECTS` class for indoors; the evidence is
    ``weight * (outdoor - indoor) / (outdoor + indoor + prior)``: up to ``weight`` where many boxes
    agree, little after a few (``prior`` pseudo-boxes of no opinion). It is added to the running mean
    of the colour rules' outdoor evidence when the setting is decided
    (:meth:`~.scene.SequenceSetting.update`), whose threshold is 0.15 on a scale where most frames lie
    in [-0.5, 1]: the colours of a rhino's enclosure of rock and earth say indoors, 69 cows
    (FastestDet's name for it) say outdoors.

    Parameters
    ----------
    weight : float
    prior : float
    min_score : float
    """

    def __init__(self, weight: float = 0.5, prior: float = 5.0, min_score: float = 0.5) -> None:
        self.weight = weight
        self.prior = prior
        self.min_score = min_score
        self.reset()

    def reset(self) -> None:
        """Forget the boxes seen (a new video)."""
        self.outdoor = 0
        self.indoor = 0

    def observe(self, boxes) -> None:
        """Count one detector run's boxes (objects with ``coco_name`` and ``score``)."""
        for b in boxes:
            if b.score >= self.min_score:
                self.outdoor += b.coco_name in OUTDOOR_OBJECTS
                self.indoor += b.coco_name in INDOOR_OBJECTS

    @property
    def evidence(self) -> float:
        """The outdoor evidence of the objects so far (0 before any)."""
        return self.weight * (self.outdoor - self.indoor) / (self.outdoor + self.indoor + self.prior)


#: ADE20K class name (first word of labels.txt) -> scene-part name.
ADE_TO_PART: dict[str, str] = {
    "sky": "sky",
    "grass": "grass",
    "field": "grass",
    "tree": "tree",
    "plant": "tree",
    "palm": "tree",
    "road": "road",
    "path": "road",
    "dirt": "road",
    "runway": "road",
    "sidewalk": "pavement",
    "building": "building",
    "house": "building",
    "skyscraper": "building",
    "tower": "building",
    "hovel": "building",
    "bridge": "building",
    "water": "water",
    "sea": "water",
    "river": "water",
    "lake": "water",
    "pool": "water",
    "swimming": "water",
    "waterfall": "water",
    "fountain": "water",
    "mountain": "mountain",
    "hill": "mountain",
    "rock": "mountain",
    "person": "person",
    "car": "vehicle",
    "bus": "vehicle",
    "truck": "vehicle",
    "van": "vehicle",
    "boat": "vehicle",
    "ship": "vehicle",
    "bicycle": "vehicle",
    "minibike": "vehicle",
    "airplane": "vehicle",
    "animal": "animal",
    "wall": "wall",
    "ceiling": "ceiling",
    "floor": "floor",
    "rug": "floor",
    "stairs": "floor",
}

#: Outdoors the indoor-looking ADE classes are parts of the street: a "wall", "door", "windowpane",
#: "awning" or shop front ("trade name") belongs to a building, and a "floor", bare "earth", "sand"
#: or "land" is the ground one drives or walks on. Checked on every 6th scene-parts image (the even
#: half of the every-3rd subset): the ground truth under ADE "wall" is 54 % building, under "door"
#: 69 %, "awning" 81 %, "trade" 93 %; under "floor" 47 % road and 25 % pavement, under "earth" 81 %
#: road or pavement. ("fence" and "flower" are left as ``other``: 71 % and 86 % of their pixels are
#: labelled other, and neither is a building or a tree.)
ADE_OUTDOOR_OVERRIDES: dict[str, str] = {
    "wall": "building",
    "door": "building",
    "windowpane": "building",
    "awning": "building",
    "trade": "building",
    "floor": "road",
    "earth": "road",
    "sand": "road",
    "land": "road",
}

#: ADE20K classes that only occur indoors (evidence for the setting).
ADE_INDOOR = frozenset(
    "wall floor ceiling bed cabinet table curtain chair painting sofa shelf mirror rug armchair desk "
    "wardrobe lamp bathtub cushion bookcase book pillow toilet stove kitchen computer refrigerator "
    "fireplace counter sink television chandelier towel blanket".split()
)
ADE_OUTDOOR = frozenset(
    "building sky tree road grass sidewalk earth mountain plant car water house sea field fence rock "
    "sand skyscraper path runway river bridge hill palm bus truck tower dirt land boat ship lake".split()
)


@dataclass(frozen=True)
class LearnedBox:
    """One object found by the learned detector (frame pixels)."""

    box: tuple[float, float, float, float]
    coco_name: str
    label: str
    score: float


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def decode_fastestdet(
    output: np.ndarray,
    frame_size: tuple[int, int],
    names: list[str],
    threshold: float = 0.3,
    nms_threshold: float = 0.45,
) -> list[LearnedBox]:
    """Decode a FastestDet ``1x85xGxG`` output into boxes, as the upstream runtime example does.

    Channel 0 is the objectness and channels 5.. the class scores; the exported model has already
    applied a sigmoid and a softmax to them (measured: values in [0, 1], classes summing to 1), so they
    are used as they are. The score is ``obj**0.6 * cls**0.4``; box centre offsets go through tanh and
    sizes through a sigmoid, relative to the grid; then non-maximum suppression per class.
    """
    fmap = np.asarray(output, np.float32).reshape(output.shape[-3], output.shape[-2], output.shape[-1])
    _, gh, gw = fmap.shape
    obj = fmap[0]
    cls = fmap[5:]
    cls_idx = cls.argmax(axis=0)
    cls_score = cls.max(axis=0)
    score = np.power(np.clip(obj, 0, 1), 0.6) * np.power(np.clip(cls_score, 0, 1), 0.4)
    ys, xs = np.nonzero(score > threshold)
    if ys.size == 0:
        return []
    width, height = frame_size
    cx = (xs + np.tanh(fmap[1, ys, xs])) / gw
    cy = (ys + np.tanh(fmap[2, ys, xs])) / gh
    bw = _sigmoid(fmap[3, ys, xs])
    bh = _sigmoid(fmap[4, ys, xs])
    x1, y1 = (cx - bw / 2) * width, (cy - bh / 2) * height
    boxes_xywh = np.stack([x1, y1, bw * width, bh * height], axis=1)
    scores = score[ys, xs]
    labels = cls_idx[ys, xs]
    out: list[LearnedBox] = []
    for c in np.unique(labels):
        sel = np.flatnonzero(labels == c)
        keep = cv2.dnn.NMSBoxes(boxes_xywh[sel].tolist(), scores[sel].tolist(), threshold, nms_threshold)
        for k in np.asarray(keep).ravel():
            i = sel[int(k)]
            x, y, w, h = boxes_xywh[i]
            name = names[int(c)] if int(c) < len(names) else str(int(c))
            out.append(
                LearnedBox(
                    (float(max(x, 0)), float(max(y, 0)), float(min(x + w, width)), float(min(y + h, height))),
                    name,
                    COCO_TO_LABEL.get(name, "other"),
                    float(scores[i]),
                )
            )
    out.sort(key=lambda b: -b.score)
    return out


#: Runtimes :class:`FastestDetector` can run the network with.
RUNTIMES = ("onnxruntime", "opencv")


def packaged_fastestdet() -> Traversable:
    """The FastestDet folder shipped inside the package (``FastestDet.onnx``, ``coco.names``, ``LICENSE.md``)."""
    return resources.files("motionscope").joinpath("data", "fastestdet")


class FastestDetector:
    """FastestDet COCO detector (input 352x352 BGR in [0, 1]; output 1x85x22x22).

    Parameters
    ----------
    model_dir : path, optional
        Folder with ``FastestDet.onnx`` and ``coco.names``; default the copy shipped in the package
        (:func:`packaged_fastestdet`), so nothing needs downloading.
    threshold : float
        Score threshold of :func:`decode_fastestdet`.
    runtime : {"onnxruntime", "opencv"}
        ``onnxruntime`` (default: 8 ms a forward on one thread here, against 28-74 ms with OpenCV 4.14's
        ``cv2.dnn``, same frames, same run; README) or ``cv2.dnn`` (needs nothing beyond OpenCV).
    threads : int, optional
        onnxruntime intra-op threads (None or 0: onnxruntime's default, all cores).
    """

    input_size = 352

    def __init__(
        self,
        model_dir: str | Path | None = None,
        threshold: float = 0.3,
        runtime: str = "onnxruntime",
        threads: int | None = None,
    ) -> None:
        if runtime not in RUNTIMES:
            raise InputError(f"unknown FastestDet runtime {runtime!r}; choose one of: {', '.join(RUNTIMES)}")
        folder = packaged_fastestdet() if model_dir is None else Path(model_dir)
        onnx = folder.joinpath("FastestDet.onnx")
        names = folder.joinpath("coco.names")
        if not onnx.is_file() or not names.is_file():
            raise InputError(f"{folder}: FastestDet.onnx and coco.names are needed for FastestDet")
        model = onnx.read_bytes()
        self.runtime = runtime
        self.source = str(folder)
        self.names = [n.strip() for n in names.read_text(encoding="utf-8").splitlines() if n.strip()]
        self.threshold = threshold
        if runtime == "onnxruntime":
            try:
                import onnxruntime
            except ImportError:
                raise InputError(
                    "FastestDet's onnxruntime runtime needs the onnxruntime package "
                    "(pip install onnxruntime), or --set object_runtime=opencv"
                ) from None
            options = onnxruntime.SessionOptions()
            if threads:
                options.intra_op_num_threads = int(threads)
                options.inter_op_num_threads = 1
            try:
                self.session = onnxruntime.InferenceSession(
                    model, options, providers=["CPUExecutionProvider"]
                )
            except Exception as exc:  # onnxruntime raises its own exception types
                raise InputError(f"cannot load {onnx}: {str(exc).strip().splitlines()[-1]}") from None
            self._input = self.session.get_inputs()[0].name
            channels = self.session.get_outputs()[0].shape[1]
            if isinstance(channels, int) and channels - 5 != len(self.names):
                # (a short list mislabelled every class past its end without a word)
                raise InputError(
                    f"{names}: {len(self.names)} class names, but the model scores {channels - 5} classes"
                )
        else:
            try:
                self.net = cv2.dnn.readNetFromONNX(np.frombuffer(model, np.uint8))
            except cv2.error as exc:
                raise InputError(f"cannot load {onnx}: {str(exc).strip().splitlines()[-1]}") from None

    def forward(self, bgr: np.ndarray) -> np.ndarray:
        """The raw ``1x85x22x22`` output for a BGR uint8 frame (squashed to the square input)."""
        size = (self.input_size, self.input_size)
        # What cv2.dnn.blobFromImage(bgr, 1 / 255, size) gives, bit for bit, in a sixth of its time
        # (0.3 against 1.8 ms for an 854x480 frame, one thread).
        squashed = cv2.resize(bgr, size, interpolation=cv2.INTER_LINEAR)
        blob = squashed.transpose(2, 0, 1)[None].astype(np.float32, order="C") * np.float32(1.0 / 255.0)
        if self.runtime == "onnxruntime":
            return self.session.run(None, {self._input: blob})[0]
        self.net.setInput(blob)
        return self.net.forward()

    def detect(self, bgr: np.ndarray) -> list[LearnedBox]:
        """Objects in a BGR uint8 frame, in its pixels, best first."""
        out = self.forward(bgr)
        return decode_fastestdet(out[0], (bgr.shape[1], bgr.shape[0]), self.names, self.threshold)


def box_evidence(box, learned: list[LearnedBox], min_relative_area: float = 0.08) -> dict[str, float]:
    """Score per label for a detection box from the learned boxes that overlap it.

    A learned box supports its label with ``score * coverage * sqrt(size ratio)``: coverage is the
    share of the learned box inside the detection box, and the size ratio (learned area over detection
    area, capped at 1) favours a learned box that explains the whole detection over a small part of it
    (a rider's torso inside a horse-and-rider box, a spurious small hit). Boxes smaller than
    ``min_relative_area`` of the detection are ignored. Returns the best support per label.
    """
    x1, y1, x2, y2 = box
    area = max((x2 - x1) * (y2 - y1), 1e-6)
    evidence = {"person": 0.0, "vehicle": 0.0, "animal": 0.0, "other": 0.0}
    for lb in learned:
        bx1, by1, bx2, by2 = lb.box
        barea = max((bx2 - bx1) * (by2 - by1), 1e-6)
        inter = max(0.0, min(x2, bx2) - max(x1, bx1)) * max(0.0, min(y2, by2) - max(y1, by1))
        if barea < min_relative_area * area or inter <= 0:
            continue
        support = lb.score * (inter / barea) * min(1.0, barea / area) ** 0.5
        evidence[lb.label] = max(evidence[lb.label], support)
    return evidence


def learned_extent(
    box, learned: list[LearnedBox], agree_iou: float = 0.3, inside: float = 0.85, min_score: float = 0.4
):
    """The learned box that holds a motion box: the object the motion evidence found part of.

    Motion evidence covers only the part of an object that moves against the camera model clearly
    enough: the textured flank of a slowly walking rhino or bear, a child's legs on a swing, not the
    smooth back or the head held still. The detector sees the whole object. The learned box of a
    moving class (score at least ``min_score``) that agrees best with the motion box (the highest IoU,
    at least ``agree_iou``) is the object the motion found; where it holds the motion box (at least
    ``inside`` of the motion box lies in it) it is that object's extent, else there is none. (A
    learned box inside the motion box is not an extent: it is more often a part, a rider or a torso,
    than the object. Nor is a looser box around the best one: the detector's duplicates that its
    suppression let through, a skater's box 2.3x as wide as her own, are not the object.)

    Parameters
    ----------
    box : (x1, y1, x2, y2)
        A motion box (frame pixels).
    learned : list of LearnedBox
        Boxes of a detector run that looked at it (frame pixels).
    agree_iou, inside, min_score : float

    Returns
    -------
    (x1, y1, x2, y2) or None
    """
    best, best_iou = None, agree_iou
    for lb in learned:
        if lb.label not in MOVING_LABELS or lb.score < min_score:
            continue
        iou, _ = iou_and_inside(lb.box, box)
        if iou >= best_iou:
            best, best_iou = lb.box, iou
    if best is None or iou_and_inside(box, best)[1] < inside:
        return None
    return tuple(float(v) for v in best)


def object_crop(
    frame_size: tuple[int, int], box, context: float = 1.5, min_side: int = 64
) -> tuple[int, int, int, int]:
    """The square window around ``box`` that the object detector looks at, in frame pixels.

    The window is ``context`` times the box's longer side (at least ``min_side``), centred on the box
    and shifted, not shrunk, to stay inside the frame where it fits. A square keeps the object's
    aspect ratio through the detector's square input (a whole 16:9 frame squashed into it makes
    people broad enough to pass for dogs), and a small object fills the input instead of a few cells
    of its 22x22 grid.

    Parameters
    ----------
    frame_size : (width, height)
    box : (x1, y1, x2, y2)
    context, min_side : float, int

    Returns
    -------
    (x1, y1, x2, y2) : int
        Integer window inside the frame.
    """
    width, height = frame_size
    x1, y1, x2, y2 = box
    side = max(max(x2 - x1, y2 - y1) * context, min_side)
    side_x, side_y = min(side, width), min(side, height)
    cx, cy = (x1 + x2) / 2, (y1 + y2) / 2
    left = min(max(cx - side_x / 2, 0.0), width - side_x)
    top = min(max(cy - side_y / 2, 0.0), height - side_y)
    return int(round(left)), int(round(top)), int(round(left + side_x)), int(round(top + side_y))


def crop_fits(frame_size: tuple[int, int], box, context: float = 1.5, min_side: int = 64) -> bool:
    """Whether :func:`object_crop`'s square window around ``box`` fits inside the frame uncut."""
    x1, y1, x2, y2 = box
    return max(max(x2 - x1, y2 - y1) * context, min_side) <= min(frame_size)


def resolved_in_frame(
    frame_size: tuple[int, int], box, input_size: int = 352, min_input_px: float = 32.0
) -> bool:
    """Whether ``box`` keeps a shorter side of ``min_input_px`` (two 16 px cells of FastestDet's grid)
    when the whole frame is squashed into the detector's ``input_size`` square.

    The squash shrinks a 16:9 frame's width 1.8 times more than its height, so a small upright object
    comes out thin (a cyclist 52 px wide in a 640x360 frame: 29 px) and its class is often wrong.
    """
    width, height = frame_size
    x1, y1, x2, y2 = box
    return min((x2 - x1) * input_size / width, (y2 - y1) * input_size / height) >= min_input_px


def _shape_iou(a, b) -> float:
    """IoU of two boxes moved onto one centre: whether they have the same extent, wherever they are."""
    wa, ha, wb, hb = a[2] - a[0], a[3] - a[1], b[2] - b[0], b[3] - b[1]
    inter = min(wa, wb) * min(ha, hb)
    return inter / max(wa * ha + wb * hb - inter, 1e-9)


def shift_boxes(boxes: list[LearnedBox], dx: float, dy: float) -> list[LearnedBox]:
    """``boxes`` moved by ``(dx, dy)`` (crop pixels -> frame pixels)."""
    return [
        LearnedBox(
            (b.box[0] + dx, b.box[1] + dy, b.box[2] + dx, b.box[3] + dy), b.coco_name, b.label, b.score
        )
        for b in boxes
    ]


def detect_in_mosaic(model, frame_bgr: np.ndarray, windows) -> list[LearnedBox]:
    """Run ``model`` once on a 2x2 mosaic of up to four ``windows`` of ``frame_bgr``; boxes in frame px.

    Each window (``(x1, y1, x2, y2)``, e.g. :func:`object_crop`'s square) is resized into one quarter
    of the detector's square input, so four tracks get a look for the cost of one forward (a 64 px
    window is still enlarged 2.75 times). A box is given to the tile holding its centre, clipped to
    that tile and mapped back into the frame.
    """
    side = int(getattr(model, "input_size", 352))
    tile = side // 2
    mosaic = np.zeros((side, side, 3), np.uint8)
    for k, (x1, y1, x2, y2) in enumerate(windows[:4]):
        ty, tx = divmod(k, 2)
        mosaic[ty * tile : (ty + 1) * tile, tx * tile : (tx + 1) * tile] = cv2.resize(
            frame_bgr[y1:y2, x1:x2], (tile, tile), interpolation=cv2.INTER_LINEAR
        )
    out = []
    for b in model.detect(mosaic):
        bx1, by1, bx2, by2 = b.box
        tx, ty = int((bx1 + bx2) / 2 // tile), int((by1 + by2) / 2 // tile)
        k = ty * 2 + tx
        if not (0 <= tx < 2 and 0 <= ty < 2) or k >= len(windows):
            continue
        x1, y1, x2, y2 = windows[k]
        fx, fy = (x2 - x1) / tile, (y2 - y1) / tile
        ox, oy = tx * tile, ty * tile
        # clipped to the tile, then from tile pixels to frame pixels
        box = (
            x1 + min(max(bx1 - ox, 0.0), tile) * fx,
            y1 + min(max(by1 - oy, 0.0), tile) * fy,
            x1 + min(max(bx2 - ox, 0.0), tile) * fx,
            y1 + min(max(by2 - oy, 0.0), tile) * fy,
        )
        out.append(LearnedBox(box, b.coco_name, b.label, b.score))
    return out


class TrackObjectEvidence:
    """Which track the object detector looks at next, and each track's learned evidence in between.

    A forward of FastestDet costs about one DIS ULTRAFAST flow (8 ms here), far too much for every
    frame, and an object's class does not change from frame to frame. So the detector runs at most
    once every ``min_gap`` frames, which bounds its amortised cost at one forward per ``min_gap``
    frames whatever the tracker does. A run looks at the tracks :meth:`due` a look, through their
    square crops (:func:`object_crop`; up to four in one forward, :func:`detect_in_mosaic`): first
    those without evidence of their own (new, without a track id, or whose box changed its extent:
    the IoU of the two boxes on one centre below ``same_box_iou``, as when two tracks merge; a box
    that only moved keeps its evidence), the one waiting longest first; then those whose evidence is
    ``every_n_frames`` old, the oldest first. A whole-frame run counts only for the tracks it
    resolves (:meth:`update`). A track's evidence is the mean of its :func:`box_evidence` over its last
    ``history`` runs, so one missed forward (motion blur, a partly hidden object) does not flip a
    label; a detection without evidence of its own is matched against the boxes of the last run.

    Parameters
    ----------
    every_n_frames : int
        Refresh stride of a track's evidence (frames).
    min_gap : int
        Fewest frames between two runs.
    history : int
        Runs averaged per track.
    same_box_iou : float
        A track's box whose extent overlaps that of the box of its last run (both on one centre) less
        than this has no evidence of its own.
    forget_after : int
        Frames after which a track no longer seen is forgotten.
    extend : (agree_iou, inside, min_score), optional
        Given, each look also measures the track's learned extent (:func:`learned_extent` with these
        limits), which :meth:`extended_box` carries to the frames between looks.
    """

    def __init__(
        self,
        every_n_frames: int = 8,
        min_gap: int = 4,
        history: int = 3,
        same_box_iou: float = 0.5,
        forget_after: int = 60,
        extend: tuple[float, float, float] | None = None,
    ):
        self.extend = extend
        self.every_n_frames = max(int(every_n_frames), 1)
        self.min_gap = max(int(min_gap), 1)
        self.history = max(int(history), 1)
        self.same_box_iou = same_box_iou
        self.forget_after = forget_after
        self.reset()

    def reset(self) -> None:
        """Forget every track and the last run (between sources)."""
        self._tracks: dict[int, list[dict[str, float]]] = {}
        self._run_box: dict[int, tuple[float, float, float, float]] = {}
        self._run_frame: dict[int, int] = {}
        self._run_count: dict[int, int] = {}
        self._seen: dict[int, int] = {}
        self._extent: dict[int, tuple[float, float, float, float] | None] = {}
        self._last_run: int | None = None
        self._last_boxes: list[LearnedBox] | None = None

    def _stale(self, detection) -> bool:
        """Whether the detection has no evidence of its own: no track, a new track, or a changed box."""
        track = detection.track_id
        if track is None or track not in self._tracks:
            return True
        return _shape_iou(detection.box, self._run_box[track]) < self.same_box_iou

    def choose(self, frame_number: int, detections, frame_size: tuple[int, int] | None = None):
        """The detection to run the detector on in this frame (numbered from 0), or None: the first
        of :meth:`due`."""
        due = self.due(frame_number, detections, frame_size)
        return due[0] if due else None

    def due(self, frame_number: int, detections, frame_size: tuple[int, int] | None = None) -> list:
        """The detections that want a look in this frame, the most pressing first (none within
        ``min_gap`` frames of the last run).

        First those without evidence of their own, the one waiting longest first (of those never
        looked at, with the ``frame_size``, those a whole-frame run does not resolve,
        :func:`resolved_in_frame`, then the largest); then those whose evidence is ``every_n_frames``
        old, the oldest first.
        """
        if self._last_run is not None and frame_number - self._last_run < self.min_gap:
            return []

        def waiting(d):
            resolved = frame_size is not None and resolved_in_frame(frame_size, d.box)
            return (self._run_frame.get(d.track_id, -1), resolved, -d.width * d.height)

        stale, ages = [], []
        for i, d in enumerate(detections):
            if self._stale(d):
                stale.append(d)
            elif frame_number - self._run_frame[d.track_id] >= self.every_n_frames:
                ages.append((frame_number - self._run_frame[d.track_id], i))
        return sorted(stale, key=waiting) + [detections[i] for _, i in sorted(ages, reverse=True)]

    def update(
        self,
        frame_number: int,
        detections,
        learned: list[LearnedBox],
        frame_size: tuple[int, int] | None = None,
    ) -> None:
        """Record a run that looked at ``detections`` (the chosen one, or all in a whole-frame run).

        ``learned`` are the boxes found, in frame pixels. ``frame_size`` marks a whole-frame run: it
        counts only for the detections it resolves (:func:`resolved_in_frame`) or whose crop does not
        fit in the frame (so no crop look can do better). Squashed with the whole frame into the
        square input, a smaller object is less than two cells of the grid across, and its class there is
        often wrong (a car seen from a drone: person 0.50, vehicle 0.48; on its crop, vehicle 0.83).
        """
        self._last_run = frame_number
        self._last_boxes = learned
        if frame_size is not None:
            detections = [
                d
                for d in detections
                if resolved_in_frame(frame_size, d.box) or not crop_fits(frame_size, d.box)
            ]
        for detection in detections:
            track = detection.track_id
            if track is None:
                continue
            runs = self._tracks.setdefault(track, [])
            if track in self._run_box and _shape_iou(detection.box, self._run_box[track]) < self.same_box_iou:
                runs.clear()  # a different object under the same id: the old evidence is not this one's
            runs.append(box_evidence(detection.box, learned))
            del runs[: -self.history]
            if self.extend:
                self._extent[track] = learned_extent(detection.box, learned, *self.extend)
            self._run_box[track] = tuple(detection.box)
            self._run_frame[track] = frame_number
            self._run_count[track] = self._run_count.get(track, 0) + 1

    def extended_box(self, detection, frame_size: tuple[int, int]):
        """The detection's box grown to its track's learned extent, or None where it has none.

        The extent (:func:`learned_extent`) is measured at the track's looks and carried between
        them with the motion box's centre: the box reported is the union of the motion box and the
        extent moved as far as the motion box's centre has moved since the look.
        """
        track = detection.track_id
        extent = self._extent.get(track) if track is not None else None
        if extent is None or self._stale(detection):
            return None
        then = self._run_box[track]
        x1, y1, x2, y2 = detection.box
        dx = (x1 + x2 - then[0] - then[2]) / 2
        dy = (y1 + y2 - then[1] - then[3]) / 2
        w, h = frame_size
        return (
            max(min(x1, extent[0] + dx), 0.0),
            max(min(y1, extent[1] + dy), 0.0),
            min(max(x2, extent[2] + dx), float(w)),
            min(max(y2, extent[3] + dy), float(h)),
        )

    def runs(self, detection) -> int:
        """How many runs have looked at this detection's track (0 for a new or untracked one)."""
        return 0 if self._stale(detection) else self._run_count.get(detection.track_id, 0)

    def evidence(self, frame_number: int, detection) -> dict[str, float] | None:
        """The learned evidence for one detection (None before the detector first ran).

        The track's own (:meth:`own_evidence`), else the detection's box matched against the boxes of
        the last run.
        """
        own = self.own_evidence(frame_number, detection)
        if own is not None:
            return own
        if self._last_boxes is None:
            return None
        return box_evidence(detection.box, self._last_boxes)

    def own_evidence(self, frame_number: int, detection) -> dict[str, float] | None:
        """The mean evidence of the runs that looked at this detection's track (None if it has none)."""
        track = detection.track_id
        if track is None:
            return None
        self._seen[track] = frame_number
        if frame_number % 32 == 0:  # forget tracks gone for a while (bounded memory on live streams)
            for old in [t for t, f in self._seen.items() if frame_number - f > self.forget_after]:
                tables = (
                    self._seen,
                    self._tracks,
                    self._run_box,
                    self._run_frame,
                    self._run_count,
                    self._extent,
                )
                for table in tables:
                    table.pop(old, None)
        runs = self._tracks.get(track)
        if not runs or self._stale(detection):
            return None
        return {k: sum(r[k] for r in runs) / len(runs) for k in runs[0]}


@dataclass(frozen=True)
class SceneFusion:
    """Limits of the combination of the scene model with the colour rules' image measures.

    The model reads the sky seen through a tree crown as sky; the scene-parts ground truth (and the
    thesis's notion of a tree as one part of the scene) counts the whole crown as tree. Open sky is
    smooth, while a crown against the sky is full of leaf edges, so model sky that is textured, where
    the model itself gives tree some probability, is tree (:func:`textured_sky_to_tree`).

    ``sky_tree_texture`` is in :func:`~motionscope.recognition.scene.texture_map` units at the colour
    rules' working width (160 px); ``sky_tree_min_probability`` is the model's summed softmax
    probability of the ADE classes that map to tree. Both were chosen on the even-numbered
    scene-parts images (docs/recognition.md).
    """

    sky_tree_texture: float = 14.0
    sky_tree_min_probability: float = 0.05


class AdeSceneParser:
    """DeepLabv3-MobileNetV2 ADE20K scene parser (``ai-edge-litert``), mapped to scene-part ids.

    The frame is scaled to fit 513 px on its long side with its aspect ratio kept, and the rest of the
    square input is padded with mid-gray (0 after the model's [-1, 1] scaling). Squashing a 4:3 frame
    into the square input instead cost 0.05 mean IoU on the scene-parts images (docs/recognition.md).
    The 150 classes are mapped with :data:`ADE_TO_PART`, and, when the scene is judged outdoors, with
    :data:`ADE_OUTDOOR_OVERRIDES` on top; small sky blobs inside tree crowns become tree
    (:func:`sky_holes_to_tree`). With ``fusion`` (default :class:`SceneFusion`) the map is combined
    with the colour rules' texture: textured model sky where the model gives tree some probability
    becomes tree (:func:`textured_sky_to_tree`); ``fusion=None`` keeps the model's own map.
    """

    input_size = 513

    def __init__(
        self, model_dir: str | Path, num_threads: int = 1, fusion: SceneFusion | None = SceneFusion()
    ) -> None:
        model_dir = Path(model_dir)
        self.fusion = fusion
        model = model_dir / "deeplabv3_mobilenetv2_ade20k.tflite"
        labels = model_dir / "labels.txt"
        if not model.is_file() or not labels.is_file():
            raise InputError(f"{model_dir}: deeplabv3_mobilenetv2_ade20k.tflite and labels.txt are needed")
        try:
            from ai_edge_litert.interpreter import Interpreter
        except ImportError:
            raise InputError(
                "the ADE20K scene model needs the optional package ai-edge-litert (pip install ai-edge-litert)"
            ) from None
        self.interpreter = Interpreter(model_path=str(model), num_threads=num_threads)
        self.interpreter.allocate_tensors()
        self._in = self.interpreter.get_input_details()[0]["index"]
        self._out = self.interpreter.get_output_details()[0]["index"]
        names = ["other"]
        for line in labels.read_text(encoding="utf-8").splitlines():
            parts = line.split()
            if len(parts) >= 2:
                names.append(parts[1].lower())
        self.ade_names = names
        self.lut = ade_lookup_table(names, ADE_TO_PART)
        self.outdoor_lut = ade_lookup_table(names, {**ADE_TO_PART, **ADE_OUTDOOR_OVERRIDES})
        self.indoor_ids = np.array([k for k, n in enumerate(names) if n in ADE_INDOOR])
        self.outdoor_ids = np.array([k for k, n in enumerate(names) if n in ADE_OUTDOOR])

    def logits(self, bgr: np.ndarray) -> np.ndarray:
        """The model's 151 class logits per pixel at model resolution, aspect ratio of ``bgr`` kept."""
        h, w = bgr.shape[:2]
        scale = self.input_size / max(h, w)
        nh, nw = max(1, round(h * scale)), max(1, round(w * scale))
        x = np.zeros((1, self.input_size, self.input_size, 3), np.float32)
        rgb = cv2.cvtColor(cv2.resize(bgr, (nw, nh), interpolation=cv2.INTER_LINEAR), cv2.COLOR_BGR2RGB)
        x[0, :nh, :nw] = rgb.astype(np.float32) / 127.5 - 1.0
        self.interpreter.set_tensor(self._in, x)
        self.interpreter.invoke()
        return self.interpreter.get_tensor(self._out)[0, :nh, :nw]

    def classes(self, bgr: np.ndarray) -> np.ndarray:
        """ADE20K class index (0-150) per pixel at model resolution, aspect ratio of ``bgr`` kept."""
        return self.logits(bgr).argmax(axis=-1).astype(np.uint8)

    def setting(self, ade: np.ndarray) -> tuple[str, float]:
        """Indoor/outdoor and a confidence from the pixel areas of indoor-only and outdoor-only classes."""
        counts = np.bincount(ade.ravel(), minlength=len(self.ade_names))
        indoor = float(counts[self.indoor_ids].sum()) if self.indoor_ids.size else 0.0
        outdoor = float(counts[self.outdoor_ids].sum()) if self.outdoor_ids.size else 0.0
        total = max(indoor + outdoor, 1.0)
        setting = "indoor" if indoor > outdoor else "outdoor"
        return setting, float(max(max(indoor, outdoor) / total, 0.5))

    def parse(
        self, bgr: np.ndarray, thresholds: ColourThresholds | None = None, rules: SceneRules | None = None
    ) -> tuple[np.ndarray, str, float]:
        """Scene-part map at the frame's size, and the setting with a confidence.

        ``thresholds`` and ``rules`` are those of the colour rules this combines with (the packaged
        ones when not given).

        The ambiguous classes (wall, floor, ...) are mapped by the model's own setting (class areas).
        The setting reported is indoor when either the class areas or the colour rules
        (:func:`~motionscope.recognition.scene.recognise_scene`, a few ms) say indoor: on the scene-parts
        images the model misses bookshelves (seen as "building" and "box") and the colour rules miss
        faces in front of coloured walls, while both rarely call an outdoor image indoor.
        """
        from .scene import recognise_scene

        h, w = bgr.shape[:2]
        logits = self.logits(bgr)
        ade = logits.argmax(axis=-1).astype(np.uint8)
        model_setting, model_confidence = self.setting(ade)
        lut = self.outdoor_lut if model_setting == "outdoor" else self.lut
        part_map = sky_holes_to_tree(lut[ade])
        colour = recognise_scene(bgr, thresholds, rules, full_size_map=False, all_colours=False)
        setting, confidence = combine_settings(
            (model_setting, model_confidence), (colour.setting, colour.setting_confidence)
        )
        part_map = cv2.resize(part_map, (w, h), interpolation=cv2.INTER_NEAREST)
        if self.fusion is not None:
            tree = part_probability(logits, lut, CLASS_IDS["tree"], (h, w))
            part_map = textured_sky_to_tree(part_map, colour.texture, tree, self.fusion)
        return part_map, setting, confidence


def part_probability(logits: np.ndarray, lut: np.ndarray, part_id: int, shape: tuple[int, int]) -> np.ndarray:
    """Model probability of one scene part (softmax summed over its ADE classes) at ``shape`` = (H, W).

    The model's output is its own 129x129 map scaled up 4x (align-corners bilinear), so every 4th
    row and column holds the network's logits themselves: the softmax runs on those (1/16 of the
    work) and the probability is scaled to the frame with linear interpolation.
    """
    grid = logits[::4, ::4].astype(np.float32)
    e = np.exp(grid - grid.max(axis=-1, keepdims=True))
    prob = e[..., lut == part_id].sum(axis=-1) / e.sum(axis=-1)
    return cv2.resize(prob.astype(np.float32), (shape[1], shape[0]), interpolation=cv2.INTER_LINEAR)


def textured_sky_to_tree(
    part_map: np.ndarray, texture: np.ndarray, tree_probability: np.ndarray, fusion: SceneFusion | None = None
) -> np.ndarray:
    """Relabel ``sky`` pixels that are textured and where the model gives tree some probability as tree.

    Parameters
    ----------
    part_map : ndarray
        ``(H, W)`` uint8 scene-part ids from the model.
    texture : ndarray
        The colour rules' texture measure (:func:`~motionscope.recognition.scene.texture_map`) at any size;
        it is scaled to ``(H, W)`` linearly.
    tree_probability : ndarray
        ``(H, W)`` model probability of tree (:func:`part_probability`).
    fusion : SceneFusion, optional
        The two limits (defaults documented on :class:`SceneFusion`).

    Returns
    -------
    ndarray
        A copy of ``part_map`` with those pixels set to tree.
    """
    fusion = fusion or SceneFusion()
    h, w = part_map.shape
    if texture.shape != (h, w):
        texture = cv2.resize(texture.astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    move = (
        (part_map == CLASS_IDS["sky"])
        & (texture > fusion.sky_tree_texture)
        & (tree_probability > fusion.sky_tree_min_probability)
    )
    out = part_map.copy()
    out[move] = CLASS_IDS["tree"]
    return out


def combine_settings(*votes: tuple[str, float]) -> tuple[str, float]:
    """Indoor when any vote says indoor; the confidence is the mean over the votes that agree with it."""
    setting = "indoor" if any(s == "indoor" for s, _ in votes) else "outdoor"
    agreeing = [c for s, c in votes if s == setting]
    return setting, float(sum(agreeing) / len(agreeing))


def ade_lookup_table(ade_names: list[str], mapping: dict[str, str]) -> np.ndarray:
    """uint8 table: ADE class index -> scene-part id (unmapped classes -> ``other``, index 0 -> 0)."""
    return np.array(
        [CLASS_IDS.get(mapping.get(n, ""), CLASS_IDS["other"] if k else 0) for k, n in enumerate(ade_names)],
        np.uint8,
    )


def sky_holes_to_tree(part_map: np.ndarray, max_area: float = 0.02) -> np.ndarray:
    """Relabel small ``sky`` blobs below the top edge and mostly ringed by ``tree`` as tree.

    The scene model labels the sky seen through a canopy as sky; the scene-parts ground truth (and the
    thesis's notion of a tree as one part of the scene) counts the whole crown as tree. ``max_area`` is
    a share of the image.
    """
    h, w = part_map.shape
    sky = (part_map == CLASS_IDS["sky"]).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(sky, connectivity=8)
    out = part_map.copy()
    tree = CLASS_IDS["tree"]
    kernel = np.ones((5, 5), np.uint8)
    for k in range(1, n):
        x, y, bw, bh, area = stats[k]
        if area >= max_area * h * w or y <= 0.02 * h:
            continue
        # Look only at the blob's neighbourhood (a padded box), not the whole map.
        y0, y1, x0, x1 = max(y - 3, 0), min(y + bh + 3, h), max(x - 3, 0), min(x + bw + 3, w)
        blob = labels[y0:y1, x0:x1] == k
        ring = (cv2.dilate(blob.astype(np.uint8), kernel) > 0) & ~blob
        if ring.any() and (part_map[y0:y1, x0:x1][ring] == tree).mean() > 0.5:
            out[y0:y1, x0:x1][blob] = tree
    return out


def check_models_folder(models_dir: str | Path | None) -> None:
    """Raise :class:`~motionscope.errors.InputError` when a models folder is given but is not one
    (:class:`~motionscope.errors.OptionError` when what is given is no path, or an empty one)."""
    if models_dir is not None and (not isinstance(models_dir, (str, os.PathLike)) or not str(models_dir)):
        # (a number raised TypeError from pathlib; "" was taken for the current folder)
        raise OptionError(f"the models folder must be a folder's path, got {models_dir!r}")
    if models_dir is not None and not Path(models_dir).is_dir():
        what = "is a file, not a folder" if Path(models_dir).exists() else "not found"
        raise InputError(f"models folder {what}: {models_dir}")


def models_folder_warning(models_dir: str | Path | None) -> str | None:
    """What to say of a models folder that holds no model motionscope knows (it ran on without a
    word, on the packaged FastestDet alone), or None."""
    if (
        models_dir is None
        or object_model_folder(models_dir) is not None
        or scene_model_folder(models_dir) is not None
    ):
        return None
    return (
        f"{models_dir} holds neither FastestDet (FastestDet.onnx, in it or in fastestdet/) nor the "
        "ADE20K model (in deeplabv3-mnv2-ade20k/): the packaged FastestDet is used"
    )


def object_model_folder(models_dir: str | Path | None) -> Path | None:
    """The folder of ``models_dir`` holding FastestDet (``models_dir/fastestdet`` or ``models_dir``), or None."""
    if models_dir is None:
        return None
    root = Path(models_dir)
    for folder in (root / "fastestdet", root):
        if (folder / "FastestDet.onnx").is_file():
            return folder
    return None


def scene_model_folder(models_dir: str | Path | None) -> Path | None:
    """The folder of ``models_dir`` holding the ADE20K parser, or None."""
    if models_dir is None:
        return None
    root = Path(models_dir)
    for folder in (root / "deeplabv3-mnv2-ade20k", root):
        if (folder / "deeplabv3_mobilenetv2_ade20k.tflite").is_file():
            return folder
    return None


def load_object_detector(
    models_dir: str | Path | None = None, runtime: str = "onnxruntime", threads: int | None = None
) -> FastestDetector:
    """FastestDet from ``models_dir`` when it has one (:func:`object_model_folder`), else the packaged copy."""
    return FastestDetector(object_model_folder(models_dir), runtime=runtime, threads=threads)


def load_scene_parser(
    models_dir: str | Path | None, model_alone: bool = False, num_threads: int = 1
) -> AdeSceneParser | None:
    """ADE20K parser from ``models_dir/deeplabv3-mnv2-ade20k`` (or ``models_dir``); None without a folder.

    ``model_alone`` leaves out the combination with the colour rules' texture (:class:`SceneFusion`),
    so the model's own map can be measured. Raises :class:`~motionscope.errors.InputError` when the
    model files are missing or ``ai-edge-litert`` is not installed.
    """
    if models_dir is None:
        return None
    root = Path(models_dir)
    sub = root / "deeplabv3-mnv2-ade20k"
    return AdeSceneParser(
        sub if sub.is_dir() else root,
        num_threads=num_threads,
        fusion=None if model_alone else SceneFusion(),
    )
