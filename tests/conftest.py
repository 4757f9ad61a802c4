"""Shared fixtures: synthetic clips, a fast stand-in detector, and the real-data location."""

from __future__ import annotations

import os
from pathlib import Path

import cv2
import numpy as np
import pytest

from motionscope.detector import DetectorOutput
from motionscope.evaluate.metrics import mask_bbox
from motionscope.results import CameraMotion, Detection
from motionscope.synthetic import make_sequence, write_video

REPO = Path(__file__).resolve().parents[1]


def data_root() -> Path:
    return Path(os.environ.get("MOTIONSCOPE_DATA") or REPO.parent / "shared" / "data")


def require_data(*parts: str) -> Path:
    """Path under the real-data root, or skip the test saying what is missing."""
    path = data_root().joinpath(*parts)
    if not path.exists():
        pytest.skip(
            f"real data not found at {path} (set MOTIONSCOPE_DATA or place ../shared/data beside the repo)"
        )
    return path


def davis_frames(sequence: str, n: int) -> tuple[list[np.ndarray], list[tuple[int, int, int, int]]]:
    """The first ``n`` frames of a davis2016-train sequence and the box of each frame's mask (x2/y2
    exclusive), or skip the test when the data is absent."""
    root = require_data("davis2016-train")
    frames = [cv2.imread(str(p)) for p in sorted((root / "JPEGImages/480p" / sequence).glob("*.jpg"))[:n]]
    masks = sorted((root / "Annotations/480p" / sequence).glob("*.png"))[:n]
    boxes = [tuple(int(v) for v in mask_bbox(cv2.imread(str(p), cv2.IMREAD_GRAYSCALE))) for p in masks]
    return frames, boxes


class DifferenceDetector:
    """A tiny detector for pipeline tests: boxes around pixels that changed between the two frames."""

    name = "difference"

    def __init__(self):
        self.calls = []

    def reset(self):
        self.calls.clear()

    def process(self, current, reference):
        self.calls.append((current.index, None if reference is None else reference.index))
        if reference is None:
            return DetectorOutput()
        diff = cv2.absdiff(current.gray, reference.gray)
        mask = np.where(diff > 40, 255, 0).astype(np.uint8)
        dets = []
        n, _, stats, _ = cv2.connectedComponentsWithStats(mask)
        for x, y, w, h, area in stats[1:]:
            if area >= 20:
                dets.append(
                    Detection(
                        box=(float(x), float(y), float(x + w), float(y + h)), score=0.9, points=int(area)
                    )
                )
        return DetectorOutput(
            detections=dets,
            camera=CameraMotion(model="translation", reliable=True),
            mask=mask,
            timings_ms={"difference": 0.1},
        )


@pytest.fixture
def difference_profile(monkeypatch):
    """Make every profile build the DifferenceDetector (fast, deterministic)."""
    made = []

    def fake_build(name, overrides=None):
        from motionscope.errors import OptionError
        from motionscope.profiles import PROFILES

        if name not in PROFILES:
            raise OptionError(f"unknown profile {name!r}")
        det = DifferenceDetector()
        made.append(det)
        return det

    monkeypatch.setattr("motionscope.engine.build_detector", fake_build)
    monkeypatch.setattr("motionscope.engine.make_recogniser", lambda settings: None)
    return made


@pytest.fixture
def static_square_frames():
    """Six 96x64 frames: a bright square moving 4 px/frame right over a flat background."""
    frames = []
    for t in range(6):
        img = np.full((64, 96, 3), 60, np.uint8)
        img[20:40, 10 + 4 * t : 30 + 4 * t] = 230
        frames.append(img)
    return frames


@pytest.fixture
def image_folder(tmp_path, static_square_frames):
    folder = tmp_path / "frames"
    folder.mkdir()
    for i, f in enumerate(static_square_frames):
        cv2.imwrite(str(folder / f"img_{i}.png"), f)
    return folder


@pytest.fixture
def pan_video(tmp_path):
    seq = make_sequence(12, size=(160, 120), motion="pan", seed=3)
    path = tmp_path / "pan.avi"
    write_video(str(path), seq.frames)
    return path, seq


@pytest.fixture
def fail_engine_after(monkeypatch):
    """``fail_engine_after(n, exc)``: the engine raises ``exc`` (an instance or class: Ctrl-C,
    a bug) after handing out ``n`` frames' results; returns the sources it was run on."""
    from motionscope.engine import Engine

    real_steps = Engine.steps
    opened = []

    def install(n: int, exc=KeyboardInterrupt):
        def steps_then_fail(self, source):
            opened.append(source)
            for k, step in enumerate(real_steps(self, source)):
                if k == n:
                    raise exc
                yield step

        monkeypatch.setattr(Engine, "steps", steps_then_fail)
        return opened

    return install
