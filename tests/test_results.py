"""Result dataclasses: JSON round trip and the published JSON Schema."""

from __future__ import annotations

import json
from importlib import resources

import jsonschema
import numpy as np
import pytest

from motionscope.errors import InputError
from motionscope.results import CameraMotion, Detection, FrameResult, read_jsonl


def schema():
    return json.loads(resources.files("motionscope").joinpath("schema/frame_result.schema.json").read_text())


def sample() -> FrameResult:
    return FrameResult(
        frame_index=7,
        frame_name="00007",
        width=854,
        height=480,
        camera=CameraMotion(
            shift=12.5,
            angle=-170.0,
            direction="left",
            transform=np.eye(3).tolist(),
            model="homography",
            inliers=321,
            reliable=True,
            diagnostics={"keypoints": np.int64(5)},
        ),
        detections=[
            Detection(
                box=(10, 20, 110, 220),
                score=0.8,
                label="person",
                label_scores={"person": 0.8, "vehicle": 0.1},
                motion=(3.0, -1.0),
                points=400,
                track_id=3,
                why="tall and narrow",
            )
        ],
        scene={"setting": "outdoor", "setting_confidence": 0.9, "parts": {"sky": 0.3}},
        timings_ms={"flow": 2.5, "total": 6.0},
    )


def test_round_trip_is_lossless():
    res = sample()
    back = FrameResult.from_json(res.to_json())
    assert back.to_dict() == res.to_dict()
    assert back.detections[0].track_id == 3 and back.camera.direction == "left"


def test_file_field_names_match_the_published_format():
    d = sample().to_dict()
    assert list(d) == [
        "frame_index",
        "frame_name",
        "width",
        "height",
        "camera",
        "detections",
        "scene",
        "timings_ms",
    ]
    assert list(d["detections"][0]) == [
        "box",
        "score",
        "label",
        "label_scores",
        "motion",
        "points",
        "track_id",
        "why",
    ]


def test_schema_accepts_results_and_rejects_bad_ones():
    s = schema()
    jsonschema.validate(sample().to_dict(), s)
    jsonschema.validate(FrameResult(0, "a", 1, 1).to_dict(), s)
    bad = sample().to_dict()
    bad["detections"][0]["box"] = [1, 2, 3]
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, s)
    bad = sample().to_dict()
    del bad["camera"]["transform"]
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(bad, s)


def test_scaled_detection_maps_to_source_pixels():
    d = Detection(box=(10, 20, 30, 40), motion=(1, 2)).scaled(2.0, 3.0)
    assert d.box == (20, 60, 60, 120) and d.motion == (2, 6)


@pytest.mark.parametrize(
    "line",
    [
        "{not json",
        "[]",
        '{"frame_index": 1}',
        '{"frame_index":0,"frame_name":"a","width":1,"height":1,"detections":[{"box":[1,2]}]}',
        '{"frame_index":"x","frame_name":"a","width":1,"height":1}',
        '{"frame_index":0,"frame_name":"a","width":1,"height":1,"camera":{"transform":[[1]]}}',
    ],
)
def test_malformed_lines_raise_input_error_naming_the_line(tmp_path, line):
    path = tmp_path / "detections.jsonl"
    path.write_text(sample().to_json() + "\n" + line + "\n")
    with pytest.raises(InputError, match=r"detections.jsonl:2"):
        read_jsonl(path)


def test_results_json_cannot_hold_says_so_in_the_librarys_error():
    from motionscope.errors import InputError
    from motionscope.results import Detection, FrameResult, Scene

    built = FrameResult(0, "f0", 10, 10, detections=[Detection((float("nan"), 0.0, 5.0, 5.0))])
    with pytest.raises(InputError, match="frame f0: .* NaN or infinite"):
        built.to_json()  # json's "Out of range float values are not JSON compliant"
    with pytest.raises(InputError, match="a scene must be a mapping"):
        Scene.from_dict([1, 2])  # a TypeError from dict()
    with pytest.raises(InputError, match="a scene's parts must be a mapping of part to share, got list"):
        Scene.from_dict({"parts": [1]})  # read as it was, to_json failed later
