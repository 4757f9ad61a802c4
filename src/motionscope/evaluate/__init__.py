"""Scoring results against ground truth (``motionscope eval``); definitions in :mod:`.score`."""

from .groundtruth import GTSequence, load_ground_truth, load_labels
from .metrics import (
    Match,
    box_iou,
    box_iou_matrix,
    boxes_from_mask,
    close_mask,
    fill_boxes,
    mask_bbox,
    mask_iou,
    match_boxes,
)
from .predictions import PredSequence, load_predictions
from .score import EvalReport, SequenceScore, evaluate_run, format_report, score_sequence

__all__ = [
    "EvalReport",
    "GTSequence",
    "Match",
    "PredSequence",
    "SequenceScore",
    "box_iou",
    "box_iou_matrix",
    "boxes_from_mask",
    "close_mask",
    "evaluate_run",
    "fill_boxes",
    "format_report",
    "load_ground_truth",
    "load_labels",
    "load_predictions",
    "mask_bbox",
    "mask_iou",
    "match_boxes",
    "score_sequence",
]
