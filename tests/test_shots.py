"""Cuts between shots (motionscope.shots): the run starts afresh at a cut, not at a fade or a pan."""

from __future__ import annotations

import json
from itertools import pairwise

import cv2
import numpy as np
import pytest

import motionscope as ms
from motionscope.cli.main import main
from motionscope.shots import CUT_DISTANCE, shot_signature, signature_distance
from motionscope.synthetic import make_sequence, write_video
from tests.conftest import require_data

#: A second scene: another texture and object, lit green.
GREEN = np.array([0.35, 1.0, 0.45])


def _two_shots(n: int = 14) -> list[np.ndarray]:
    first = make_sequence(n, size=(320, 180), motion="pan", seed=1).frames
    second = make_sequence(n, size=(320, 180), motion="pan", seed=7).frames
    return list(first) + [np.clip(f * GREEN, 0, 255).astype(np.uint8) for f in second]


def test_a_cut_starts_the_run_afresh_and_no_track_crosses_it(tmp_path, capsys):
    frames = _two_shots()
    clip = tmp_path / "cut.avi"
    write_video(str(clip), frames)
    out = tmp_path / "run"
    assert main(["detect", str(clip), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene_cuts"] == [14]
    records = [json.loads(line) for line in (out / "detections.jsonl").read_text().splitlines()]
    before = {d["track_id"] for r in records[:14] for d in r["detections"]}
    after = {d["track_id"] for r in records[14:] for d in r["detections"]}
    assert before and after, "each shot's object is found"
    assert min(after) > max(before)  # an id names one object of one shot
    # the cut frame is the new shot's first: nothing to compare it with, so nothing found on it
    assert records[14]["detections"] == [] and not records[14]["camera"]["reliable"]


def test_a_fade_a_pan_and_dark_frames_are_no_cut():
    frames = make_sequence(24, size=(320, 180), motion="pan", seed=1, speed=12.0).frames
    faded = [
        (f * k).astype(np.uint8)
        for f, k in zip(frames, np.r_[np.linspace(1, 0.05, 12), np.linspace(0.05, 1, 12)], strict=True)
    ]
    signatures = [shot_signature(f) for f in faded]
    assert signatures[11] is None  # the darkest frames have no colour to compare
    lit = [s for s in signatures if s is not None]
    assert max(signature_distance(a, b) for a, b in pairwise(lit)) < CUT_DISTANCE
    stream = ms.detect(faded, recognise=False)
    list(stream)
    assert stream.engine.cuts == []


@pytest.mark.parametrize("seq", ["bmx-bumps", "mallard-fly"])
def test_the_fastest_real_pans_are_no_cut(seq):
    # the two DAVIS clips whose consecutive frames differ most in colour (0.29, 0.23 against 0.35)
    root = require_data("davis2016-train") / "JPEGImages/480p" / seq
    signatures = [shot_signature(cv2.imread(str(p))) for p in sorted(root.glob("*.jpg"))]
    assert max(signature_distance(a, b) for a, b in pairwise(signatures)) < CUT_DISTANCE


@pytest.mark.parametrize("black, pair_gap", [(0, 2), (1, 1), (3, 1), (3, 2)])
def test_a_cut_is_found_through_black_frames_and_with_a_longer_pair_gap(black, pair_gap):
    # a black reference gives zero flow, which passes for a good camera fit; with --pair-gap 2 the
    # frame after a restart has no reference at all: the colours are compared there all the same
    first, second = _two_shots()[:14], _two_shots()[14:]
    frames = first + [np.zeros_like(first[0])] * black + second
    stream = ms.detect(frames, recognise=False, pair_gap=pair_gap)
    results = list(stream)
    assert stream.engine.cuts == [14 + black]
    before = {d.track_id for r in results[:14] for d in r.detections}
    after = {d.track_id for r in results[14 + black :] for d in r.detections}
    assert before and after and min(after) > max(before)
    assert all(d.track_id < 1_000_000 for d in results[-1].detections)  # motion ids stay below the cue's


def test_an_engine_used_again_reports_its_own_runs_cuts():
    from motionscope.engine import Engine, EngineSettings

    engine = Engine(EngineSettings(recognise=False))
    assert list(ms.detect_with(engine, _two_shots())) and engine.cuts == [14]
    one_shot = make_sequence(8, size=(320, 180), motion="pan", seed=1).frames
    assert list(ms.detect_with(engine, one_shot)) and engine.cuts == []


def test_frames_too_small_for_a_colour_histogram_are_never_cuts(tmp_path):
    # A 6x6 picture panning by a pixel a frame: its 36 pixels in 128 colour bins change from frame to
    # frame as much as two shots do, so every frame was a cut, and the recogniser (which starts afresh
    # there) never ran: no scene maps and no figures were written, without a word.
    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur(
        cv2.resize(rng.integers(0, 255, (12, 12, 3), dtype=np.uint8), (48, 48)), (5, 5), 0
    )
    frames = [np.ascontiguousarray(texture[i : i + 6, i : i + 6]) for i in range(6)]
    stream = ms.detect(frames, recognise=False)
    list(stream)
    assert stream.engine.cuts == []
    # The picture's own size counts, not the processing size: 320x180 shots run at 40x23 keep their cut.
    for options in ({"max_side": 40}, {"resize": (30, 20)}):
        stream = ms.detect(_two_shots(), recognise=False, **options)
        list(stream)
        assert stream.engine.cuts == [14], options
    folder = tmp_path / "frames"
    folder.mkdir()
    for i, frame in enumerate(frames):
        cv2.imwrite(str(folder / f"{i:02d}.png"), frame)
    out, figures = tmp_path / "run", tmp_path / "figures"
    assert (
        main(["detect", str(folder), "--out", str(out), "--scene-maps", "--figures", str(figures), "--quiet"])
        == 0
    )
    assert json.loads((out / "summary.json").read_text())["scene_cuts"] == []
    assert len(list((out / "scene").glob("*.png"))) == 5  # every frame with a reference
    assert len(list(figures.glob("*_recognition.png"))) == 5
