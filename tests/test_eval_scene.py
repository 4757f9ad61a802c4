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


def _two_image_parts(tmp_path):
    root = tmp_path / "parts"
    (root / "images").mkdir(parents=True)
    (root / "labels").mkdir()
    img = np.zeros((90, 120, 3), np.uint8)
    img[:45], img[45:] = (235, 180, 120), (110, 110, 110)
    labels = np.zeros((90, 120), np.uint8)
    labels[:45], labels[45:] = 1, 4
    for name in ("street", "street2"):
        cv2.imwrite(str(root / "images" / f"{name}.png"), img)
        cv2.imwrite(str(root / "labels" / f"{name}.png"), labels)
    images = {"street": {"setting": "outdoor"}, "street2": {"setting": "outdoor"}}
    (root / "index.json").write_text(json.dumps({"classes": {"1": "sky", "4": "road"}, "images": images}))
    return root, labels


def test_eval_scene_says_what_it_scored_and_refuses_what_it_cannot(tmp_path, capsys):
    root, labels = _two_image_parts(tmp_path)
    pred = tmp_path / "pred"
    pred.mkdir()
    # no map matches: it crashed on formatting a mean of nothing (exit 1, an internal error)
    assert main(["eval", "--scene", "--gt", str(root), "--pred", str(pred)]) == 2
    assert "no predicted map in" in capsys.readouterr().err
    cv2.imwrite(str(pred / "street.png"), labels)
    assert main(["eval", "--scene", "--gt", str(root), "--pred", str(pred)]) == 0
    out = capsys.readouterr().out
    assert "1 of 2 images" in out and "1 image(s) have no predicted map" in out
    # the parts averaged: those this image has (it said "of 6 parts" over these two)
    assert "mean IoU of 2 parts (sky, road) 1.000" in out
    # ids past the classes were clamped to 15 without a word; options of the box scoring did nothing
    cv2.imwrite(str(pred / "street.png"), np.where(labels == 1, 255, 4).astype(np.uint8))
    assert main(["eval", "--scene", "--gt", str(root), "--pred", str(pred)]) == 2
    assert "class id 255, but the ids go up to 15" in capsys.readouterr().err
    cv2.imwrite(str(pred / "street.png"), labels)
    assert main(["eval", "--scene", "--gt", str(root), "--pred", str(pred), "--warmup", "5", "--strict"]) == 2
    assert "--warmup, --strict: options of the box and mask scoring" in capsys.readouterr().err


def test_scene_keeps_the_last_results_when_the_new_input_cannot_be_read(tmp_path, capsys):
    root, _ = _two_image_parts(tmp_path)
    out = tmp_path / "out"
    assert main(["scene", str(root / "images"), "--out", str(out)]) == 0
    empty = tmp_path / "empty.jpg"
    empty.write_bytes(b"")
    capsys.readouterr()
    assert main(["scene", str(empty), "--out", str(out)]) == 2
    assert "cannot decode images empty.jpg" in capsys.readouterr().err
    assert sorted(p.name for p in (out / "scene").iterdir()) == ["street.png", "street2.png"]  # were 0


def test_images_of_one_name_are_refused_not_written_over_each_other(tmp_path, capsys):
    folder = tmp_path / "dup"
    folder.mkdir()
    img = np.full((40, 60, 3), 128, np.uint8)
    cv2.imwrite(str(folder / "x.jpg"), img)
    cv2.imwrite(str(folder / "x.png"), img)
    assert main(["scene", str(folder), "--out", str(tmp_path / "out")]) == 2
    assert "x.jpg and x.png have the same name" in capsys.readouterr().err


def test_a_phone_photo_is_read_upright_by_its_exif_orientation(tmp_path):
    pil = __import__("pytest").importorskip("PIL.Image", reason="Pillow not installed (it writes the EXIF)")
    from pathlib import Path

    from motionscope.sources.images import read_image_checked

    upright = np.zeros((60, 100, 3), np.uint8)
    upright[:20] = 255  # a white band along the top
    stored = pil.fromarray(upright).transpose(pil.Transpose.ROTATE_90)  # the sensor's way round
    exif = pil.Exif()
    exif[0x0112] = 6  # "rotate 90 clockwise to show"
    path = Path(tmp_path) / "phone.jpg"
    stored.save(path, exif=exif.tobytes(), quality=95)
    image, _ = read_image_checked(path, False)
    assert image.shape[:2] == (60, 100)  # it was read sideways, 100 x 60
    assert image[:20].mean() > 200 and image[30:].mean() < 50


def test_scene_and_eval_scene_name_a_wrong_file_for_what_it_is(tmp_path, capsys):
    notes = tmp_path / "notes.txt"
    notes.write_text("not an image")
    assert main(["scene", str(notes), "--out", str(tmp_path / "out")]) == 2
    assert "not an image or a folder of images" in capsys.readouterr().err  # it spoke of a video
    root, _ = _two_image_parts(tmp_path)
    assert main(["eval", "--scene", "--gt", str(root), "--pred", str(notes)]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err  # it said "does not exist"
