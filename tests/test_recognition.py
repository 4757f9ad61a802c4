"""Recognition stage, scene CLI, figures and scene-part evaluation (thesis 3.8-3.9.1, 4.2-4.3)."""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from motionscope.cli.main import main
from motionscope.errors import OptionError
from motionscope.evaluate.scene_parts import balanced_setting_accuracy, evaluate_scene_parts
from motionscope.recognition.cases import parse_case_base
from motionscope.recognition.figures import render_recognition_panels, render_scene_legend
from motionscope.recognition.recogniser import Recogniser, RecogniserSettings
from motionscope.recognition.scene import CLASS_IDS, part_shares, recognise_scene
from motionscope.results import CameraMotion, Detection, FrameResult

REPO = Path(__file__).resolve().parents[1]


def _data_root() -> Path:
    return Path(os.environ.get("MOTIONSCOPE_DATA") or REPO.parent / "shared" / "data")


def _models_root() -> Path:
    return REPO.parent / "shared" / "models"


def _street(height=240, width=426, seed=0):
    """Sky over buildings over road, with noise: an outdoor street."""
    rng = np.random.default_rng(seed)
    img = np.zeros((height, width, 3), np.float32)
    img[: height // 3] = (235, 206, 135)  # BGR sky blue
    img[height // 3 : 2 * height // 3] = (34, 139, 34)
    img[2 * height // 3 :] = (112, 110, 110)
    img += rng.normal(0, 2, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def test_recogniser_labels_detections_and_summarises_scene():
    frame = _street()
    rec = Recogniser(RecogniserSettings(scene_every_n_frames=3))
    dets = [
        Detection(box=(200, 120, 225, 200), track_id=1),  # tall narrow, feet on the road
        Detection(box=(40, 170, 160, 215), track_id=2, motion=(9.0, 0.0)),  # wide on the road
    ]
    out, scene = rec.recognise(frame, dets, CameraMotion(shift=3.0))
    assert [d.label for d in out] == ["person", "vehicle"]
    assert all(d.why and d.label_scores for d in out)
    assert dets[0].label == "unknown"  # inputs are not modified
    assert scene["setting"] == "outdoor" and 0.5 <= scene["setting_confidence"] <= 1.0
    assert scene["parts"]["sky"] > 0.25
    json.dumps(FrameResult(0, "f", frame.shape[1], frame.shape[0], detections=out, scene=scene).to_dict())
    assert rec.scene_map.shape == frame.shape[:2]


def test_scene_is_cached_for_every_n_frames():
    frame = _street()
    rec = Recogniser(RecogniserSettings(scene_every_n_frames=3))
    seen = []
    for _ in range(7):
        rec.recognise(frame, [], CameraMotion())
        seen.append(id(rec.last_scene))
    assert len(set(seen)) == 3  # recomputed on frames 0, 3 and 6
    rec.reset()
    assert rec.scene_map is None


def test_track_history_smooths_a_flicker():
    frame = _street()
    # shape_window=1: the track's shape alone would already call the squat box a person.
    rec = Recogniser(RecogniserSettings(smoothing_window=5, shape_window=1))
    person = Detection(box=(200, 120, 225, 200), track_id=7)
    for _ in range(4):
        rec.recognise(frame, [person], CameraMotion())
    squat = Detection(box=(190, 160, 260, 215), track_id=7)  # one wide box in the same track
    out, _ = rec.recognise(frame, [squat], CameraMotion())
    assert out[0].label == "person" and "track history" in out[0].why


def test_recogniser_is_cheap_without_models():
    import time

    cv2.setNumThreads(1)
    frame = cv2.resize(_street(), (854, 480))
    rec = Recogniser(RecogniserSettings(use_object_model=False))  # the heuristics alone
    dets = [Detection(box=(400, 200, 440, 330), track_id=1)]
    rec.recognise(frame, dets, CameraMotion())
    start = time.perf_counter()
    for _ in range(20):
        rec.recognise(frame, dets, CameraMotion())
    per_frame_ms = 1000 * (time.perf_counter() - start) / 20
    assert per_frame_ms < 40  # generous bound for a shared 2-core machine; typically a few ms


def test_figures_render():
    frame = _street()
    scene = recognise_scene(frame)
    dets = [
        Detection(
            box=(200, 120, 225, 200),
            label="person",
            why="person: tall-narrow-shape",
            label_scores={"person": 0.7},
        )
    ]
    fig = render_recognition_panels(frame, scene.colour_masks, scene.map, scene.parts, dets, panel_size=200)
    assert fig.dtype == np.uint8 and fig.ndim == 3 and fig.shape[1] == 800
    # a tall, narrow frame: panels as tall as a landscape frame's are wide, not 50 times taller
    tall = cv2.resize(frame, (16, 800))
    scene = recognise_scene(tall)
    fig = render_recognition_panels(tall, scene.colour_masks, scene.map, scene.parts, [], panel_size=200)
    # top row: four 4x200 panels; bottom row: two 8x400 ones, each with its title band
    assert fig.shape[1] == 4 * 4 and 3 * 200 <= fig.shape[0] <= 3 * 200 + 60
    legend = render_scene_legend(frame, scene.map, scene.setting, scene.setting_confidence)
    assert legend.shape[0] >= frame.shape[0] and legend.shape[1] > frame.shape[1]


def test_cli_scene_writes_maps_jsonl_and_legend(tmp_path, capsys):
    src = tmp_path / "imgs"
    src.mkdir()
    cv2.imwrite(str(src / "b.png"), _street(120, 160))
    cv2.imwrite(str(src / "a.jpg"), _street(90, 200, seed=1))
    (src / "notes.txt").write_text("not an image")
    out = tmp_path / "out"
    assert main(["scene", str(src), "--out", str(out), "--legend"]) == 0
    records = [json.loads(line) for line in (out / "scene.jsonl").read_text().splitlines()]
    assert [r["name"] for r in records] == ["a", "b"]
    assert all(set(r) == {"name", "setting", "setting_confidence", "parts"} for r in records)
    m = cv2.imread(str(out / "scene" / "b.png"), cv2.IMREAD_UNCHANGED)
    assert m.shape == (120, 160) and m.dtype == np.uint8 and (m[:30] == CLASS_IDS["sky"]).mean() > 0.9
    assert (out / "legend" / "a.png").is_file()


def test_cli_scene_counts_the_images_it_wrote_and_reads_cut_short_jpegs_when_asked(tmp_path, capsys):
    src = tmp_path / "imgs"
    src.mkdir()
    for k in range(6):
        cv2.imwrite(str(src / f"{k}.png"), _street(90, 120, seed=k))
    ok, jpeg = cv2.imencode(".jpg", _street(90, 120, seed=9))
    (src / "6.jpg").write_bytes(jpeg.tobytes()[: len(jpeg) // 2])  # a JPEG cut short
    (src / "7.png").write_bytes(b"not a png")
    out = tmp_path / "out"
    capsys.readouterr()
    assert main(["scene", str(src), "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == f"scene: 6 image(s) -> {out} (2 unreadable, skipped)"
    assert main(["scene", str(src), "--out", str(out), "--partial-images"]) == 0  # as the warning says
    assert capsys.readouterr().out.strip() == f"scene: 7 image(s) -> {out} (1 unreadable, skipped)"
    assert len((out / "scene.jsonl").read_text().splitlines()) == 7
    assert main(["scene", str(src), "--out", str(out), "--model-alone"]) == 2
    assert "needs --models" in capsys.readouterr().err


def test_cli_scene_bad_input_is_one_line_error(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["scene", str(empty), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no images" in err[0]
    assert main(["scene", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]) == 2
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "x.jpg").write_bytes(b"not a jpeg")
    assert main(["scene", str(broken), "--out", str(tmp_path / "o")]) == 2


def test_evaluate_scene_parts_on_a_tiny_set(tmp_path):
    root = tmp_path / "sp"
    (root / "labels").mkdir(parents=True)
    (root / "images").mkdir()
    gt = np.zeros((20, 30), np.uint8)
    gt[:10] = CLASS_IDS["sky"]
    gt[10:] = CLASS_IDS["road"]
    for name in ("x", "y"):
        cv2.imwrite(str(root / "labels" / f"{name}.png"), gt)
    index = {"classes": {}, "images": {"x": {"setting": "outdoor"}, "y": {"setting": "indoor"}}}
    (root / "index.json").write_text(json.dumps(index))
    pred = tmp_path / "pred"
    (pred / "scene").mkdir(parents=True)
    half = gt.copy()
    half[:, :15][gt[:, :15] == CLASS_IDS["road"]] = CLASS_IDS["grass"]
    cv2.imwrite(str(pred / "scene" / "x.png"), gt)
    cv2.imwrite(str(pred / "scene" / "y.png"), half)
    (pred / "scene.jsonl").write_text(
        '{"name": "x", "setting": "outdoor"}\n{"name": "y", "setting": "outdoor"}\n'
    )
    res = evaluate_scene_parts(root, pred / "scene")
    assert res["iou"]["sky"] == 1.0
    assert res["iou"]["road"] == pytest.approx(300 / 400)
    assert res["iou"]["grass"] == 0.0
    assert res["setting"]["balanced_accuracy"] == pytest.approx(0.5)
    assert res["images"] == 2 and res["missing"] == []


def test_setting_is_also_reported_without_the_suspect_indoor_labels(tmp_path):
    root = tmp_path / "sp"
    (root / "labels").mkdir(parents=True)
    pred = tmp_path / "pred"
    (pred / "scene").mkdir(parents=True)
    gt = np.full((8, 8), CLASS_IDS["sky"], np.uint8)
    truth = {"x": "outdoor", "y": "indoor", "msrc_14_6_s": "indoor"}  # the last is a garden bench
    said = {"x": "outdoor", "y": "indoor", "msrc_14_6_s": "outdoor"}
    for name in truth:
        cv2.imwrite(str(root / "labels" / f"{name}.png"), gt)
        cv2.imwrite(str(pred / "scene" / f"{name}.png"), gt)
    (root / "index.json").write_text(json.dumps({"images": {n: {"setting": s} for n, s in truth.items()}}))
    (pred / "scene.jsonl").write_text(
        "".join(json.dumps({"name": n, "setting": s}) + "\n" for n, s in said.items())
    )
    res = evaluate_scene_parts(root, pred / "scene")
    assert res["setting"]["balanced_accuracy"] == pytest.approx(0.75)  # labels used as given
    assert res["setting_without_suspect"]["balanced_accuracy"] == pytest.approx(1.0)


def test_balanced_accuracy_ignores_unknown():
    truth = {"a": "indoor", "b": "outdoor", "c": "unknown", "d": "outdoor"}
    pred = {"a": "indoor", "b": "outdoor", "c": "indoor", "d": "indoor"}
    assert balanced_setting_accuracy(truth, pred)["balanced_accuracy"] == pytest.approx(0.75)


def test_bedroom_is_indoor_with_wall_above_floor():
    frame_path = _data_root() / "indoor-video" / "bedroom" / "00000.jpg"
    if not frame_path.is_file():
        pytest.skip(f"real data not found at {frame_path} (set MOTIONSCOPE_DATA)")
    result = recognise_scene(cv2.imread(str(frame_path)))
    assert result.setting == "indoor"
    rows = np.arange(result.map.shape[0])[:, None] * np.ones((1, result.map.shape[1]))
    wall_y = rows[result.map == CLASS_IDS["wall"]].mean()
    floor_y = rows[result.map == CLASS_IDS["floor"]].mean()
    assert wall_y < floor_y


def test_fastestdet_evidence_on_a_davis_frame():
    models = _models_root()
    frame_path = _data_root() / "davis2016-train" / "JPEGImages" / "480p" / "bus" / "00010.jpg"
    if not (models / "fastestdet" / "FastestDet.onnx").is_file() or not frame_path.is_file():
        pytest.skip("FastestDet model or DAVIS data not found")
    mask = cv2.imread(str(frame_path).replace("JPEGImages", "Annotations").replace(".jpg", ".png"), 0)
    ys, xs = np.nonzero(mask > 127)
    box = (float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1))
    rec = Recogniser(RecogniserSettings(models_dir=str(models), use_scene_model=False))
    out, _ = rec.recognise(cv2.imread(str(frame_path)), [Detection(box=box)], CameraMotion())
    assert out[0].label == "vehicle" and "learned-vehicle" in out[0].why


def test_scene_model_without_litert_is_a_clear_input_error():
    import importlib.util

    from motionscope.errors import InputError
    from motionscope.recognition.learned import load_scene_parser

    models = _models_root()
    if importlib.util.find_spec("ai_edge_litert") is not None:
        pytest.skip("ai-edge-litert is installed here")
    if not (models / "deeplabv3-mnv2-ade20k").is_dir():
        pytest.skip("ADE20K model folder not found")
    with pytest.raises(InputError, match="ai-edge-litert"):
        load_scene_parser(models)
    assert load_scene_parser(None) is None


def test_sky_blobs_inside_a_tree_crown_become_tree_but_open_sky_stays():
    from motionscope.recognition.learned import sky_holes_to_tree

    m = np.full((100, 100), CLASS_IDS["sky"], np.uint8)
    m[30:70, 20:80] = CLASS_IDS["tree"]
    m[45:50, 40:45] = CLASS_IDS["sky"]  # sky seen through the leaves
    m[80:100, :] = CLASS_IDS["road"]
    m[90:94, 10:14] = CLASS_IDS["sky"]  # a sky-coloured blob on the road is not in a crown
    out = sky_holes_to_tree(m)
    assert (out[45:50, 40:45] == CLASS_IDS["tree"]).all()
    assert (out[:30] == CLASS_IDS["sky"]).all()  # open sky touching the top is left alone
    assert (out[90:94, 10:14] == CLASS_IDS["sky"]).all()


def test_ade_outdoor_overrides_turn_street_walls_into_building():
    from motionscope.recognition.learned import ADE_OUTDOOR_OVERRIDES, ADE_TO_PART, ade_lookup_table

    names = ["other", "wall", "floor", "fence", "sky", "flower"]
    indoor = ade_lookup_table(names, ADE_TO_PART)
    outdoor = ade_lookup_table(names, {**ADE_TO_PART, **ADE_OUTDOOR_OVERRIDES})
    assert [int(v) for v in indoor] == [0, CLASS_IDS["wall"], CLASS_IDS["floor"], 12, CLASS_IDS["sky"], 12]
    assert outdoor[1] == CLASS_IDS["building"] and outdoor[2] == CLASS_IDS["road"]
    assert outdoor[3] == CLASS_IDS["other"]  # a fence is not a building


def test_ade_parser_keeps_the_aspect_ratio_and_maps_a_real_image():
    import importlib.util

    from motionscope.recognition.learned import load_scene_parser

    models = _models_root()
    image = _data_root() / "scene-parts" / "images" / "camvid_0001TP_006690.jpg"
    if importlib.util.find_spec("ai_edge_litert") is None:
        pytest.skip("ai-edge-litert is not installed (optional extra scene-model)")
    if not (models / "deeplabv3-mnv2-ade20k").is_dir() or not image.is_file():
        pytest.skip("ADE20K model folder or scene-parts data not found")
    parser = load_scene_parser(models)
    bgr = cv2.imread(str(image))
    ade = parser.classes(bgr)
    assert ade.shape == (385, 513)  # 480x360 scaled to 513 on the long side, padding cropped off
    part_map, setting, confidence = parser.parse(bgr)
    assert part_map.shape == bgr.shape[:2] and setting == "outdoor" and confidence > 0.5
    truth = cv2.imread(str(image).replace("images", "labels").replace(".jpg", ".png"), cv2.IMREAD_UNCHANGED)
    labelled = truth > 0
    assert (part_map[labelled] == truth[labelled]).mean() > 0.7  # most labelled pixels agree
    assert {"sky", "road", "building", "vehicle"} <= set(part_shares(part_map))


def test_combined_setting_is_indoor_when_either_source_says_so():
    from motionscope.recognition.learned import combine_settings

    assert combine_settings(("outdoor", 0.9), ("outdoor", 0.7)) == ("outdoor", pytest.approx(0.8))
    assert combine_settings(("outdoor", 0.9), ("indoor", 0.6)) == ("indoor", pytest.approx(0.6))
    assert combine_settings(("indoor", 0.8), ("indoor", 0.6)) == ("indoor", pytest.approx(0.7))


def test_recogniser_gives_cases_the_aspect_over_the_track():
    # A one-case base that names an object "animal" when its box is wide over the track.
    case_base = parse_case_base(
        {
            "labels": ["person", "animal"],
            "prior": {"person": 0.5, "animal": 0.0},
            "cases": [
                {
                    "name": "wide-over-track",
                    "conclusion": "animal",
                    "requires": ["track_aspect"],
                    "min_satisfied": 1,
                    "conditions": [{"feature": "track_aspect", "op": "<=", "value": 0.9}],
                }
            ],
        }
    )
    frame = _street()
    wide = Detection(box=(100, 150, 200, 200), track_id=3)  # aspect 0.5
    tall = Detection(box=(100, 100, 150, 200), track_id=3)  # aspect 2
    rec = Recogniser(RecogniserSettings(smoothing_window=1, shape_window=5), case_base=case_base)
    for _ in range(3):
        rec.recognise(frame, [wide], CameraMotion())
    out, _ = rec.recognise(frame, [tall], CameraMotion())
    assert out[0].label == "animal"  # median of 0.5, 0.5, 0.5, 2
    untracked, _ = rec.recognise(frame, [dataclasses.replace(tall, track_id=None)], CameraMotion())
    assert untracked[0].label == "person"  # no track, no track shape
    rec.reset()
    out, _ = rec.recognise(frame, [tall], CameraMotion())
    assert out[0].label == "person"  # history forgotten between sources
    one_frame = Recogniser(RecogniserSettings(smoothing_window=1, shape_window=1), case_base=case_base)
    for _ in range(3):
        one_frame.recognise(frame, [wide], CameraMotion())
    out, _ = one_frame.recognise(frame, [tall], CameraMotion())
    assert out[0].label == "person"


def test_track_shape_keeps_a_person_in_a_squat_frame():
    frame = _street()
    rec = Recogniser(RecogniserSettings(smoothing_window=1))  # no label smoothing: shape history only
    person = Detection(box=(200, 120, 225, 200), track_id=7)
    for _ in range(4):
        rec.recognise(frame, [person], CameraMotion())
    squat = Detection(box=(190, 160, 260, 215), track_id=7)
    out, _ = rec.recognise(frame, [squat], CameraMotion())
    assert out[0].label == "person" and "tall-over-track" in out[0].why
    alone, _ = Recogniser(RecogniserSettings(smoothing_window=1)).recognise(frame, [squat], CameraMotion())
    assert alone[0].label != "person"  # the same box without its track


def _pink_bedroom(height=240, width=426, seed=1):
    """A warm pink-white wall above a white bed: an indoor frame by its colours alone."""
    rng = np.random.default_rng(seed)
    img = np.zeros((height, width, 3), np.float32)
    img[: 2 * height // 3] = (222, 222, 240)  # BGR
    img[2 * height // 3 :] = (195, 200, 205)
    img += rng.normal(0, 2, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8)


def test_video_setting_is_decided_over_the_frames_so_far():
    frames = [_street(seed=k) for k in range(4)] + [_pink_bedroom()]
    assert recognise_scene(frames[-1]).setting == "indoor"  # alone, the last frame looks indoor
    rec = Recogniser(RecogniserSettings(use_object_model=False, scene_every_n_frames=1))
    scenes = [rec.recognise(f, [])[1] for f in frames]
    assert [s["setting"] for s in scenes] == ["outdoor"] * 5
    assert not {"wall", "ceiling", "floor"} & set(scenes[-1]["parts"])  # laid out as outdoors
    per_frame = Recogniser(
        RecogniserSettings(use_object_model=False, scene_every_n_frames=1, setting_memory=1)
    )
    assert [per_frame.recognise(f, [])[1]["setting"] for f in frames][-1] == "indoor"
    rec.reset()  # a new video starts afresh
    assert rec.recognise(frames[-1], [])[1]["setting"] == "indoor"


def test_setting_memory_must_be_positive():
    with pytest.raises(OptionError, match="setting_memory"):
        Recogniser(RecogniserSettings(use_object_model=False, setting_memory=0))
