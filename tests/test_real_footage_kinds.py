"""The default profile on the failure kinds of real footage (issue 11), one synthetic sequence each.

Every sequence is rendered here, by pure translation of textured layers (no border reflection: the
world is wide enough for the whole pan), so the answer is known exactly:

- a 12-px object under a panning camera (small objects vanished at a fixed 256-px working width);
- an object the camera follows (still in the frame) over a textured background;
- a static 3-D scene with strong parallax (a near wall moving 3x faster than the far background);
- two objects a few pixels apart moving differently (they were merged into one box);
- a 120 px/frame pan (fast pans lost the object);
- and, not one of the issue's five, an overlay fixed in the image (a logo, thin burnt-in text) under a
  panning camera.
"""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from motionscope.detector import FrameInput
from motionscope.motion.detector import DefaultDetector, DefaultSettings
from motionscope.motion.tracking import box_iou
from motionscope.synthetic import textured_image

WARM_UP = 4


def _run(frames: list[np.ndarray], settings: DefaultSettings | None = None):
    detector = DefaultDetector(settings)
    outputs, previous = [], None
    for i, bgr in enumerate(frames):
        frame = FrameInput(i, bgr, cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
        outputs.append(detector.process(frame, previous))
        previous = frame
    return outputs


def _render(
    size: tuple[int, int],
    n_frames: int,
    pan: float,
    objects: list[tuple[tuple[float, float], tuple[int, int], tuple[float, float]]],
    seed: int,
    near: tuple[float, float] | None = None,
) -> tuple[list[np.ndarray], list[list[tuple[int, int, int, int]]]]:
    """Frames of a camera panning ``pan`` px/frame to the right over a wide textured world.

    ``objects``: (frame-space top-left at t=0, (w, h), frame-space velocity px/frame) of textured
    rectangles drawn over the scene. ``near``: (fraction of the frame width, speed factor) of a near
    wall on the left part of the frame whose texture moves ``speed factor`` times faster (parallax).
    Returns the frames and, per frame, each object's box (x1, y1, x2, y2), x2/y2 exclusive.
    """
    width, height = size
    rng = np.random.default_rng(seed)
    travel = int(abs(pan) * n_frames * (near[1] if near else 1.0)) + 8
    world = textured_image(height, width + travel, rng)
    wall = textured_image(height, width + travel, rng, tint=(90, 140, 90)) if near else None
    sprites = [
        textured_image(h, w, rng, tint=(40 + 80 * i, 200 - 60 * i, 230))
        for i, (_, (w, h), _) in enumerate(objects)
    ]
    frames, boxes = [], []
    for t in range(n_frames):
        x0 = int(round(pan * t))
        frame = world[:, x0 : x0 + width].copy()
        if near is not None:
            wall_w = int(near[0] * width)
            xw = int(round(pan * near[1] * t))
            frame[:, :wall_w] = wall[:, xw : xw + wall_w]
        frame_boxes = []
        for (pos, (w, h), vel), sprite in zip(objects, sprites, strict=True):
            x = int(round(pos[0] + vel[0] * t))
            y = int(round(pos[1] + vel[1] * t))
            frame[y : y + h, x : x + w] = sprite
            frame_boxes.append((x, y, x + w, y + h))
        noise = rng.normal(0, 1.5, frame.shape)
        frames.append(np.clip(frame.astype(np.float32) + noise, 0, 255).astype(np.uint8))
        boxes.append(frame_boxes)
    return frames, boxes


def _boxes(output) -> np.ndarray:
    return np.array([d.box for d in output.detections], float).reshape(-1, 4)


def _found_fraction(outputs, truth, iou_level: float, which: int = 0) -> float:
    """Fraction of frames after the warm-up with a box at ``iou_level`` or more on object ``which``."""
    hits = []
    for t in range(WARM_UP, len(outputs)):
        boxes = _boxes(outputs[t])
        gt = np.array([truth[t][which]], float)
        hits.append(len(boxes) > 0 and box_iou(gt, boxes).max() >= iou_level)
    return float(np.mean(hits))


@pytest.mark.xfail(
    strict=True,
    reason="at the working scale of min_object 12 (the object is 4 working px, ~7 px in the "
    "flow) DIS's 8-px patches do not resolve it, and even at the finest scale (--min-object 4) the "
    "evidence builds up only after ~10 frames: a small object needs a cue of its own (a fine pass on "
    "the camera-compensated frame difference), not built yet",
)
def test_a_12_px_object_under_a_panning_camera_is_found():
    # 960x540 (the size of the night and junction clips); the object is 12 px, moving 4 px/frame
    # against a camera panning 6 px/frame. At the old fixed 256-px working width it was 3 px.
    frames, truth = _render((960, 540), 14, pan=6.0, objects=[((300, 260), (12, 12), (4.0, 1.0))], seed=11)
    outputs = _run(frames)
    assert _found_fraction(outputs, truth, 0.5) >= 0.7
    for t in range(WARM_UP, len(outputs)):
        # Nothing on the (camera-moving) background: every box touches the object.
        iou = box_iou(np.array(truth[t], float), _boxes(outputs[t]))
        assert (iou.max(axis=0) > 0.0).all(), f"frame {t}: false box"


def test_an_object_the_camera_follows_is_found_with_a_tight_box():
    # The camera pans 8 px/frame after the object: it stays put in the frame, the background moves.
    frames, truth = _render((640, 360), 14, pan=8.0, objects=[((280, 140), (60, 80), (0.0, 0.0))], seed=12)
    outputs = _run(frames)
    for t in range(WARM_UP, len(outputs)):
        boxes = _boxes(outputs[t])
        assert len(boxes) >= 1, f"frame {t}: object missed"
        iou = box_iou(np.array(truth[t], float), boxes)
        assert iou.max() >= 0.7, f"frame {t}: best box IoU {iou.max():.2f}"


@pytest.mark.xfail(
    strict=True,
    reason="one homography per frame explains one plane: a near wall moving 3x faster than the far "
    "background is residual motion and becomes an object (no plane+parallax model over a long baseline "
    "yet; second_plane handles a ground plane spanning the frame width only)",
)
def test_a_static_scene_with_strong_parallax_gives_no_box():
    frames, _ = _render((640, 360), 14, pan=4.0, objects=[], seed=13, near=(0.35, 3.0))
    outputs = _run(frames)
    for t in range(WARM_UP, len(outputs)):
        assert outputs[t].detections == [], f"frame {t}: false boxes {_boxes(outputs[t]).tolist()}"


@pytest.mark.xfail(
    strict=True,
    reason="blobs closer than merge_frac (4 % of the diagonal) are one region and the tracker merges "
    "boxes inside one prediction; splitting the reported mask by its gaps (split_parts) passes this "
    "but cut DAVIS box F1 0.78 -> 0.56, and the residual flow over two parts 6 px apart is too smooth "
    "(~0.5 px apart instead of 1.7) for a motion-gated split to tell them apart",
)
def test_two_objects_a_few_pixels_apart_give_two_boxes():
    # 6 px apart at the start, one moving right, the other up (camera panning 3 px/frame).
    objects = [((250, 150), (40, 50), (2.0, 0.0)), ((296, 150), (40, 50), (5.0, -3.0))]
    frames, truth = _render((640, 360), 12, pan=3.0, objects=objects, seed=14)
    outputs = _run(frames)
    for k in range(2):
        assert _found_fraction(outputs, truth, 0.5, which=k) >= 0.75, f"object {k} not boxed apart"


@pytest.mark.xfail(
    strict=True,
    reason="the camera fit is right from the third frame (120 px), but the object moves 126 px a "
    "frame against the background, more than its width: the pre-warped flow cannot follow it and the "
    "background it uncovers trails it as wide as itself (found at 10 and 30 px/frame pans, not at 90)",
)
def test_a_120_px_per_frame_pan_keeps_the_object():
    frames, truth = _render((960, 540), 14, pan=120.0, objects=[((420, 220), (90, 90), (6.0, 0.0))], seed=15)
    outputs = _run(frames)
    assert _found_fraction(outputs, truth, 0.5) >= 0.7


def test_an_overlay_fixed_in_the_image_is_not_an_object_once_the_camera_has_moved_past_it():
    # A broadcaster's logo stays put while the camera pans 5 px/frame: against the camera model it
    # moves as fast as the scene and was boxed in every frame. After a second of camera motion
    # (fixed_frames pairs) it is known to be fixed to the image and gets no evidence.
    from motionscope.motion.settings import EvidenceSettings

    frames, truth = _render((640, 360), 60, pan=5.0, objects=[((300, 150), (50, 60), (2.0, 1.0))], seed=21)
    logo = textured_image(40, 90, np.random.default_rng(3), tint=(250, 250, 250))
    near_logo = np.array([[510.0, 0.0, 640.0, 70.0]])  # the logo and 20 px around it
    for frame in frames:
        frame[10:50, 530:620] = logo

    def on_logo(outputs, start):
        return [t for t in range(start, len(outputs)) if (box_iou(near_logo, _boxes(outputs[t])) > 0).any()]

    without = _run(frames, DefaultSettings(evidence=EvidenceSettings(fixed_frames=0)))
    assert len(on_logo(without, 40)) >= 18  # boxed throughout without the model
    outputs = _run(frames)
    assert on_logo(outputs, 40) == []
    assert _found_fraction(outputs, truth, 0.5) >= 0.9  # the object moving beside it is still found


def test_thin_burnt_in_text_is_not_an_object_once_the_camera_has_moved_past_it():
    # A timestamp's 2-px strokes blur into the moving scene at the working size: only the test at
    # the frame's own size (fixed_fine) learns them, in 8 tests 4 frames apart.
    from motionscope.motion.settings import EvidenceSettings

    frames, truth = _render((640, 360), 60, pan=5.0, objects=[((300, 150), (50, 60), (2.0, 1.0))], seed=21)
    for frame in frames:
        for colour, thickness in ((0, 4), (255, 2)):
            cv2.putText(
                frame, "2026-12-24 12:00", (400, 30), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (colour,) * 3, thickness
            )
    near_text = np.array([[380.0, 0.0, 640.0, 50.0]])

    def on_text(outputs, start):
        return [t for t in range(start, len(outputs)) if (box_iou(near_text, _boxes(outputs[t])) > 0).any()]

    coarse_only = _run(frames, DefaultSettings(evidence=EvidenceSettings(fixed_fine=False)))
    assert len(on_text(coarse_only, 40)) >= 18
    outputs = _run(frames)
    assert on_text(outputs, 40) == []
    assert _found_fraction(outputs, truth, 0.5) >= 0.9


# -- the pieces: working scale, box fit, repeated frames, --min-object ---------------------------------


def test_working_scale_follows_the_frame_and_min_object():
    from motionscope.motion.settings import FrameSettings
    from motionscope.motion.steps import working_size

    s = FrameSettings(min_object=12)
    assert working_size((720, 1280), s) == (427, 240)  # 12-px objects are 4 working px
    assert working_size((720, 1280), FrameSettings()) == (320, 180)  # the default, 16-px objects
    assert working_size((360, 640), s)[0] == 256  # never below work_width
    assert working_size((2160, 3840), s)[0] == 640  # never above max_work_width
    assert working_size((720, 1280), FrameSettings(min_object=24))[0] == 256
    assert working_size((720, 1280), FrameSettings(min_object=0))[0] == 256  # fixed, as before
    assert working_size((100, 160), s)[0] == 160  # never wider than the frame
    # but for a side of a few pixels, stretched to 8 each way (a 3x3 frame was worked at 3x8)
    assert working_size((3, 3), s) == (8, 8) and working_size((1, 1), s) == (8, 8)
    assert working_size((5, 300), s) == (256, 8) and working_size((9, 9), s) == (9, 9)
    # A portrait frame is worked at the scale of the same frame turned landscape: the limits hold
    # for the longer side (a 480x854 phone clip was worked at 256x455, 3x the pixels of 854x480).
    for shape in ((480, 854), (720, 1280), (2160, 3840), (100, 160)):
        assert working_size(shape[::-1], FrameSettings()) == working_size(shape, FrameSettings())[::-1]
        assert working_size(shape[::-1], s) == working_size(shape, s)[::-1]


def test_boxes_fitted_to_the_mask_keep_a_bounded_rim_and_split_parts():
    from motionscope.motion.regions import fit_boxes_to_mask
    from motionscope.results import Detection

    mask = np.zeros((100, 200), np.uint8)
    mask[40:60, 50:70] = 255  # the object inside a loose (halo) box
    mask[40:60, 120:140] = 255  # a second part in the same box
    loose = Detection(box=(20.0, 10.0, 100.0, 90.0), score=0.9, track_id=3)
    (fitted,) = fit_boxes_to_mask([loose], mask)
    assert fitted.box == (50.0, 40.0, 70.0, 60.0) and fitted.track_id == 3
    (rimmed,) = fit_boxes_to_mask([loose], mask, rim_weight=0.1)
    assert rimmed.box == (48.0, 38.0, 72.0, 62.0)  # back 10 % of the fitted size, not to the halo
    both = Detection(box=(40.0, 30.0, 150.0, 70.0), score=0.9, track_id=4)
    parts = fit_boxes_to_mask([both], mask, split=True)
    assert sorted(p.box for p in parts) == [(50.0, 40.0, 70.0, 60.0), (120.0, 40.0, 140.0, 60.0)]
    assert sorted(p.track_id is None for p in parts) == [False, True]
    empty = Detection(box=(0.0, 0.0, 30.0, 30.0), score=0.5)
    assert fit_boxes_to_mask([empty], mask) == [empty]  # no mask inside: kept as it is


def test_a_repeated_frame_gets_the_last_distinct_frames_result():
    frames, _ = _render((320, 180), 8, pan=3.0, objects=[((100, 60), (40, 40), (3.0, 0.0))], seed=16)
    repeated = frames[:5] + [frames[4]] + frames[6:]  # a low-rate clip: frame 5 repeats frame 4
    detector = DefaultDetector()
    outputs, previous = [], None
    for i, bgr in enumerate(repeated):
        frame = FrameInput(i, bgr, cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))
        outputs.append(detector.process(frame, previous))
        previous = frame
    assert [d.box for d in outputs[5].detections] == [d.box for d in outputs[4].detections]
    assert np.array_equal(outputs[5].mask, outputs[4].mask)
    assert outputs[5].repeats == 4 and all(o.repeats is None for k, o in enumerate(outputs) if k != 5)
    # Frame 6 is two camera steps after the last distinct frame: its pair shows both.
    assert outputs[6].camera.shift == pytest.approx(2 * outputs[4].camera.shift, abs=1.0)


def test_a_repeated_frame_keeps_the_objects_the_learned_cue_found():
    # dtb-mountainbike6 is a low-rate clip stored at a higher rate (41 of its 75 frames repeat the one
    # before). The second cue's objects blinked: found on a distinct frame, gone on the repeats after
    # it, because recognition ran again there without a motion field. A repeat now gets the whole
    # result of the frame it repeats, recognition included.
    from motionscope.api import as_source
    from motionscope.engine import Engine, EngineSettings

    from .conftest import require_data

    video = require_data("moving-camera-boxes", "dtb-mountainbike6", "video.mp4")
    engine_steps = Engine(EngineSettings()).steps(as_source(str(video), end=45))
    distinct, repeats, cue_repeats = None, 0, 0
    for step in engine_steps:
        seen = [(d.box, d.label, d.why) for d in step.result.detections]
        if step.output.repeats is None:
            distinct = seen
            continue
        repeats += 1
        assert seen == distinct, f"frame {step.result.frame_index} differs from the frame it repeats"
        cue_repeats += any("learned detector" in (why or "") for _, _, why in seen)
    assert repeats >= 20 and cue_repeats >= 3


def test_min_object_option(tmp_path):
    import argparse

    from motionscope.cli.common import add_pipeline_options, settings_from_args
    from motionscope.errors import OptionError

    parser = argparse.ArgumentParser()
    add_pipeline_options(parser)
    settings = settings_from_args(parser.parse_args(["--min-object", "6"]))
    assert settings.overrides["min_object"] == "6.0"
    with pytest.raises(OptionError, match="default profile"):
        settings_from_args(parser.parse_args(["--min-object", "6", "--profile", "thesis"]))
    with pytest.raises(OptionError, match="positive"):
        settings_from_args(parser.parse_args(["--min-object", "0"]))
