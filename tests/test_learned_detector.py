"""The packaged FastestDet detector: shipped as package data, its runtimes, when it runs, and the CLI switches."""

from __future__ import annotations

import hashlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path
from types import SimpleNamespace

import cv2
import numpy as np
import pytest

from motionscope.cli.main import main
from motionscope.errors import OptionError
from motionscope.pipeline import Pipeline, PipelineSettings, check_settings
from motionscope.recognition.learned import (
    FastestDetector,
    LearnedBox,
    ObjectSettingEvidence,
    TrackObjectEvidence,
    box_evidence,
    crop_fits,
    detect_in_mosaic,
    learned_extent,
    object_crop,
    packaged_fastestdet,
    resolved_in_frame,
)
from motionscope.recognition.recogniser import Recogniser, RecogniserSettings
from motionscope.results import CameraMotion, Detection
from motionscope.synthetic import make_sequence
from tests.conftest import require_data

REPO = Path(__file__).resolve().parents[1]
#: sha256 of FastestDet.onnx as published in shared/models/README.md
FASTESTDET_SHA256 = "31cb14c017fce347cb4c846ec62fdf00d76bb3beecdf4be21e7116ac67feb880"
PACKAGED = ("FastestDet.onnx", "LICENSE.md", "coco.names")


@pytest.fixture
def pan_folder(tmp_path):
    folder = tmp_path / "clip"
    folder.mkdir()
    for i, f in enumerate(make_sequence(8, size=(320, 180), motion="pan", seed=5).frames):
        cv2.imwrite(str(folder / f"{i:05d}.png"), f)
    return folder


def _bus_frame() -> tuple[np.ndarray, tuple[float, float, float, float]]:
    """A DAVIS frame of a bus and the ground-truth box around it."""
    root = require_data("davis2016-train")
    frame = cv2.imread(str(root / "JPEGImages" / "480p" / "bus" / "00010.jpg"))
    mask = cv2.imread(str(root / "Annotations" / "480p" / "bus" / "00010.png"), cv2.IMREAD_GRAYSCALE)
    ys, xs = np.nonzero(mask > 127)
    return frame, (float(xs.min()), float(ys.min()), float(xs.max() + 1), float(ys.max() + 1))


def test_packaged_model_and_licence_are_found_with_importlib_resources():
    folder = packaged_fastestdet()
    for name in PACKAGED:
        assert folder.joinpath(name).is_file(), name
    assert hashlib.sha256(folder.joinpath("FastestDet.onnx").read_bytes()).hexdigest() == FASTESTDET_SHA256
    assert "BSD 3-Clause" in folder.joinpath("LICENSE.md").read_text(encoding="utf-8")
    names = folder.joinpath("coco.names").read_text(encoding="utf-8").split("\n")
    assert len([n for n in names if n.strip()]) == 80 and names[0] == "person"


def _copy_project(dst: Path) -> Path:
    """The files a build reads (pyproject.toml, README.md, src/), copied so a build writes nothing here."""
    dst.mkdir(parents=True)
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(REPO / name, dst / name)
    shutil.copytree(REPO / "src", dst / "src", ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
    return dst


def test_package_build_copies_the_model_and_its_licence(tmp_path):
    """What setuptools puts into a wheel or an install: the package's files after build_py."""
    project = _copy_project(tmp_path / "project")
    subprocess.run(
        [
            sys.executable,
            "-c",
            "import setuptools; setuptools.setup()",
            "-q",
            "build_py",
            "--build-lib",
            str(tmp_path / "lib"),
        ],
        cwd=project,
        check=True,
        capture_output=True,
    )
    built = tmp_path / "lib" / "motionscope" / "data" / "fastestdet"
    assert sorted(p.name for p in built.iterdir()) == sorted(PACKAGED)
    assert (built / "FastestDet.onnx").stat().st_size == packaged_fastestdet().joinpath(
        "FastestDet.onnx"
    ).stat().st_size


def test_model_outputs_are_already_sigmoid_and_softmax():
    """decode_fastestdet uses the objectness and class channels as they are: check the model applies them."""
    det = FastestDetector()
    out = det.forward(np.random.default_rng(0).integers(0, 255, (240, 320, 3), dtype=np.uint8))
    assert out.shape == (1, 85, 22, 22)
    assert 0.0 <= out[0, 0].min() and out[0, 0].max() <= 1.0
    np.testing.assert_allclose(out[0, 5:].sum(axis=0), 1.0, atol=1e-3)


def test_onnxruntime_and_opencv_give_the_same_output():
    frame = np.random.default_rng(1).integers(0, 255, (360, 640, 3), dtype=np.uint8)
    a = FastestDetector(runtime="onnxruntime", threads=1).forward(frame)
    b = FastestDetector(runtime="opencv").forward(frame)
    np.testing.assert_allclose(a, b, atol=1e-3)


def test_packaged_detector_finds_the_bus():
    frame, box = _bus_frame()
    found = FastestDetector(threads=1).detect(frame)
    assert found and found[0].label == "vehicle"
    assert box_evidence(box, found)["vehicle"] > 0.3


def test_default_recogniser_uses_the_packaged_model_and_heuristics_switch_leaves_it_out():
    frame, box = _bus_frame()
    learned = Recogniser(RecogniserSettings(threads=1))
    out, _ = learned.recognise(frame, [Detection(box=box, track_id=1)], CameraMotion())
    assert out[0].label == "vehicle" and "learned-vehicle" in out[0].why
    assert learned.last_timings_ms["learned"] > 0
    heuristics = Recogniser(RecogniserSettings(use_object_model=False))
    out, _ = heuristics.recognise(frame, [Detection(box=box, track_id=1)], CameraMotion())
    assert heuristics.object_model is None and "learned" not in out[0].why


class _CountingModel:
    """Stands in for FastestDetector: a 30x90 person box at the centre of what it is shown; counts calls."""

    def __init__(self):
        self.calls = 0
        self.shapes = []

    def detect(self, image):
        self.calls += 1
        self.shapes.append(image.shape[:2])
        h, w = image.shape[:2]
        return [LearnedBox((w / 2 - 15, h / 2 - 45, w / 2 + 15, h / 2 + 45), "person", "person", 0.9)]


class _TileModel:
    """Stands in for FastestDetector on a mosaic: fixed boxes in mosaic pixels; records what it is shown."""

    input_size = 352

    def __init__(self, boxes):
        self.boxes = boxes
        self.shapes = []

    def detect(self, image):
        self.shapes.append(image.shape[:2])
        return [LearnedBox(b, "car", "vehicle", 0.8) for b in self.boxes]


def test_detect_in_mosaic_maps_each_tile_back_to_its_window():
    frame = np.zeros((240, 426, 3), np.uint8)
    windows = [(100, 50, 164, 114), (300, 100, 420, 220)]
    model = _TileModel([(44, 44, 132, 132), (220, 20, 308, 190), (200, 200, 300, 300)])
    found = detect_in_mosaic(model, frame, windows)
    assert model.shapes == [(352, 352)]  # one forward for both
    assert [b.box for b in found[:1]] == [pytest.approx((116, 66, 148, 98))]  # tile 0: 64 px in 176
    # tile 1: 120 px window in 176 px, the box clipped at the tile's bottom edge (176)
    assert found[1].box == pytest.approx((330, 100 + 20 * 120 / 176, 390, 220))
    assert len(found) == 2  # the box in the empty bottom-right tile is nobody's


def test_one_look_takes_up_to_four_tracks_through_a_mosaic():
    from tests.test_recognition import _street

    near = [Detection(box=(200, 120, 225, 200), track_id=1), Detection(box=(40, 150, 70, 230), track_id=2)]
    for tiles, shapes, looked in ((4, [(352, 352)], [1, 1]), (1, [(120, 120)], [0, 1])):  # 1: the larger
        rec = Recogniser(RecogniserSettings(object_view="crop", object_tiles=tiles))
        rec.object_model = model = _CountingModel()
        rec.recognise(_street(), near, CameraMotion())
        assert model.shapes == shapes
        assert [rec.object_evidence.runs(d) for d in near] == looked
    with pytest.raises(OptionError, match="object_tiles"):
        Recogniser(RecogniserSettings(object_tiles=2))


def _run_schedule(schedule: TrackObjectEvidence, frames: list[list[Detection]]) -> list[tuple[int, int]]:
    ran = []
    for n, dets in enumerate(frames):
        target = schedule.choose(n, dets)
        if target is not None:
            schedule.update(n, [target], [])
            ran.append((n, target.track_id))
    return ran


def test_schedule_looks_at_a_new_track_first_then_at_the_oldest_evidence():
    one = Detection(box=(10, 10, 50, 110), track_id=1)
    two = Detection(box=(200, 10, 240, 110), track_id=2)
    frames = [[one]] * 5 + [[one, two]] * 15 + [[]] * 10 + [[one]] * 3
    ran = _run_schedule(TrackObjectEvidence(every_n_frames=8, min_gap=4), frames)
    # 0: track 1 is new; 5: track 2 is new; then each track when its evidence is 8 frames old, never
    # two runs within 4 frames; nothing while there are no detections; 30: track 1 is overdue.
    assert ran == [(0, 1), (5, 2), (9, 1), (13, 2), (17, 1), (30, 1)]


def test_schedule_min_gap_bounds_a_flickering_tracker():
    frames = [[Detection(box=(10, 10, 50, 110), track_id=k)] for k in range(40)]  # a new id every frame
    ran = _run_schedule(TrackObjectEvidence(every_n_frames=8, min_gap=4), frames)
    assert [n for n, _ in ran] == list(range(0, 40, 4))


def test_a_track_whose_box_changed_is_looked_at_again_and_loses_its_old_evidence():
    schedule = TrackObjectEvidence(every_n_frames=50, min_gap=2)
    small = Detection(box=(100, 100, 140, 140), track_id=1)
    merged = Detection(box=(100, 100, 300, 200), track_id=1)  # two tracks merged under one id
    schedule.update(0, [small], [LearnedBox((100, 100, 140, 140), "car", "vehicle", 0.8)])
    assert schedule.choose(3, [small]) is None  # same box, evidence only 3 frames old
    assert schedule.evidence(3, small)["vehicle"] == pytest.approx(0.8)
    assert schedule.choose(3, [merged]) is merged
    horse = [LearnedBox((100, 100, 300, 200), "horse", "animal", 0.7)]
    schedule.update(3, [merged], horse)
    ev = schedule.evidence(3, merged)
    assert ev["animal"] == pytest.approx(0.7) and ev["vehicle"] == 0.0  # the car's run is not averaged in


def test_track_evidence_is_the_mean_of_its_last_runs_and_untracked_boxes_use_the_last_run():
    schedule = TrackObjectEvidence(every_n_frames=1, history=2)
    track = Detection(box=(10, 10, 50, 110), track_id=1)
    person = [LearnedBox((10, 10, 50, 110), "person", "person", 0.8)]
    schedule.update(0, [track], person)
    assert schedule.evidence(0, track)["person"] == pytest.approx(0.8)
    schedule.update(1, [track], [])  # a missed forward
    assert schedule.evidence(1, track)["person"] == pytest.approx(0.4)  # (0.8 + 0) / 2
    schedule.update(2, [track], [])
    assert schedule.evidence(2, track)["person"] == pytest.approx(0.0)  # history 2: the first run is gone
    schedule.update(3, [track], person)
    untracked = Detection(box=(12, 12, 50, 108))
    assert schedule.evidence(4, untracked)["person"] > 0.6
    assert TrackObjectEvidence().evidence(0, untracked) is None  # no run yet: no learned evidence


def test_the_learned_extent_is_a_box_of_a_moving_class_that_holds_the_motion_box():
    flank = (110, 95, 210, 170)  # what motion found of a slowly walking rhino (IoU 0.45)
    rhino = LearnedBox((80, 80, 230, 190), "elephant", "animal", 0.7)
    assert learned_extent(flank, [rhino]) == pytest.approx(rhino.box)
    rider = LearnedBox((140, 105, 170, 150), "person", "person", 0.9)  # inside the motion box: a part
    far = LearnedBox((0, 0, 400, 300), "person", "person", 0.9)  # holds it, but agrees too little (IoU 0.04)
    weak = LearnedBox(rhino.box, "elephant", "animal", 0.3)
    bench = LearnedBox(rhino.box, "bench", "other", 0.9)
    assert learned_extent(flank, [rider, far, weak, bench]) is None
    assert learned_extent(flank, [rider, rhino, far]) == pytest.approx(rhino.box)


def test_a_looser_box_around_the_object_is_not_its_extent():
    # davis2016-train rollerblade at 12 fps, frame 9: the skater's motion box, FastestDet's box of
    # her (IoU 0.53, holds 0.76 of the motion box) and a weaker, 2.3x wider person box around both.
    motion = (333, 13, 473, 253)
    skater = LearnedBox((366, 9, 517, 279), "person", "person", 0.69)
    duplicate = LearnedBox((236, 11, 585, 301), "person", "person", 0.44)
    assert learned_extent(motion, [duplicate]) == pytest.approx(duplicate.box)  # alone, it holds the box
    assert learned_extent(motion, [skater, duplicate]) is None  # the object's own box does not
    assert learned_extent((370, 20, 500, 260), [skater, duplicate]) == pytest.approx(skater.box)


def test_a_tracks_extent_is_carried_between_looks_with_its_motion_box():
    schedule = TrackObjectEvidence(every_n_frames=8, min_gap=4, extend=(0.3, 0.85, 0.4))
    flank = Detection(box=(110, 95, 210, 170), track_id=1)
    schedule.update(0, [flank], [LearnedBox((80, 80, 230, 190), "elephant", "animal", 0.7)])
    assert schedule.extended_box(flank, (640, 360)) == pytest.approx((80, 80, 230, 190))
    moved = Detection(box=(120, 99, 220, 174), track_id=1)  # 3 frames on: the box moved, same size
    assert schedule.extended_box(moved, (640, 360)) == pytest.approx((90, 84, 240, 194))
    at_edge = Detection(box=(540, 99, 640, 174), track_id=1)
    assert schedule.extended_box(at_edge, (640, 360))[2] == 640  # clipped to the frame
    other = Detection(box=(120, 100, 320, 300), track_id=1)  # its box changed shape: not that object now
    assert schedule.extended_box(other, (640, 360)) is None
    assert schedule.extended_box(Detection(box=flank.box, track_id=2), (640, 360)) is None  # never looked at
    schedule.update(8, [moved], [])  # the next look sees no such box: the extent is dropped
    assert schedule.extended_box(moved, (640, 360)) is None
    assert TrackObjectEvidence().extended_box(flank, (640, 360)) is None  # off unless asked for


def test_the_recogniser_reports_the_grown_box_and_classifies_the_motion_box():
    from tests.test_recognition import _street

    class _RhinoModel:
        def detect(self, image):
            return [LearnedBox((80, 80, 230, 190), "elephant", "animal", 0.7)]

    flank = Detection(box=(110, 95, 210, 170), track_id=1)
    grown, kept = (
        Recogniser(RecogniserSettings(object_view="frame", object_extent=extent)) for extent in (True, False)
    )
    for rec in (grown, kept):
        rec.object_model = _RhinoModel()
    out, _ = grown.recognise(_street(), [flank], CameraMotion())
    plain, _ = kept.recognise(_street(), [flank], CameraMotion())
    assert out[0].box == pytest.approx((80, 80, 230, 190)) and "box grown" in out[0].why
    assert plain[0].box == flank.box and "box grown" not in plain[0].why
    assert out[0].label == plain[0].label and out[0].label_scores == plain[0].label_scores


def test_a_whole_frame_run_counts_only_for_the_tracks_it_resolves():
    schedule = TrackObjectEvidence()
    car = Detection(box=(600, 250, 650, 277), track_id=1)  # 14x13 px once 1280x720 is squashed to 352
    bus = Detection(box=(300, 200, 700, 420), track_id=2)  # 110x108 px there
    pole = Detection(box=(100, 0, 120, 700), track_id=3)  # thin, but its crop does not fit the frame
    found = [LearnedBox(d.box, "person", "person", 0.6) for d in (car, bus, pole)]
    assert not resolved_in_frame((1280, 720), car.box) and resolved_in_frame((1280, 720), bus.box)
    schedule.update(0, [car, bus, pole], found, frame_size=(1280, 720))
    assert schedule.own_evidence(0, car) is None  # left to a look at its crop
    assert schedule.own_evidence(0, bus)["person"] == pytest.approx(0.6)
    assert schedule.own_evidence(0, pole)["person"] == pytest.approx(0.6)
    assert schedule.evidence(0, car)["person"] > 0  # until then the last run's boxes speak for it
    schedule.update(4, [car], found)  # a crop look (no frame size) counts for the track it looked at
    assert schedule.own_evidence(4, car)["person"] == pytest.approx(0.6)


def test_a_moving_track_keeps_its_evidence_and_a_resized_one_loses_it():
    schedule = TrackObjectEvidence(every_n_frames=50, min_gap=1)
    car = Detection(box=(100, 100, 140, 130), track_id=1)
    schedule.update(0, [car], [LearnedBox(car.box, "car", "vehicle", 0.8)])
    moved = Detection(box=(130, 110, 170, 140), track_id=1)  # IoU 0.2 with the looked-at box, same extent
    assert schedule.own_evidence(1, moved)["vehicle"] == pytest.approx(0.8)
    assert schedule.choose(1, [moved]) is None
    grown = Detection(box=(100, 100, 180, 160), track_id=1)  # another object merged in
    assert schedule.own_evidence(1, grown) is None and schedule.choose(1, [grown]) is grown


def test_the_track_waiting_longest_for_a_look_goes_first():
    schedule = TrackObjectEvidence(every_n_frames=50, min_gap=1)
    big = Detection(box=(0, 0, 200, 200), track_id=1)
    schedule.update(0, [big], [])
    big_changed = Detection(box=(0, 0, 300, 200), track_id=1)  # stale again
    small_new = Detection(box=(400, 400, 420, 420), track_id=2)
    assert schedule.choose(1, [big_changed, small_new]) is small_new  # never looked at, though smaller
    unresolved = Detection(box=(600, 300, 620, 320), track_id=3)
    resolved = Detection(box=(100, 100, 400, 400), track_id=4)
    # of the tracks never looked at, the one a whole-frame run cannot resolve first
    assert schedule.choose(2, [resolved, unresolved], (1280, 720)) is unresolved
    assert schedule.choose(2, [resolved, unresolved]) is resolved  # without the frame size: the largest


@pytest.mark.parametrize(
    "box, window",
    [
        ((200, 120, 225, 200), (152, 100, 272, 220)),  # 1.5x the longer side, centred
        ((0, 0, 20, 10), (0, 0, 64, 64)),  # at least 64 px, shifted into the frame
        ((400, 200, 420, 240), (362, 176, 426, 240)),  # shifted in from the bottom-right corner
        ((0, 0, 426, 240), (0, 0, 426, 240)),  # larger than the frame: the frame
    ],
)
def test_object_crop_is_a_square_window_around_the_box_inside_the_frame(box, window):
    got = object_crop((426, 240), box)
    assert got == pytest.approx(window, abs=1)
    assert 0 <= got[0] < got[2] <= 426 and 0 <= got[1] < got[3] <= 240


def test_auto_view_crops_a_box_whose_window_fits_and_looks_at_the_whole_frame_otherwise():
    from tests.test_recognition import _street

    assert crop_fits((426, 240), (200, 120, 225, 200)) and not crop_fits((426, 240), (100, 40, 300, 200))
    rec = Recogniser(RecogniserSettings(object_min_gap=1))  # object_view="auto" by default
    rec.object_model = model = _CountingModel()
    rec.recognise(_street(), [Detection(box=(200, 120, 225, 200), track_id=1)], CameraMotion())
    rec.recognise(_street(), [Detection(box=(100, 40, 300, 200), track_id=2)], CameraMotion())
    assert model.shapes == [(120, 120), (240, 426)]


def test_recogniser_runs_the_model_on_the_track_crop_and_reuses_its_evidence():
    from tests.test_recognition import _street

    rec = Recogniser(RecogniserSettings(object_every_n_frames=5, smoothing_window=1, object_view="crop"))
    rec.object_model = model = _CountingModel()
    det = Detection(box=(200, 120, 225, 200), track_id=3)
    labels = [rec.recognise(_street(), [det], CameraMotion())[0][0] for _ in range(11)]
    assert model.calls == 3 and model.shapes == [(120, 120)] * 3  # frames 0, 5, 10, on the 120 px crop
    assert all(d.label == "person" and "learned-person" in d.why for d in labels)
    assert rec.last_timings_ms["learned"] > 0  # frame 10 ran the model


@pytest.mark.parametrize("sightings", [True, False])
def test_a_crop_look_places_the_cues_track_on_what_it_sees(sightings):
    from motionscope.recognition.motion_cue import LearnedTrack
    from tests.test_recognition import _street

    settings = RecogniserSettings(object_view="crop", cue_crop_sightings=sightings)
    rec = Recogniser(settings)
    rec.object_model = _CountingModel()  # a 30x90 person at the middle of the 120 px crop
    drifted = (205.0, 118.0, 235.0, 208.0)  # the cue's box of the person, moved off it by the flow
    rec.learned_tracks.tracks[1_000_000] = LearnedTrack(1_000_000, drifted, "person", 0.5, [], missed=1)
    rec.recognise(_street(), [Detection(box=(200, 120, 225, 200), track_id=3)], CameraMotion())
    track = rec.learned_tracks.tracks[1_000_000]
    if sightings:
        assert track.box == pytest.approx((197.5, 115.0, 227.5, 205.0), abs=1) and track.missed == 0
    else:
        assert track.box == drifted and track.missed == 1
    assert track.score == 0.5


def test_alternate_view_looks_at_the_crop_then_the_whole_frame():
    from tests.test_recognition import _street

    rec = Recogniser(RecogniserSettings(object_every_n_frames=4, object_view="alternate"))
    rec.object_model = model = _CountingModel()
    # boxes the whole frame resolves (two grid cells across when squashed), so its run counts for them
    first = Detection(box=(200, 100, 245, 180), track_id=1)
    second = Detection(box=(40, 150, 85, 230), track_id=2)
    for n in range(9):
        rec.recognise(_street(), [first, second] if n >= 4 else [first], CameraMotion())
    # 0: track 1's crop; 4: track 2 is new, its crop; 8: track 1's second look, the whole frame
    assert model.shapes == [(120, 120), (120, 120), (240, 426)]
    assert rec.object_evidence.runs(first) == 2 and rec.object_evidence.runs(second) == 2


def test_set_routes_recogniser_settings_and_rejects_bad_ones():
    pipe = Pipeline(PipelineSettings(overrides={"use_scene_model": "true", "object_every_n_frames": "4"}))
    assert pipe.recogniser.settings.use_scene_model and pipe.recogniser.object_evidence.every_n_frames == 4
    with pytest.raises(OptionError, match="object_every_n_frames"):
        Pipeline(PipelineSettings(overrides={"object_every_n_frames": "0"}))
    with pytest.raises(OptionError, match="object_runtime"):
        Pipeline(PipelineSettings(overrides={"object_runtime": "tensorflow"}))
    with pytest.raises(OptionError, match="unknown setting"):
        Pipeline(PipelineSettings(overrides={"no_such_setting": "1"}))
    check_settings(
        PipelineSettings(overrides={"object_view": "frame", "z_high": "4.5"})
    )  # batch checks this way
    with pytest.raises(OptionError, match="object_view"):
        check_settings(PipelineSettings(overrides={"object_view": "everything"}))
    assert Pipeline(PipelineSettings(recogniser="heuristics")).recogniser.object_model is None
    with pytest.raises(OptionError, match="--models"):
        Pipeline(PipelineSettings(recogniser="heuristics", models_dir="x"))
    # with recognition off a recognition setting would be dropped without a word; profile keys still work
    with pytest.raises(OptionError, match="cue_z: a recognition setting, but recognition is off"):
        check_settings(PipelineSettings(recognise=False, overrides={"cue_z": "7", "z_high": "4.5"}))
    with pytest.raises(OptionError, match="recognition is off"):
        Pipeline(PipelineSettings(recognise=False, overrides={"cue_z": "7"}))
    assert Pipeline(PipelineSettings(recognise=False, overrides={"z_high": "4.5"})).recogniser is None


def _fake_models(root: Path) -> Path:
    """A models folder with an ADE20K entry (unreadable as a model) and a copy of FastestDet."""
    ade = root / "deeplabv3-mnv2-ade20k"
    ade.mkdir(parents=True)
    (ade / "deeplabv3_mobilenetv2_ade20k.tflite").write_bytes(b"not a model")
    (ade / "labels.txt").write_text("0 wall\n", encoding="utf-8")
    fd = root / "fastestdet"
    fd.mkdir()
    for name in PACKAGED:
        (fd / name).write_bytes(packaged_fastestdet().joinpath(name).read_bytes())
    return root


def test_detect_models_uses_the_folder_and_says_in_one_line_when_litert_is_missing(
    pan_folder, tmp_path, capsys
):
    if importlib.util.find_spec("ai_edge_litert") is not None:
        pytest.skip("ai-edge-litert is installed here: the missing-package line cannot be shown")
    models = _fake_models(tmp_path / "models")
    out = tmp_path / "run"
    code = main(
        ["detect", str(pan_folder), "--out", str(out), "--quiet", "--models", str(models), "--threads", "1"]
    )
    err = capsys.readouterr().err
    assert code == 0, err
    lines = [line for line in err.splitlines() if "ai-edge-litert" in line]
    assert len(lines) == 1 and lines[0].startswith("motionscope: warning:")
    summary = json.loads((out / "summary.json").read_text())
    assert any("ai-edge-litert" in w for w in summary["warnings"])
    assert "learned" in summary["stages_median_ms"] and "cue" in summary["stages_median_ms"]


def test_detect_recogniser_heuristics_gives_no_learned_reasons(pan_folder, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["detect", str(pan_folder), "--out", str(out), "--quiet", "--recogniser", "heuristics"]) == 0
    capsys.readouterr()
    rows = [json.loads(line) for line in (out / "detections.jsonl").read_text().splitlines()]
    whys = [d["why"] for r in rows for d in r["detections"]]
    assert whys and not any("learned" in w for w in whys)
    assert main(["detect", str(pan_folder), "--out", str(out), "--recogniser", "colour"]) == 2
    assert "--recogniser" in capsys.readouterr().err


@pytest.mark.slow
def test_pip_install_into_a_fresh_venv_ships_a_working_detector(tmp_path):
    """Really install the package (no path to any model given) and run the packaged detector from it.

    The venv sees this interpreter's site-packages for NumPy, OpenCV and onnxruntime (no downloads of
    those); the package itself is built from a copy of pyproject.toml, README.md and src/ (the build
    writes nothing into the repository) and installed into the venv's own
    site-packages, which come first on its path. pip fetches the build backend (setuptools, wheel).
    """
    env_dir = tmp_path / "venv"
    venv.create(env_dir, system_site_packages=True, with_pip=True)
    python = env_dir / ("Scripts" if os.name == "nt" else "bin") / "python"
    install = subprocess.run(
        [
            str(python),
            "-m",
            "pip",
            "install",
            "--no-deps",
            "--quiet",
            str(_copy_project(tmp_path / "project")),
        ],
        capture_output=True,
        text=True,
    )
    if install.returncode and (
        "connection" in install.stderr.lower() or "no matching distribution" in install.stderr.lower()
    ):
        pytest.skip(f"pip could not fetch the build backend: {install.stderr.strip().splitlines()[-1]}")
    assert install.returncode == 0, install.stderr
    probe = (
        "import json, numpy as np, motionscope\n"
        "from motionscope.recognition.learned import FastestDetector\n"
        "d = FastestDetector(threads=1)\n"
        "out = d.forward(np.zeros((240, 320, 3), np.uint8))\n"
        "print(json.dumps({'package': motionscope.__file__, 'model': d.source, 'shape': list(out.shape)}))\n"
    )
    run = subprocess.run(
        [str(python), "-c", probe],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        env={k: v for k, v in os.environ.items() if k != "PYTHONPATH"},
    )
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout.strip().splitlines()[-1])
    assert Path(found["package"]).resolve().is_relative_to(env_dir.resolve())
    assert Path(found["model"]).resolve().is_relative_to(env_dir.resolve())
    assert found["shape"] == [1, 85, 22, 22]


def test_each_profile_has_its_own_recogniser_unless_told():
    """The thesis profile keeps the thesis's heuristics; the default profile uses the learned detector."""
    from motionscope.engine import EngineSettings

    assert EngineSettings(profile="thesis").recogniser == "heuristics"
    assert EngineSettings(profile="default").recogniser == "learned"
    assert EngineSettings(profile="thesis", recogniser="learned").recogniser == "learned"
    assert EngineSettings(profile="default", recogniser="heuristics").recogniser == "heuristics"
    assert EngineSettings(profile="thesis", models_dir="models").recogniser == "learned"


def test_the_objects_found_speak_for_the_setting_in_proportion_to_how_many_agree():
    evidence = ObjectSettingEvidence(weight=0.5, prior=5.0, min_score=0.5)
    assert evidence.evidence == 0.0
    cow, bed, person = ("cow", "animal"), ("bed", "other"), ("person", "person")
    box = (0.0, 0.0, 10.0, 10.0)
    evidence.observe([LearnedBox(box, name, label, 0.8) for name, label in (cow, cow, cow, person, bed)])
    evidence.observe([LearnedBox(box, "cow", "animal", 0.3)])  # not confident: no evidence
    assert (evidence.outdoor, evidence.indoor) == (3, 1)
    assert evidence.evidence == pytest.approx(0.5 * (3 - 1) / (3 + 1 + 5))
    evidence.reset()
    assert evidence.evidence == 0.0


def test_the_objects_of_whole_frame_runs_turn_a_video_the_colours_call_indoor_outdoor():
    from tests.test_motion_cue import StubCue

    class _Cows:
        def detect(self, image):
            return [
                LearnedBox((20.0 * k, 150.0, 20.0 * k + 18, 170.0), "cow", "animal", 0.8) for k in range(10)
            ]

    frame = np.zeros((240, 320, 3), np.uint8)
    frame[:] = (60, 90, 120)  # brown earth under a white top: indoors by its colours
    frame[:72] = (200, 200, 200)
    settings = {}
    for weight in (1.0, 0.0):
        rec = Recogniser(RecogniserSettings(object_setting_weight=weight, scene_every_n_frames=5))
        rec.object_model, rec.learned_tracks = _Cows(), StubCue()  # the cue finds nothing
        settings[weight] = [
            rec.recognise(frame, [], CameraMotion(), motion=SimpleNamespace(scale=(1.0, 1.0)))[1]["setting"]
            for _ in range(6)
        ]
    # frame 0's whole-frame run counts from the next scene refresh (frame 5) on
    assert settings[1.0] == ["indoor"] * 5 + ["outdoor"]
    assert settings[0.0] == ["indoor"] * 6
    with pytest.raises(OptionError):
        Recogniser(RecogniserSettings(object_setting_weight=-1.0))
    with pytest.raises(OptionError, match="--set threads: must be at most"):  # as --threads is
        Recogniser(RecogniserSettings(threads=100_000))


def test_a_models_folder_without_models_says_so_and_contradictions_are_refused(tmp_path, capsys):
    import motionscope as ms
    from motionscope.errors import OptionError

    frames = [np.zeros((48, 64, 3), np.uint8)] * 3
    (tmp_path / "notes.txt").write_text("no models here")
    list(ms.detect(frames, models_dir=str(tmp_path)))  # it ran on the packaged model without a word
    assert capsys.readouterr().err.count("holds neither FastestDet") == 1  # (once, not four times)
    with pytest.raises(OptionError, match="give --models or --set models_dir, not both"):
        ms.detect(frames, models_dir=str(tmp_path), overrides={"models_dir": str(tmp_path)})
    with pytest.raises(OptionError, match="cannot go with --recogniser heuristics"):
        ms.detect(frames, recogniser="heuristics", overrides={"models_dir": str(tmp_path)})


def test_a_class_list_that_does_not_fit_the_model_is_refused(tmp_path):
    pytest.importorskip("onnxruntime", reason="onnxruntime not installed")
    from motionscope.errors import InputError
    from motionscope.recognition.learned import FastestDetector, packaged_fastestdet

    packaged = packaged_fastestdet()
    (tmp_path / "FastestDet.onnx").write_bytes(packaged.joinpath("FastestDet.onnx").read_bytes())
    names = packaged.joinpath("coco.names").read_text().splitlines()
    (tmp_path / "coco.names").write_text("\n".join(names[:5]) + "\n")  # the bus (class 5) lost its name
    with pytest.raises(InputError, match="5 class names, but the model scores 80 classes"):
        FastestDetector(tmp_path)


def test_recogniser_settings_name_themselves_and_need_what_they_act_on():
    import motionscope as ms
    from motionscope.errors import OptionError

    frames = [np.zeros((48, 64, 3), np.uint8)] * 3
    with pytest.raises(OptionError, match="--set scene_width: must be >= 16, got 8"):  # it named threads
        ms.detect(frames, overrides={"scene_width": 8})
    with pytest.raises(OptionError, match="scene_model_alone .* needs --models DIR"):  # it did nothing
        ms.detect(frames, overrides={"scene_model_alone": True})
