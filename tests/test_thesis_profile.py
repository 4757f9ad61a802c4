"""The thesis detector and profile end to end on a synthetic panning clip with one moving square."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from motionscope.bench.thesis_tables import format_tables, thesis_tables
from motionscope.detector import FrameInput
from motionscope.errors import OptionError
from motionscope.profiles import build_detector
from motionscope.synthetic import SyntheticObject, make_sequence
from motionscope.thesis.detector import ThesisDetector, ThesisSettings
from motionscope.thesis.figures import render_thesis_panels, write_thesis_panels

SIZE = (320, 180)
# The synthetic texture is smoother than video: SURF's default threshold (tuned on DAVIS) finds almost
# nothing on it, so the tests lower it.


def _iou(a, b) -> float:
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


@pytest.fixture(scope="module")
def panning_clip():
    # Camera pans (-3, -0.9) px/frame; the square moves (+4, +3) on its own: no vector is axis-aligned.
    square = SyntheticObject(centre=(110.0, 80.0), size=(50.0, 50.0), velocity=(4.0, 3.0), shape="rect")
    return make_sequence(4, size=SIZE, motion="pan", objects=[square], seed=5, speed=3.0, noise=1.0)


def _frame(seq, i) -> FrameInput:
    bgr = seq.frames[i]
    return FrameInput(i, bgr, cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY))


def _run(detector, seq, i):
    detector.reset()
    detector.process(_frame(seq, i - 1), None)
    return detector.process(_frame(seq, i), _frame(seq, i - 1))


def test_finds_the_moving_square(panning_clip):
    detector = ThesisDetector(ThesisSettings(figures=True, keypoint_threshold=10.0))
    out = _run(detector, panning_clip, 2)
    truth = panning_clip.boxes[2][0]
    assert out.detections, "no detection"
    best = max(out.detections, key=lambda d: _iou(d.box, truth))
    assert _iou(best.box, truth) >= 0.5
    assert best is out.detections[0]  # the biggest cluster is the square
    # Its motion after removing the camera is the square's own (+4, +3) px/frame, roughly.
    np.testing.assert_allclose(best.motion, (4.0, 3.0), atol=1.5)
    assert out.mask is not None and out.mask.shape == (SIZE[1], SIZE[0])
    assert out.mask[int(truth[1]) + 25, int(truth[0]) + 25] == 255


def test_camera_and_table_4_1_diagnostics(panning_clip):
    out = _run(ThesisDetector(ThesisSettings(keypoint_threshold=10.0)), panning_clip, 2)
    cam = out.camera
    assert cam.model == "similarity" and cam.reliable
    assert cam.shift == 3.0  # rounded |(-3, -0.9)| ... positions rounded first, as in the thesis
    assert cam.direction in ("left", "up-left")
    np.testing.assert_allclose(np.asarray(cam.transform)[:2, 2], (-3.0, -0.9), atol=0.5)
    diag = cam.diagnostics
    for key in (
        "frame_size",
        "keypoints_detected",
        "computation_time_ms",
        "camera_shift",
        "camera_shift_angle",
        "intra_search_radius",
        "centroid_disp_limit",
        "elimination_counts",
        "elimination_skipped",
    ):
        assert key in diag
    assert diag["frame_size"] == [SIZE[1], SIZE[0]]
    assert diag["elimination_counts"]["camera_length"] > 0
    assert set(out.timings_ms) == {
        "contrast",
        "edges",
        "keypoints",
        "camera",
        "flow",
        "outliers",
        "clustering",
    }
    assert cam.to_dict()["diagnostics"]["keypoints_detected"] == diag["keypoints_detected"]


def test_first_frame_has_no_detections(panning_clip):
    out = ThesisDetector().process(_frame(panning_clip, 0), None)
    assert out.detections == [] and out.mask is None


def test_profile_overrides_and_errors():
    detector = build_detector("thesis", {"flow_search": "full", "rules": "camera_length,too_long"})
    assert detector.settings.flow_search == "full"
    assert detector.settings.rule_tuple() == ("camera_length", "too_long")
    assert build_detector("thesis", {"figures": True}).settings.figures is True
    with pytest.raises(OptionError):
        build_detector("thesis", {"no_such_key": "1"})
    with pytest.raises(OptionError):
        build_detector("thesis", {"rules": "angle_45"})
    with pytest.raises(OptionError):
        build_detector("thesis", {"flow_search": "everywhere"})
    # refused when the detector is built, before a frame is read or an output folder cleaned
    with pytest.raises(OptionError, match="keypoint_method must be one of surf, sift, harris"):
        build_detector("thesis", {"keypoint_method": "orb"})
    with pytest.raises(OptionError, match="keypoint_threshold"):
        build_detector("thesis", {"keypoint_threshold": "1e308"})  # past float32: an overflow, not a limit
    # names in any case, as edge_filter and keypoint_method always were
    named = build_detector(
        "thesis", {"flow_method": "NCC", "flow_search": " Full", "radii_from": "KEPT"}
    ).settings
    assert (named.flow_method, named.flow_search, named.radii_from) == ("ncc", "full", "kept")


def test_figures_render_four_panels(panning_clip, tmp_path):
    out = _run(ThesisDetector(ThesisSettings(figures=True, keypoint_threshold=10.0)), panning_clip, 2)
    figures = out.figures["thesis"]
    tall = render_thesis_panels(np.zeros((2000, 16, 3), np.uint8), {**figures, "frame_size": [16, 2000]})
    assert tall.shape[:2] == (2 * 640, 2 * 5)  # each panel 640 tall (its longer side), not 640 wide
    # The frame handed to the renderer may be bigger than the processing size.
    big = cv2.resize(panning_clip.frames[2], (640, 360))
    panel = render_thesis_panels(big, figures, panel_size=400)
    assert panel.shape == (2 * 225, 2 * 400, 3)
    # Panel (d) draws the detected box in green at the scaled position.
    x1, y1 = (np.asarray(figures["boxes"][0][:2]) * 400 / SIZE[0]).round().astype(int)
    d = panel[225:, 400:]
    assert d[y1 + 60, x1 - 1 : x1 + 2, 1].max() >= 200
    path = write_thesis_panels(tmp_path / "fig.png", big, figures)
    assert cv2.imread(str(path)).shape[1] == 1280


def _davis_root():
    import os
    from pathlib import Path

    base = Path(
        os.environ.get("MOTIONSCOPE_DATA") or Path(__file__).resolve().parents[1].parent / "shared" / "data"
    )
    root = base / "davis2016-train"
    if not (root / "JPEGImages" / "480p").is_dir():
        pytest.skip(f"DAVIS data not found at {root} (set MOTIONSCOPE_DATA)")
    return root


def test_thesis_tables_on_one_davis_pair():
    # One pair, slow block methods left out: checks the tables are filled and printed, not the speed.
    tables = thesis_tables(_davis_root(), pairs=1, size=(320, 180), heavy_pairs=0)
    rows_31 = {r["edge_filter"]: r for r in tables["table_3_1"]}
    assert rows_31["none"]["surf_keypoints_mean"] > 20
    assert (
        rows_31["canny"]["surf_keypoints_mean"] > rows_31["none"]["surf_keypoints_mean"]
    )  # as in the thesis
    rows_33 = {r["method"]: r for r in tables["table_3_3"]}
    assert rows_33["block_sad"]["pairs"] == 0 and rows_33["ncc_window"]["pairs"] == 1
    assert 0 <= rows_33["ncc_window"]["outlier_share_background"] <= 1
    text = format_tables(tables)
    assert "Table 3-1" in text and "Table 3-3" in text and "| ncc_window |" in text


def test_the_tables_do_not_claim_one_thread_when_cpu_exceeds_wall():
    # LK took 158 ms of CPU in 85 ms of wall time: a second core worked, whatever OpenCV was told.
    nan = float("nan")
    tables = {
        "meta": {"size": [640, 360], "pairs": [["car-turn", 10, 11]], "cpu": "test", "outlier_px": 3.0},
        "table_3_1": [],
        "table_3_2": [
            {"detector": "surf", "time_ms_median": 40.0, "cpu_ms_median": 39.0, "keypoints_mean": 500.0,
             "thesis_time_s": 1.0}
        ],
        "table_3_3": [
            {"method": m, "description": m, "pairs": 1, "time_ms_median": wall, "cpu_ms_median": cpu,
             "vectors_mean": 100.0, "outlier_share_all": 0.1, "outlier_share_background": 0.05,
             "thesis_time_s": nan}
            for m, wall, cpu in (("lk", 85.0, 158.0), ("ncc_window", 20.0, 19.0))
        ],
    }  # fmt: skip
    text = format_tables(tables)
    assert "single thread" not in text and "one thread" not in text
    assert "more than one core used) for: lk." in text


def test_stage_functions_raise_the_librarys_errors_on_empty_or_non_finite_input():
    # cv2.error, SciPy's ValueError and ZeroDivisionError escaped `except MotionscopeError`.
    import motionscope as ms
    from motionscope.errors import MotionscopeError

    calls = [
        lambda: ms.edge_filter(np.zeros((0, 5), np.uint8), "sobel"),
        lambda: ms.cluster_points(np.array([[np.nan, 1.0], [2.0, 3.0]]), 10, 20, 2),
        lambda: ms.recognise_scene(np.zeros((0, 0, 3), np.uint8)),
        lambda: render_thesis_panels(np.zeros((0, 0, 3), np.uint8), {}),
    ]
    for call in calls:
        with pytest.raises(MotionscopeError):
            call()
