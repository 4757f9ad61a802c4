"""Scoring a results folder against ground truth: the figures reported by ``motionscope eval``.

Definitions (these are the figures quoted in the README and in ``docs/evaluation.md``):

Scored frames
    The first ``warmup`` frames of every sequence (default 2: frames 0 and 1, while the detector has no
    reference frame yet) are not scored, for any figure. Where the ground truth's frames are named by
    number (DAVIS's ``00000.png``; line ``k + 1`` of a box file is frame ``k``), these are the frames
    numbered ``0 .. warmup - 1``, so ground truth annotated every 5th frame loses one frame to the
    default warm-up and one that starts at frame 40 loses none; a sequence with any other name is taken
    in order. Every other frame of the ground truth is scored; predictions for frames the ground truth
    does not have are ignored. A result line belongs to the ground-truth frame of its ``frame_name`` (a
    number however it is padded), or, where no record's name is one of the ground truth's, to the frame
    of its ``frame_index`` (the frame of that number where the ground truth's frames are numbered,
    else the frame at that position). A predicted mask is ``masks/<frame name>.png`` (e.g.
    ``00005.png``), or, where no mask is named after a ground-truth frame, the mask whose numeric name
    is the frame's number (or position, as for records); a frame without its mask has no prediction (the run did not reach it, and eval says so).
    Boxes are ``[x1, y1, x2, y2]`` pixels with exclusive ends, so a mask's bounding box is
    ``[min x, min y, max x + 1, max y + 1]``.

J (mask IoU)
    For each scored frame whose ground-truth mask is nonempty, IoU = |G n P| / |G u P| between the
    ground-truth mask G and the predicted mask P. P is ``masks/<frame>.png`` (nonzero = moving) when
    that file exists, taken as is (the raw mask: ``--close`` and ``--min-area`` do not apply to J);
    otherwise P is the box-filled mask of the frame's result boxes in ``detections.jsonl`` (pixels
    ``round(x1) <= x < round(x2)``, ``round(y1) <= y < round(y2)``). A frame with neither has an empty
    P (IoU 0). Frames with an empty ground-truth mask are skipped. Sequence J = mean IoU over its frames; overall
    J = mean of the sequence Js (each sequence weighs the same). Box-file ground truth gives no J (null).

Box recall / precision / F1 (IoU >= 0.5)
    Ground-truth objects: one per scored frame with a nonempty mask, its box being the bounding box of
    the whole mask (for box files: the line's box). Predicted boxes: the frame's result boxes from
    ``detections.jsonl`` when there is one; otherwise (mask folder only) the bounding boxes of the
    8-connected regions of the predicted mask after a morphological closing with a ``--close PX`` x PX
    elliptical kernel (OpenCV ``MORPH_ELLIPSE``; 0 = none), dropping regions of fewer pixels than
    ``--min-area FRAC`` x frame area. In each frame, boxes are matched one-to-one greedily, highest IoU
    first, pairs with IoU >= 0.5 only: a matched pair is a true positive (TP), an unmatched prediction a
    false positive (FP), an unmatched ground-truth box a false negative (FN). Predictions in scored
    frames whose ground truth is empty are all FPs. TP, FP and FN are summed over all scored frames of
    all scored sequences (micro-average): recall = TP / (TP + FN), precision = TP / (TP + FP),
    F1 = 2 TP / (2 TP + FP + FN) (= harmonic mean of the two); a figure whose denominator is 0 is null.
    Per-sequence figures use that sequence's sums.

Overall recall, three ways
    ``box_recall`` is the micro average above (all annotated frames of all sequences pooled, so a long
    sequence weighs more); ``mean_sequence_recall`` is the mean of the per-sequence recalls over the
    sequences with at least one scored ground-truth box (every sequence weighs the same);
    ``sequences_at_zero_recall`` counts those sequences whose recall is 0 (no frame found).

Box-file ground truth with one annotated target (``<clip>/gt.txt``, moving-camera-boxes)
    A ``nan`` line (target hidden or out of view) has no ground-truth box: that frame adds nothing to
    recall, and its predicted boxes are false positives, the same rule as an empty DAVIS mask. Only one
    target per clip is annotated, so any other mover that is found (other people in a group, other
    cars) is also a false positive: precision (and F1) is a lower bound and says little; recall of the
    annotated target is the figure that means something. ``motionscope eval`` prints that warning.

Class accuracy
    Fraction of true-positive boxes whose ``label`` is in the sequence's accepted labels (``accept``
    in ``labels.json``, ``{seq: {"label": ..., "accept": [...], "setting": ...}}``; ``ROOT/labels.json``
    by default, ``--labels FILE`` overrides; ``accept`` defaults to ``[label]``). Only sequences with a
    labels entry and labelled predictions (a results file; bare masks have no labels) count. A label
    of ``unknown`` is wrong. Null when no TP qualifies.

Sequences
    A results folder is matched to a ground-truth sequence through the ``input`` its ``summary.json``
    records (file stem, folder name, or parent folder name: ``.../biker/video.mp4`` is clip ``biker``),
    else through its own folder name (see :mod:`.predictions`); ``DIR`` may be a parent of results
    folders (``motionscope batch``) or one results folder (``motionscope detect``).
    Only sequences present in both the ground truth and the predictions are scored. Ground-truth
    sequences without predictions are listed as missing; with ``--strict`` they are scored as empty
    predictions (J 0, every ground-truth box a FN). Predicted sequences without ground truth are listed
    and ignored.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, OptionError
from .groundtruth import GTSequence, load_ground_truth, load_labels, normalise_labels, read_mask
from .metrics import boxes_from_mask, fill_boxes, mask_bbox, mask_iou, match_boxes
from .predictions import PredSequence, load_predictions, match_sequences, result_boxes

IOU_THRESHOLD = 0.5
BOX_PRECISION_WARNING = (
    "box ground truth annotates one target per clip: other movers found (and any box in a frame where the "
    "target is not visible) count as false positives, so precision and F1 are lower bounds; recall is the "
    "figure that means something"
)


def _ratio(num: int, den: int) -> float | None:
    return num / den if den > 0 else None


def _rnd(v: float | None) -> float | None:
    return None if v is None else round(float(v), 6)


class BoxFigures:
    """Box recall, precision and F1 from ``tp``, ``fp`` and ``fn`` counts (micro-averaged when summed)."""

    tp: int
    fp: int
    fn: int

    @property
    def box_recall(self) -> float | None:
        return _ratio(self.tp, self.tp + self.fn)

    @property
    def box_precision(self) -> float | None:
        return _ratio(self.tp, self.tp + self.fp)

    @property
    def box_f1(self) -> float | None:
        return _ratio(2 * self.tp, 2 * self.tp + self.fp + self.fn)


@dataclass
class SequenceScore(BoxFigures):
    """Figures and counts of one sequence."""

    name: str
    gt_kind: str
    pred_kind: str
    frames: int = 0
    frames_scored: int = 0
    j_frames: int = 0
    j_sum: float = 0.0
    gt_boxes: int = 0
    pred_boxes: int = 0
    tp: int = 0
    fp: int = 0
    fn: int = 0
    label_tp: int = 0
    label_correct: int = 0
    setting: str | None = None
    setting_frames: int = 0
    setting_correct: int = 0
    setting_votes: dict[str, int] = field(default_factory=dict)
    missing: bool = False
    #: Scored frames the results file has no record of (scored as having no detection).
    frames_without_result: int = 0
    #: How the run ended (``summary.json`` ``status``; None without a summary).
    run_status: str | None = None
    #: Records that match no ground-truth frame (past its end, or named otherwise): not scored.
    unmatched_results: int = 0

    @property
    def incomplete(self) -> bool:
        """Whether the run did not finish or its results leave scored frames out."""
        return self.frames_without_result > 0 or self.run_status not in (None, "done")

    @property
    def J(self) -> float | None:  # noqa: N802 - the figure's name
        if self.gt_kind != "mask" or self.j_frames == 0:
            return None
        return self.j_sum / self.j_frames

    @property
    def class_accuracy(self) -> float | None:
        return _ratio(self.label_correct, self.label_tp)

    @property
    def setting_accuracy(self) -> float | None:
        """Share of scored frames whose ``scene.setting`` is the sequence's ``setting`` in ``labels.json``."""
        return _ratio(self.setting_correct, self.setting_frames)

    @property
    def setting_majority(self) -> str | None:
        """The setting most frames were given (None when no frame has one)."""
        return max(sorted(self.setting_votes), key=self.setting_votes.get) if self.setting_votes else None

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "J": _rnd(self.J),
            "box_recall": _rnd(self.box_recall),
            "box_precision": _rnd(self.box_precision),
            "box_f1": _rnd(self.box_f1),
            "class_accuracy": _rnd(self.class_accuracy),
            "gt": self.gt_kind,
            "pred": self.pred_kind,
            "frames": self.frames,
            "frames_scored": self.frames_scored,
            "j_frames": self.j_frames,
            "gt_boxes": self.gt_boxes,
            "pred_boxes": self.pred_boxes,
            "tp": self.tp,
            "fp": self.fp,
            "fn": self.fn,
            "label_tp": self.label_tp,
            "label_correct": self.label_correct,
            "setting": self.setting,
            "setting_accuracy": _rnd(self.setting_accuracy),
            "setting_majority": self.setting_majority,
            "missing": self.missing,
            "frames_without_result": self.frames_without_result,
            "run_status": self.run_status,
        }


@dataclass
class EvalReport(BoxFigures):
    """Result of :func:`evaluate_run`: per-sequence scores plus overall figures."""

    sequences: list[SequenceScore]
    settings: dict[str, Any] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    ignored: list[str] = field(default_factory=list)
    #: Ground truth and predictions that do not line up (frame counts), one line each.
    warnings: list[str] = field(default_factory=list)

    @property
    def J(self) -> float | None:  # noqa: N802
        js = [s.J for s in self.sequences if s.J is not None]
        return float(np.mean(js)) if js else None

    def _sum(self, attr: str) -> int:
        return int(sum(getattr(s, attr) for s in self.sequences))

    @property
    def tp(self) -> int:
        return self._sum("tp")

    @property
    def fp(self) -> int:
        return self._sum("fp")

    @property
    def fn(self) -> int:
        return self._sum("fn")

    @property
    def class_accuracy(self) -> float | None:
        return _ratio(self._sum("label_correct"), self._sum("label_tp"))

    def _recalls(self) -> list[float]:
        return [s.box_recall for s in self.sequences if s.box_recall is not None]

    @property
    def mean_sequence_recall(self) -> float | None:
        """Mean of the per-sequence recalls (sequences with a scored ground-truth box)."""
        recalls = self._recalls()
        return float(np.mean(recalls)) if recalls else None

    @property
    def incomplete(self) -> list[SequenceScore]:
        """Sequences whose run did not finish, or whose results leave scored frames out."""
        return [s for s in self.sequences if s.incomplete]

    @property
    def sequences_at_zero_recall(self) -> list[str]:
        """Sequences with scored ground-truth boxes of which none was found."""
        return [s.name for s in self.sequences if s.box_recall == 0.0]

    @property
    def setting_accuracy(self) -> float | None:
        """Frames given the right indoor/outdoor setting, pooled over the sequences that have one."""
        return _ratio(self._sum("setting_correct"), self._sum("setting_frames"))

    @property
    def setting_sequences(self) -> tuple[int, int, list[str]]:
        """(sequences whose majority setting is right, sequences with a setting, the wrong ones)."""
        rated = [s for s in self.sequences if s.setting is not None and s.setting_frames]
        wrong = [s.name for s in rated if s.setting_majority != s.setting]
        return len(rated) - len(wrong), len(rated), wrong

    @property
    def box_ground_truth(self) -> bool:
        """True when some scored sequence has box-file ground truth (one annotated target per frame)."""
        return any(s.gt_kind == "box" for s in self.sequences)

    def to_dict(self) -> dict[str, Any]:
        return {
            "J": _rnd(self.J),
            "box_recall": _rnd(self.box_recall),
            "mean_sequence_recall": _rnd(self.mean_sequence_recall),
            "sequences_at_zero_recall": self.sequences_at_zero_recall,
            "box_precision": _rnd(self.box_precision),
            "box_f1": _rnd(self.box_f1),
            "class_accuracy": _rnd(self.class_accuracy),
            "n_sequences": len(self.sequences),
            "frames_scored": self._sum("frames_scored"),
            "j_frames": self._sum("j_frames"),
            "gt_boxes": self._sum("gt_boxes"),
            "pred_boxes": self._sum("pred_boxes"),
            "tp": self.tp,
            "fp": self.fp,
            "fn": self.fn,
            "label_tp": self._sum("label_tp"),
            "label_correct": self._sum("label_correct"),
            "setting_accuracy": _rnd(self.setting_accuracy),
            "setting_sequences_right": self.setting_sequences[0],
            "setting_sequences": self.setting_sequences[1],
            "setting_sequences_wrong": self.setting_sequences[2],
            "missing": list(self.missing),
            "ignored": list(self.ignored),
            "warnings": list(self.warnings),
            "settings": dict(self.settings),
            "sequences": [s.to_dict() for s in self.sequences],
        }


def _boxes_outside_frame(gt: GTSequence) -> list[int]:
    """Frames of box ground truth whose box lies wholly outside its video's frame (none without a
    video size): a box in another clip's pixels or a typo, which every run would miss."""
    if gt.kind != "box" or gt.video_size is None:
        return []
    w, h = gt.video_size
    return [
        k
        for k, b in enumerate(gt.boxes)
        if b is not None and (b[2] <= 0 or b[3] <= 0 or b[0] >= w or b[1] >= h)
    ]


def _check_frame_sizes(frames: dict, shape: tuple[int, int], pred, what: str) -> None:
    """:class:`InputError` for a result whose frame is not ``shape`` (h, w): results of a scaled copy."""
    for fr in frames.values():
        if (fr.height, fr.width) != tuple(shape):
            raise InputError(
                f"{pred.jsonl}: frame {fr.frame_index} is {fr.width}x{fr.height}, but {what} is "
                f"{shape[1]}x{shape[0]}"
            )


def warmed_up(frame_names: list[str], warmup: int) -> list[int]:
    """Positions of the ground-truth frames scored after a detector warm-up of ``warmup`` frames.

    Frames named by number (DAVIS's ``00000.png``, a box file's lines) are the video's frames of
    those numbers: the warm-up is frames ``0 .. warmup - 1``, so ground truth annotated every 5th
    frame loses one frame to a warm-up of 2, not two, and one that starts at frame 40 loses none.
    A sequence with any other name is taken in order.
    """
    start = max(0, warmup)
    if frame_names and all(name.isdecimal() for name in frame_names):
        return [k for k, name in enumerate(frame_names) if int(name) >= start]
    return list(range(start, len(frame_names)))


def score_sequence(
    gt: GTSequence,
    pred: PredSequence | None,
    accept: set[str] | None = None,
    close_px: int = 0,
    min_area: float = 0.0,
    warmup: int = 2,
    thr: float = IOU_THRESHOLD,
    setting: str | None = None,
) -> SequenceScore:
    """Score one sequence (``pred=None``: no predictions at all, as ``--strict`` counts a missing one).

    ``setting`` (indoor | outdoor, from ``labels.json``) is compared with each scored frame's
    ``scene.setting`` where the results file has one.
    """
    sc = SequenceScore(name=gt.name, gt_kind=gt.kind, pred_kind=pred.kind if pred else "none", frames=len(gt))
    sc.setting = setting
    sc.missing = pred is None
    sc.run_status = pred.status if pred is not None else None
    shape: tuple[int, int] | None = None
    frames = pred.aligned(gt.frame_names) if pred is not None else {}
    use_masks = pred is not None and pred.masks_dir is not None
    use_jsonl = pred is not None and pred.jsonl is not None
    if use_jsonl:
        sc.unmatched_results = pred.unmatched(gt.frame_names, frames)
    masks = pred.aligned_masks(gt.frame_names) if use_masks else {}
    count_labels = accept is not None and use_jsonl
    for k in warmed_up(gt.frame_names, warmup):
        g = None
        if gt.kind == "mask":
            g = gt.mask(k, shape)
            if shape is None:
                shape = g.shape
                _check_frame_sizes(frames, shape, pred, f"the ground truth of {gt.name}")
            gbox = mask_bbox(g)
        else:
            if shape is None and gt.video_size is not None:
                shape = gt.video_size[::-1]
                _check_frame_sizes(frames, shape, pred, f"the video of {gt.name}'s ground truth")
            gbox = gt.boxes[k]
        gboxes = np.zeros((0, 4)) if gbox is None else gbox.reshape(1, 4)
        # predicted mask (for J, and for boxes when there is no results file)
        pmask = None
        if use_masks:
            p = masks.get(k)
            if p is not None:
                pmask = read_mask(p, shape)
            elif not use_jsonl:
                sc.frames_without_result += 1  # a run writes a mask for every frame it reaches
        # predicted boxes
        labels: list[str] = []
        if use_jsonl:
            pboxes, labels = result_boxes(frames.get(k))
            sc.frames_without_result += int(k not in frames)
        elif pmask is not None:
            pboxes = boxes_from_mask(pmask, close_px, min_area)
        else:
            pboxes = np.zeros((0, 4))
        sc.frames_scored += 1
        if setting is not None and use_jsonl:
            frame = frames.get(k)
            said = frame.scene.get("setting") if frame is not None and frame.scene else None
            if said in ("indoor", "outdoor"):
                sc.setting_frames += 1
                sc.setting_correct += int(said == setting)
                sc.setting_votes[said] = sc.setting_votes.get(said, 0) + 1
        if g is not None and gbox is not None:
            if pmask is None:
                pmask = fill_boxes(pboxes, *g.shape) if use_jsonl and len(pboxes) else None
            iou = mask_iou(g, pmask) if pmask is not None else 0.0
            sc.j_sum += float(iou or 0.0)
            sc.j_frames += 1
        m = match_boxes(gboxes, pboxes, thr)
        sc.gt_boxes += len(gboxes)
        sc.pred_boxes += len(pboxes)
        sc.tp += m.tp
        sc.fp += m.fp
        sc.fn += m.fn
        if count_labels:
            for _, pj, _ in m.pairs:
                sc.label_tp += 1
                sc.label_correct += int(labels[pj] in accept)
    return sc


def evaluate_run(
    gt_root,
    pred_dir,
    labels=None,
    close_px: int = 0,
    min_area: float = 0.0,
    warmup: int = 2,
    strict: bool = False,
    thr: float = IOU_THRESHOLD,
    workers: int | None = None,
) -> EvalReport:
    """Score the results folder ``pred_dir`` against the ground truth under ``gt_root``.

    ``labels`` is a path to a ``labels.json``, an already-loaded dict, or ``None`` (use
    ``gt_root/labels.json`` if it exists). See the module docstring for the definitions.
    Raises :class:`~motionscope.errors.InputError` / :class:`~motionscope.errors.OptionError`.
    """
    close_px = int(close_px)
    min_area = float(min_area)
    warmup = int(warmup)
    if close_px < 0:
        raise OptionError(f"--close must be >= 0 pixels, got {close_px}")
    if not 0.0 <= min_area < 1.0:
        raise OptionError(f"--min-area must be a fraction of the frame area in [0, 1), got {min_area}")
    if warmup < 0:
        raise OptionError(f"--warmup must be >= 0 frames, got {warmup}")
    if not 0.0 < thr <= 1.0:
        raise OptionError(f"IoU threshold must be in (0, 1], got {thr}")
    gts = load_ground_truth(gt_root)
    preds, unmatched = match_sequences(load_predictions(pred_dir), gts)
    labels_source = None
    if labels is None:
        default = Path(gt_root) / "labels.json"
        if default.is_file():
            labels_source = str(default)
            labels = load_labels(default)
    elif isinstance(labels, dict):
        labels_source = "<dict>"
        labels = normalise_labels(labels)
    else:
        labels_source = str(labels)
        labels = load_labels(labels)
    labels = labels or {}

    common = [s for s in gts if s in preds]
    missing = [s for s in gts if s not in preds]
    ignored = unmatched
    if not common:
        raise InputError(
            f"no sequence of {pred_dir} is in the ground truth {gt_root} "
            f"(ground truth has {', '.join(list(gts)[:5])}{', ...' if len(gts) > 5 else ''})"
        )
    todo = list(gts) if strict else common

    def one(seq: str) -> SequenceScore:
        entry = labels.get(seq)
        return score_sequence(
            gts[seq],
            preds.get(seq),
            entry["accept"] if entry else None,
            close_px,
            min_area,
            warmup,
            thr,
            setting=entry.get("setting") if entry else None,
        )

    n = workers if workers is not None else min(8, os.cpu_count() or 1, len(todo))
    if n > 1:
        with ThreadPoolExecutor(max_workers=n) as ex:
            scores = list(ex.map(one, todo))
    else:
        scores = [one(s) for s in todo]
    if warmup > 0 and not any(sc.frames_scored for sc in scores) and any(sc.frames for sc in scores):
        longest = max(sc.frames for sc in scores)
        raise OptionError(
            f"--warmup {warmup} leaves no frame to score (the longest sequence has {longest} "
            "annotated frames)"
        )
    settings = {
        "gt_root": str(gt_root),
        "pred_dir": str(pred_dir),
        "labels": labels_source,
        "close_px": close_px,
        "min_area": min_area,
        "warmup": warmup,
        "iou_threshold": thr,
        "strict": bool(strict),
    }
    warnings = []
    for seq, scored in zip(todo, scores, strict=True):
        gt = gts[seq]
        if gt.video_frames is not None and gt.video_frames != len(gt):
            warnings.append(
                f"{gt.source} has {len(gt)} line(s) but its video.mp4 has {gt.video_frames} frames"
            )
        outside = _boxes_outside_frame(gt)
        if outside:
            shown = ", ".join(str(k + 1) for k in outside[:5]) + (", ..." if len(outside) > 5 else "")
            w, h = gt.video_size
            warnings.append(
                f"{gt.source}: {len(outside)} box(es) lie wholly outside the {w}x{h} video frame "
                f"(line {shown}); no result can match them"
            )
        if scored.unmatched_results:
            warnings.append(
                f"{seq}: {scored.unmatched_results} result frame(s) match none of the ground truth's "
                f"{len(gt)} (past its end, or named otherwise), not scored"
            )
    return EvalReport(
        sequences=scores, settings=settings, missing=missing, ignored=ignored, warnings=warnings
    )


def _fmt(v: float | None, width: int = 6) -> str:
    return f"{'-':>{width}}" if v is None else f"{v:>{width}.3f}"


def warmup_note(warmup: int) -> str:
    if warmup <= 0:
        return "all frames scored (--warmup 0)"
    frames = "frame 0" if warmup == 1 else f"frames 0-{warmup - 1}"
    return f"{frames} of each sequence not scored (detector warm-up, --warmup {warmup})"


def incomplete_warning(report: EvalReport) -> str:
    """One line naming the sequences whose results are incomplete: their figures count the frames
    without a result as frames where nothing was found."""
    parts = []
    for s in report.incomplete:
        what = []
        if s.run_status not in (None, "done"):
            what.append(f"run {s.run_status}")
        if s.frames_without_result:
            what.append(f"{s.frames_without_result} of {s.frames_scored} scored frames without a result")
        parts.append(f"{s.name} ({', '.join(what)})")
    return (
        f"{len(parts)} sequence(s) with incomplete results, frames without a result scored as nothing "
        f"found: {'; '.join(parts)}"
    )


def report_warnings(report: EvalReport) -> list[str]:
    """Every warning of a report, in the order the text report prints them (``--json`` prints them
    on stderr)."""
    out = [BOX_PRECISION_WARNING] if report.box_ground_truth else []
    if report.missing:
        verb = (
            "scored as empty (--strict)"
            if report.settings.get("strict")
            else "not scored (use --strict to count them)"
        )
        out.append(
            f"{len(report.missing)} ground-truth sequences have no predictions, {verb}: "
            + ", ".join(report.missing)
        )
    if report.incomplete:
        out.append(incomplete_warning(report))
    return out + list(report.warnings)


def format_report(report: EvalReport) -> str:
    """The human-readable table printed by ``motionscope eval``."""
    st = report.settings
    lines = []
    w = max([len("sequence")] + [len(s.name) for s in report.sequences] + [len("overall")]) + 2
    lines.append(
        f"motionscope eval: {len(report.sequences)} sequences, gt {st.get('gt_root')}, pred {st.get('pred_dir')}"
    )
    notes = [
        warmup_note(int(st.get("warmup", 2))),
        f"boxes matched one-to-one at IoU >= {st.get('iou_threshold', 0.5):g}",
    ]
    if st.get("close_px") or st.get("min_area"):
        notes.append(
            f"mask regions: closed with a {st.get('close_px', 0)}-px ellipse, under {100 * st.get('min_area', 0):.2f}% "
            f"of the frame dropped (boxes only; J uses the raw masks)"
        )
    lines.append("; ".join(notes))
    lines.append(f"labels: {st.get('labels') or 'none'}")
    header = (
        f"{'sequence':<{w}}{'pred':>12}{'frames':>8}{'J':>7}{'TP':>6}{'FP':>6}{'FN':>6}"
        f"{'recall':>8}{'prec':>7}{'F1':>7}{'class':>7}"
    )
    lines.append(header)
    lines.append("-" * len(header))

    def row(name, pred, frames, j, tp, fp, fn, r, p, f, c):
        return (
            f"{name:<{w}}{pred:>12}{frames:>8}{_fmt(j, 7)}{tp:>6}{fp:>6}{fn:>6}"
            f"{_fmt(r, 8)}{_fmt(p, 7)}{_fmt(f, 7)}{_fmt(c, 7)}"
        )

    for s in report.sequences:
        lines.append(
            row(
                s.name,
                s.pred_kind,
                s.frames_scored,
                s.J,
                s.tp,
                s.fp,
                s.fn,
                s.box_recall,
                s.box_precision,
                s.box_f1,
                s.class_accuracy,
            )
        )
    lines.append("-" * len(header))
    lines.append(
        row(
            "overall",
            "",
            sum(s.frames_scored for s in report.sequences),
            report.J,
            report.tp,
            report.fp,
            report.fn,
            report.box_recall,
            report.box_precision,
            report.box_f1,
            report.class_accuracy,
        )
    )
    lines.append(
        "J = mean over sequences of mean frame mask IoU; box figures micro-averaged over all scored frames"
    )
    right, rated, wrong = report.setting_sequences
    if rated:
        lines.append(
            f"setting (indoor/outdoor, labels.json): {right} of {rated} sequences right by the majority of "
            f"their frames, {_fmt(report.setting_accuracy, 0).strip()} of the frames"
            + (f"; wrong: {', '.join(wrong)}" if wrong else "")
        )
    if report.box_ground_truth:
        zero = report.sequences_at_zero_recall
        with_gt = len([s for s in report.sequences if s.box_recall is not None])
        lines.append(
            f"recall: micro {_fmt(report.box_recall, 0).strip()} (all annotated frames pooled), mean over "
            f"sequences {_fmt(report.mean_sequence_recall, 0).strip()}, {len(zero)} of {with_gt} sequences "
            f"at 0{': ' + ', '.join(zero) if zero else ''}"
        )
    lines.extend("warning: " + w for w in report_warnings(report))
    if report.ignored:
        lines.append(
            f"note: {len(report.ignored)} predicted sequences have no ground truth, ignored: "
            + ", ".join(report.ignored)
        )
    return "\n".join(lines)
