"""The engine yields one result type; writers are sinks attached to it; the scene is a typed value."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

import motionscope as ms
from motionscope.engine import Engine, EngineSettings
from motionscope.errors import InputError
from motionscope.outputs.sinks import JsonlSink, MaskSink, RunEnd, Sink
from motionscope.pipeline import OutputOptions, detect_to_folder
from motionscope.results import Detection, FrameResult, Scene, read_jsonl
from motionscope.sources import open_source


class Recorder:
    """A sink that remembers what it was given."""

    def __init__(self, fail_at: int | None = None):
        self.events: list = []
        self.fail_at = fail_at

    def open(self, run):
        self.events.append(("open", run.input))

    def write(self, result, frame):
        if self.fail_at is not None and result.frame_index == self.fail_at:
            raise InputError("bad frame")
        assert frame.image.shape[:2] == (result.height, result.width)
        self.events.append(("write", result.frame_index))

    def close(self, end: RunEnd):
        self.events.append(("close", end.status, end.frames))


def test_engine_run_yields_frame_results_with_their_masks(difference_profile, image_folder, tmp_path):
    results = list(Engine(EngineSettings(max_side=48)).run(open_source(image_folder)))
    assert all(isinstance(r, FrameResult) for r in results)
    r = results[3]
    assert r.mask.shape == (64, 96) and r.mask.max() == 255  # source size although processed at 48 px
    for d in r.detections:
        x1, y1, x2, y2 = d.pixel_box(r.width, r.height)
        assert d.mask.shape == (y2 - y1, x2 - x1)
        assert np.array_equal(d.mask, r.mask[y1:y2, x1:x2])
        full = d.full_mask(r.width, r.height)
        assert full.shape == (64, 96) and full.sum() == (d.mask > 0).sum()
    assert "mask" not in r.to_json()  # arrays never go into JSON
    # The same frame mask is what a results folder's masks/ holds, byte for byte.
    detect_to_folder(
        str(image_folder), tmp_path, EngineSettings(max_side=48), OutputOptions(masks=True, progress="quiet")
    )
    written = cv2.imread(str(tmp_path / "masks" / f"{r.frame_name}.png"), cv2.IMREAD_UNCHANGED)
    assert np.array_equal(written, r.mask)
    assert [x.detections for x in read_jsonl(tmp_path / "detections.jsonl")] == [
        x.detections for x in results
    ]


def test_api_detect_and_folder_runs_agree_through_one_engine(difference_profile, image_folder, tmp_path):
    detect_to_folder(str(image_folder), tmp_path, EngineSettings(), OutputOptions(progress="quiet"))
    live = [r.to_dict() for r in ms.detect(image_folder)]
    on_disk = [r.to_dict() for r in ms.read_results(tmp_path)]
    for a, b in zip(live, on_disk, strict=True):
        a.pop("timings_ms"), b.pop("timings_ms")
    assert live == on_disk
    assert ms.detect(image_folder).engine.detector is not None


def test_sinks_are_opened_written_in_order_and_closed_with_the_ending(
    difference_profile, image_folder, tmp_path
):
    rec = Recorder()
    assert isinstance(rec, Sink)
    end = Engine().run_into(open_source(image_folder), [rec])
    assert end.status == "done" and end.frames == 6
    assert rec.events[0][0] == "open" and rec.events[-1] == ("close", "done", 6)
    assert [e[1] for e in rec.events if e[0] == "write"] == list(range(6))


def test_a_failing_sink_ends_the_run_and_every_sink_is_closed(difference_profile, image_folder, tmp_path):
    failing, after = Recorder(fail_at=2), Recorder()
    jsonl = JsonlSink(tmp_path / "d.jsonl")
    with pytest.raises(InputError, match="bad frame"):
        Engine().run_into(open_source(image_folder), [MaskSink(tmp_path / "m"), failing, jsonl, after])
    assert failing.events[-1] == ("close", "error", 2) and after.events[-1] == ("close", "error", 2)
    assert len(read_jsonl(tmp_path / "d.jsonl")) == 2  # frames 0 and 1 were written whole


def test_one_frame_is_an_error_for_motion_but_not_for_scenes(difference_profile, tmp_path):
    folder = tmp_path / "one"
    folder.mkdir()
    cv2.imwrite(str(folder / "a.png"), np.full((40, 60, 3), 128, np.uint8))
    with pytest.raises(InputError, match="only one frame"):
        Engine().run_into(open_source(folder), [Recorder()])

    class Flat:
        def analyse(self, bgr):
            return Scene(
                setting="indoor",
                setting_confidence=0.75,
                parts={"wall": 1.0},
                map=np.ones(bgr.shape[:2], np.uint8),
            )

    rec = Recorder()
    assert Engine(scene_analyser=Flat()).run_into(open_source(folder), [rec]).frames == 1
    (result,) = Engine(scene_analyser=Flat()).run(open_source(folder))
    assert result.detections == [] and result.scene.setting == "indoor" and result.scene.map.shape == (40, 60)


def test_scene_is_typed_and_serialises_to_the_same_json():
    d = {"setting": "outdoor", "setting_confidence": 0.9, "parts": {"sky": 0.3, "road": 0.25}}
    scene = Scene.from_dict(d)
    assert (
        scene.setting == "outdoor"
        and scene.setting_confidence == 0.9
        and scene.parts == {"sky": 0.3, "road": 0.25}
    )
    assert scene.to_dict() == d and list(scene.to_dict()) == list(d)
    assert (
        scene == d and dict(scene) == d and scene["setting"] == "outdoor" and scene.get("parts") == d["parts"]
    )
    assert Scene().to_dict() == {} and not Scene()  # frames without recognition: "scene": {}
    result = FrameResult(0, "a", 10, 10, scene=d)  # a dict is taken as a Scene
    assert isinstance(result.scene, Scene)
    line = result.to_json()
    assert json.loads(line)["scene"] == d
    assert FrameResult.from_json(line) == result
    extra = Scene.from_dict({"weather": "rain", **d})
    assert list(extra.to_dict()) == ["weather", "setting", "setting_confidence", "parts"]
    assert json.loads(scene.to_record("img"))["setting_confidence"] == 0.9


def test_masks_do_not_change_equality_or_json():
    a = Detection(box=(1, 2, 5, 6), mask=np.full((4, 4), 255, np.uint8))
    b = Detection(box=(1, 2, 5, 6))
    assert a == b and a.to_dict() == b.to_dict()
    assert a.scaled(2, 2).mask is None  # a mask is per size
    assert b.full_mask(10, 10) is None


def test_detection_masks_reach_supervision_and_come_back(difference_profile, image_folder):
    pytest.importorskip(
        "supervision", reason="supervision not installed (pip install 'motionscope[interop]')"
    )
    r = list(ms.detect(image_folder))[3]
    dets = ms.to_supervision(r)
    assert dets.mask.shape == (len(r.detections), r.height, r.width) and dets.mask.dtype == bool
    for i, d in enumerate(r.detections):
        assert np.array_equal(dets.mask[i], d.full_mask(r.width, r.height))
        assert dets.mask[i].sum() == (d.mask > 0).sum() > 0
    back = ms.from_supervision(dets)
    assert back == r.detections
    assert all(np.array_equal(a.mask, b.mask) for a, b in zip(back, r.detections, strict=True))
    assert ms.to_supervision(r.detections).mask is None  # a bare list has no frame size


def test_scene_records_are_written_and_read_in_one_place(tmp_path):
    from motionscope.results import read_scene_records

    path = tmp_path / "scene.jsonl"
    scenes = {"a": Scene("indoor", 0.8125, {"wall": 0.5}), "b": Scene("outdoor", 1.0, {"sky": 0.25})}
    text = "".join(s.to_record(name) + "\n" for name, s in scenes.items())
    path.write_text(text + text.splitlines()[0][:20])  # and a torn last line
    back = read_scene_records(path)
    assert {k: (v.setting, v.parts) for k, v in back.items()} == {
        "a": ("indoor", {"wall": 0.5}),
        "b": ("outdoor", {"sky": 0.25}),
    }
    path.write_text(text + '{"name": "c"}\n')
    with pytest.raises(InputError, match=":3: not a scene record"):
        read_scene_records(path)
