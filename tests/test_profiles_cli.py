"""Real profiles through `motionscope detect`: figures, scene maps and the result schema."""

from __future__ import annotations

import json

import cv2
import jsonschema
import pytest

from motionscope.cli.main import main
from motionscope.synthetic import make_sequence

from .test_results import schema


@pytest.fixture
def pan_folder(tmp_path):
    folder = tmp_path / "clip"
    folder.mkdir()
    for i, f in enumerate(make_sequence(6, size=(320, 180), motion="pan", seed=5).frames):
        cv2.imwrite(str(folder / f"{i:05d}.png"), f)
    return folder


@pytest.mark.parametrize(
    "profile, panels", [("thesis", {"detection", "recognition"}), ("default", {"recognition"})]
)
def test_figures_scene_maps_and_schema(pan_folder, tmp_path, capsys, profile, panels):
    out, figs = tmp_path / "run", tmp_path / "figs"
    args = [
        "detect",
        str(pan_folder),
        "--out",
        str(out),
        "--profile",
        profile,
        "--figures",
        str(figs),
        "--scene-maps",
        "--quiet",
    ]
    if profile == "thesis":
        args += [
            "--set",
            "keypoint_threshold=10",
        ]  # synthetic textures are soft: the thesis's SURF threshold finds few points
    assert main(args) == 0, capsys.readouterr().err
    kinds = {p.stem.split("_", 1)[1] for p in figs.glob("*.png")}
    assert kinds == panels
    assert len(list(figs.glob("*_recognition.png"))) == 5  # every frame with a reference frame
    scene = cv2.imread(str(out / "scene" / "00003.png"), cv2.IMREAD_UNCHANGED)
    assert scene.shape == (180, 320) and scene.max() <= 15
    s = schema()
    lines = (out / "detections.jsonl").read_text().splitlines()
    assert len(lines) == 6
    for line in lines:
        jsonschema.validate(json.loads(line), s)
    assert json.loads(lines[-1])["scene"]["setting"] in ("indoor", "outdoor")


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--profile", "thesis", "--figures", "figs", "--set", "figures=false"], "but --set figures=false"),
        (
            ["--recogniser", "heuristics", "--set", "use_object_model=true"],
            "--recogniser heuristics has none",
        ),
        (["--scene-maps", "--no-recognition"], "cannot go with --no-recognition"),
        (["--no-recognition", "--set", "cue_z=7"], "recognition is off"),
    ],
)
def test_options_that_contradict_each_other_are_refused_before_the_run(
    pan_folder, tmp_path, capsys, monkeypatch, extra, message
):
    # each would have run with one of the two silently ignored (no panels, a model under a
    # "heuristics" summary, an empty scene/ folder, a setting dropped)
    monkeypatch.chdir(tmp_path)
    for command in ("detect",) if "--figures" in extra else ("detect", "batch"):  # batch has no --figures
        args = [command, str(pan_folder), "--out", str(tmp_path / command), *extra, "--quiet"]
        assert main(args) == 2
        err = capsys.readouterr().err
        assert message in err and len(err.strip().splitlines()) == 1
        assert not (tmp_path / command).exists() and not (tmp_path / "figs").exists()


def test_demo_makes_a_clip_and_finds_its_objects(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "demo"), "--frames", "16", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert (tmp_path / "demo" / "demo.avi").is_file() and (
        tmp_path / "demo" / "results" / "annotated.mp4"
    ).is_file()
    found = float(out.split("objects found (IoU>=0.5) in ")[1].split("%")[0])
    assert found >= 70, out
