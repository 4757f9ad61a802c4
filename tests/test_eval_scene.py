"""`motionscope scene` then `motionscope eval --scene` on a tiny hand-made scene-parts folder."""

from __future__ import annotations

import json

import cv2
import numpy as np

from motionscope.cli.main import main


def test_scene_then_eval_scene_scores_sky_and_road(tmp_path, capsys):
    root = tmp_path / "parts"
    (root / "images").mkdir(parents=True)
    (root / "labels").mkdir()
    img = np.zeros((90, 120, 3), np.uint8)
    img[:45] = (235, 180, 120)  # sky blue (BGR)
    img[45:] = (110, 110, 110)  # road gray
    labels = np.zeros((90, 120), np.uint8)
    labels[:45], labels[45:] = 1, 4
    cv2.imwrite(str(root / "images" / "street.png"), img)
    cv2.imwrite(str(root / "labels" / "street.png"), labels)
    index = {
        "classes": {"0": "unlabelled", "1": "sky", "4": "road"},
        "images": {"street": {"setting": "outdoor"}},
    }
    (root / "index.json").write_text(json.dumps(index))
    out = tmp_path / "pred"
    assert main(["scene", str(root / "images"), "--out", str(out)]) == 0
    capsys.readouterr()
    assert main(["eval", "--scene", "--gt", str(root), "--pred", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["images"] == 1
    assert report["iou"]["sky"] > 0.8 and report["iou"]["road"] > 0.5
    assert report["setting"]["recall"]["outdoor"] == 1.0


def test_the_readme_counts_the_indoor_images_of_the_data():
    # The README's note on the scene-parts indoor labels must match the (corrected) data.
    import re
    from pathlib import Path

    from .conftest import require_data

    index = json.loads((require_data("scene-parts") / "index.json").read_text())
    indoor = sum(1 for v in index["images"].values() if v.get("setting") == "indoor")
    readme = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    stated = re.search(r"leaving (\d+) indoor images", readme)
    assert stated is not None and int(stated.group(1)) == indoor
    assert "without 5 doubtful labels" not in readme or "measured before the data was corrected" in readme
