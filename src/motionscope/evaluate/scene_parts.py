"""Scene-part evaluation against ``scene-parts/`` labels (measures thesis 3.9 / 4.2-4.3 scene recognition).

Predictions are a folder of uint8 class-id PNGs named like the images (as ``motionscope scene`` writes
them in ``DIR/scene/``), optionally with ``scene.jsonl`` beside that folder for the setting. Scores:
per-part intersection over union summed over all images (pixels labelled 0 in the ground truth are
ignored), the mean IoU over sky, grass, tree, road, building and water, and the balanced setting
accuracy (mean of indoor and outdoor recall over images whose setting is known).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import cv2
import numpy as np

from ..errors import InputError
from ..jsonio import read_json_file
from ..recognition.scene import SCENE_CLASSES
from ..results import read_scene_records
from ..sources import read_image_file

MEAN_IOU_PARTS = ("sky", "grass", "tree", "road", "building", "water")
#: Images labelled ``indoor`` that are visibly outdoors (MSRC class 14: garden benches on grass or earth
#: and metal cafe chairs on paving). They stay labelled as they are; results are also reported without
#: them (``setting_without_suspect``) so the effect of the doubtful labels is visible.
SUSPECT_INDOOR_LABELS = ("msrc_14_12_s", "msrc_14_14_s", "msrc_14_23_s", "msrc_14_27_s", "msrc_14_6_s")


def default_scene_parts_root() -> Path:
    """``$MOTIONSCOPE_DATA/scene-parts`` or ``<repo>/../shared/data/scene-parts``."""
    env = os.environ.get("MOTIONSCOPE_DATA")
    if env:
        return Path(env) / "scene-parts"
    return Path(__file__).resolve().parents[3].parent / "shared" / "data" / "scene-parts"


def load_index(root: Path) -> dict:
    """Read ``index.json`` of a scene-parts folder; raises InputError when missing or malformed."""
    doc = read_json_file(root / "index.json", "scene-parts index")
    if not isinstance(doc, dict) or not isinstance(doc.get("images"), dict):
        raise InputError(f"{root / 'index.json'}: expected an object with an 'images' object")
    return doc


def _read_settings(pred_dir: Path) -> dict[str, str]:
    jsonl = pred_dir.parent / "scene.jsonl" if pred_dir.name == "scene" else pred_dir / "scene.jsonl"
    if not jsonl.is_file():
        return {}
    return {name: str(scene.setting) for name, scene in read_scene_records(jsonl).items()}


def confusion_iou(confusion: np.ndarray) -> dict[str, float | None]:
    """Per-class IoU from a (ground truth x prediction) confusion matrix; None when a class never occurs."""
    tp = np.diag(confusion).astype(np.float64)
    union = confusion.sum(axis=0) + confusion.sum(axis=1) - tp
    return {
        SCENE_CLASSES[i]: (float(tp[i] / union[i]) if union[i] > 0 else None)
        for i in range(1, min(len(tp), 13))
    }


def balanced_setting_accuracy(truth: dict[str, str], predicted: dict[str, str]) -> dict:
    """Mean of indoor and outdoor recall over images whose true setting is indoor or outdoor."""
    recalls = {}
    for setting in ("indoor", "outdoor"):
        names = [n for n, s in truth.items() if s == setting and n in predicted]
        if names:
            recalls[setting] = sum(predicted[n] == setting for n in names) / len(names)
    balanced = float(np.mean(list(recalls.values()))) if recalls else None
    return {"balanced_accuracy": balanced, "recall": recalls}


def evaluate_scene_parts(
    root: str | Path | None = None, pred_dir: str | Path | None = None, seconds_per_image: float | None = None
) -> dict:
    """Score predicted scene maps against the scene-parts labels.

    Parameters
    ----------
    root : path, optional
        The scene-parts folder (``images/``, ``labels/``, ``index.json``); default
        :func:`default_scene_parts_root`.
    pred_dir : path
        Folder of predicted ``<name>.png`` class maps (``DIR/scene``); ``scene.jsonl`` next to it (or in
        it) gives the predicted settings.
    seconds_per_image : float, optional
        Measured prediction time to report alongside the scores.

    Returns
    -------
    dict
        ``iou`` (per part), ``mean_iou`` (over the parts of :data:`MEAN_IOU_PARTS` that have an IoU,
        listed in ``mean_iou_parts``), ``setting`` (balanced accuracy
        and recalls), ``setting_without_suspect`` (the same without :data:`SUSPECT_INDOOR_LABELS`),
        ``images`` (count scored), ``missing`` (predictions absent) and ``ms_per_image``.
    """
    root = Path(root) if root is not None else default_scene_parts_root()
    if pred_dir is None:
        raise InputError("evaluate_scene_parts needs a prediction folder")
    pred_dir = Path(pred_dir)
    if not pred_dir.is_dir():
        what = "is a file, not a folder" if pred_dir.exists() else "does not exist"
        raise InputError(f"prediction folder {pred_dir} {what}")
    index = load_index(root)
    confusion = np.zeros((16, 16), np.int64)
    scored, missing = 0, []
    for name in sorted(index["images"]):
        gt = read_image_file(root / "labels" / f"{name}.png", cv2.IMREAD_UNCHANGED)
        if gt is None:
            raise InputError(f"cannot read ground truth {root / 'labels' / (name + '.png')}")
        pred_path = pred_dir / f"{name}.png"
        if not pred_path.is_file():
            missing.append(name)
            continue
        pred = read_image_file(pred_path, cv2.IMREAD_UNCHANGED)
        if pred is None:
            raise InputError(f"{pred_path}: cannot decode the predicted map")
        if pred.ndim != 2:
            raise InputError(f"{pred_path}: a map has one channel of class ids, this one {pred.shape[2]}")
        if pred.shape != gt.shape:
            raise InputError(f"{pred_path}: size {pred.shape} differs from labels {gt.shape}")
        if int(pred.max()) > 15:
            raise InputError(f"{pred_path}: class id {int(pred.max())}, but the ids go up to 15")
        valid = gt > 0
        pair = gt[valid].astype(np.int64) * 16 + pred[valid].astype(np.int64)
        confusion += np.bincount(pair, minlength=256).reshape(16, 16)
        scored += 1
    if not scored:
        raise InputError(
            f"no predicted map in {pred_dir} matches an image of {root} (maps are named like the "
            "images: 'motionscope scene' on its images/ writes them)"
        )
    iou = confusion_iou(confusion)
    # A part no image has (in the truth or the maps) has no IoU: the mean is over those that do.
    averaged = [p for p in MEAN_IOU_PARTS if iou.get(p) is not None]
    chosen = [iou[p] for p in averaged]
    truth = {n: str(v.get("setting", "unknown")) for n, v in index["images"].items()}
    # the setting over the images whose maps were scored, as the parts are
    absent = set(missing)
    predicted_settings = {n: s for n, s in _read_settings(pred_dir).items() if n not in absent}
    setting = balanced_setting_accuracy(truth, predicted_settings)
    trusted = {n: s for n, s in truth.items() if n not in SUSPECT_INDOOR_LABELS}
    setting_trusted = balanced_setting_accuracy(trusted, predicted_settings)
    return {
        "iou": iou,
        "mean_iou": float(np.mean(chosen)) if chosen else None,
        "mean_iou_parts": averaged,
        "setting": setting,
        "setting_without_suspect": setting_trusted,
        "images": scored,
        "missing": missing,
        "ms_per_image": None if seconds_per_image is None else round(1000 * seconds_per_image, 2),
    }


def predict_and_evaluate(root: str | Path | None, out_dir: str | Path, predict) -> dict:
    """Run ``predict(bgr) -> (class map, setting)`` on every image, write ``out_dir/scene``, score it."""
    root = Path(root) if root is not None else default_scene_parts_root()
    out_dir = Path(out_dir)
    (out_dir / "scene").mkdir(parents=True, exist_ok=True)
    index = load_index(root)
    spent = 0.0
    with open(out_dir / "scene.jsonl", "w", encoding="utf-8") as fh:
        for name in sorted(index["images"]):
            bgr = read_image_file(root / "images" / f"{name}.jpg", cv2.IMREAD_COLOR)
            if bgr is None:
                raise InputError(f"cannot read {root / 'images' / (name + '.jpg')}")
            start = time.perf_counter()
            scene_map, setting = predict(bgr)
            spent += time.perf_counter() - start
            cv2.imwrite(str(out_dir / "scene" / f"{name}.png"), scene_map)
            fh.write(json.dumps({"name": name, "setting": setting}) + "\n")
    n = max(len(index["images"]), 1)
    return evaluate_scene_parts(root, out_dir / "scene", seconds_per_image=spent / n)
