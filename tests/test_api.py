"""The Python API: ``import motionscope as ms``, ``ms.detect``, ``ms.read_results`` and lazy exports."""

from __future__ import annotations

import importlib
import subprocess
import sys

import numpy as np
import pytest

import motionscope as ms
from motionscope import api
from motionscope.errors import InputError, OptionError
from motionscope.pipeline import OutputOptions, PipelineSettings, detect_to_folder
from motionscope.results import FrameResult
from motionscope.sources import FrameSource, SourceFrame


def test_import_is_cheap_and_loads_no_opencv():
    code = "import sys, motionscope; print('cv2' in sys.modules, 'motionscope.pipeline' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_lazy_names_are_the_real_objects():
    from motionscope import pipeline, results

    assert ms.Pipeline is pipeline.Pipeline
    assert ms.PipelineSettings is pipeline.PipelineSettings
    assert ms.FrameResult is results.FrameResult
    assert ms.detect is api.detect and ms.read_results is api.read_results
    assert "detect" in dir(ms) and "cluster_points" in dir(ms)
    with pytest.raises(AttributeError, match="no attribute 'no_such_thing'"):
        _ = ms.no_such_thing


@pytest.mark.parametrize("name", sorted(ms._STAGE_EXPORTS))
def test_stage_exports_resolve_to_their_module(name):
    module_name = ms._STAGE_EXPORTS[name]
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        pytest.skip(f"{module_name} is not importable yet: {exc}")
    assert getattr(ms, name) is getattr(module, name)


def test_detect_yields_results_lazily(difference_profile, image_folder):
    stream = ms.detect(str(image_folder), profile="default")
    detector = difference_profile[0]
    assert detector.calls == []  # nothing is read until the first result is asked for
    first = next(stream)
    assert isinstance(first, FrameResult) and first.frame_index == 0 and first.detections == []
    assert len(detector.calls) == 1
    rest = list(stream)
    assert [r.frame_index for r in rest] == [1, 2, 3, 4, 5]
    assert [r.frame_name for r in rest] == [f"img_{i}" for i in range(1, 6)]
    # the square moves 4 px right per frame: the changed pixels are at its two vertical edges
    for r in rest:
        assert r.detections, f"no detection in frame {r.frame_index}"
        for d in r.detections:
            assert 20 <= d.box[1] and d.box[3] <= 40
    assert list(stream) == []  # exhausted stays exhausted


def test_detect_options_reach_the_pipeline(difference_profile, image_folder):
    stream = ms.detect(image_folder, max_side=48, pair_gap=2, start=1, end=6, step=2)
    assert stream.pipeline.settings.max_side == 48 and stream.pipeline.settings.pair_gap == 2
    results = list(stream)
    assert [r.frame_index for r in results] == [1, 3, 5]
    # processed at 48x32, reported in source pixels
    assert {(r.width, r.height) for r in results} == {(96, 64)}
    assert difference_profile[0].calls == [(1, None), (3, None), (5, 1)]
    assert all(d.box[2] <= 96 and d.box[3] <= 64 for r in results for d in r.detections)


@pytest.mark.parametrize(
    "options, message",
    [
        ({"pair_gapp": 2}, "unknown option"),
        ({"pair_gap": 0}, "pair-gap"),
        ({"max_side": 8}, "max-side"),
        ({"resize": (64, 48), "max_side": 100}, "not both"),
        # Wrong types: raised here, not as a TypeError or an OpenCV error from the first frame.
        ({"step": "2"}, "--step must be a whole number"),
        ({"start": 1.5}, "--start must be a whole number"),
        ({"start": -1}, "--start must be >= 0"),  # out of range: an option's error, as the docs say
        ({"step": 0}, "--step must be >= 1"),
        ({"end": 0}, "must be greater than --start"),
        ({"max_side": "640"}, "--max-side must be a whole number"),
        ({"pair_gap": 1.5}, "--pair-gap must be a whole number"),
        ({"threads": 2.5}, "--threads must be a whole number"),
        # OpenCV starts every thread asked for: 100000 took 16 GB and never finished a 20-frame clip.
        ({"threads": 100_000}, "--threads must be at most"),
        ({"resize": 100}, "--resize must be"),
        ({"resize": (100.5, 80)}, "--resize must be"),
        ({"resize": (10**6, 10**6)}, "at most 16384 px"),
        ({"overrides": [1, 2]}, "overrides must be a dict"),
        ({"exposure_floor": "bright"}, "--exposure-floor must be a gray level"),
        ({"models_dir": 5}, "--models must be a folder's path"),
        ({"threads": 1, "overrides": {"threads": "2"}}, "give --threads or --set threads, not both"),
        ({"models_dir": ".", "recognise": False}, "cannot go with --no-recognition"),
        # A string for a switch would count as true: "no" ran recognition.
        ({"recognise": "no"}, "recognise must be True or False"),
        ({"figures": "false"}, "figures must be True or False"),
        ({"crop_bars": "no"}, "crop_bars must be True or False"),
    ],
)
def test_bad_options_raise_option_error_at_call_time(difference_profile, image_folder, options, message):
    with pytest.raises(OptionError, match=message):
        ms.detect(image_folder, **options)


@pytest.mark.parametrize(
    "options, message",
    [
        # a recogniser setting that is no path: a TypeError from pathlib
        ({"overrides": {"models_dir": 5}}, "the models folder must be a folder's path, got 5"),
        ({"models_dir": ""}, "the models folder must be a folder's path, got ''"),  # not the current folder
    ],
)
def test_a_models_folder_that_is_no_path_is_an_option_error(static_square_frames, options, message):
    with pytest.raises(OptionError, match=message):
        ms.detect(static_square_frames, **options)


def test_unknown_profile_and_missing_input(difference_profile, tmp_path):
    with pytest.raises(OptionError, match="unknown profile"):
        ms.detect(tmp_path, profile="nope")
    with pytest.raises(InputError, match="not found"):
        ms.detect(tmp_path / "missing.mp4")


def test_numpy_integers_are_whole_numbers(difference_profile, static_square_frames):
    results = list(ms.detect(static_square_frames, start=np.int64(1), step=np.int32(2), pair_gap=np.int64(1),
                             resize=np.array([96, 64]), recognise=False))  # fmt: skip
    assert [r.frame_index for r in results] == [1, 3, 5]


def test_empty_or_too_short_image_lists_raise_as_folders_do(difference_profile, static_square_frames):
    with pytest.raises(InputError, match="the sequence of images is empty"):
        ms.detect([])
    with pytest.raises(InputError, match="--start 20 but it has 6 frame"):
        ms.detect(static_square_frames, start=20)
    with pytest.raises(InputError, match="cannot read frames from True"):
        ms.detect(True)  # an int to Python, not camera 1
    # too short for motion: refused as the command line refuses it, not one empty result
    with pytest.raises(InputError, match="only one frame"):
        ms.detect(static_square_frames[:1])
    with pytest.raises(InputError, match="needs at least 11"):
        ms.detect(static_square_frames, pair_gap=10)
    short = iter(static_square_frames[:1])  # a generator tells its length only at its end
    stream = ms.detect(short)
    assert next(stream).frame_index == 0
    with pytest.raises(InputError, match="only one frame"):
        next(stream)
    with pytest.raises(InputError, match="no frames in the requested range"):
        list(ms.detect(iter(static_square_frames), start=20))


def test_bad_inputs_are_one_line_errors_not_crashes(difference_profile, static_square_frames):
    with pytest.raises(InputError, match="camera index must be 0 or more"):
        ms.detect(-1)  # OpenCV's V4L2 back end segfaulted on it
    with pytest.raises(InputError, match="camera index must be 0 or more"):
        ms.detect("camera:-1")
    for index in (2**31, "camera:99999999999999999999"):  # OpenCV's own error: an internal one
        with pytest.raises(InputError, match="an index is at most 2147483647"):
            ms.detect(index)
    with pytest.raises(InputError, match="no input given"):
        ms.detect("")  # it read the current folder
    with pytest.raises(OptionError, match="Engine takes EngineSettings, got a dict"):
        ms.Engine({"profile": "thesis"})
    with pytest.raises(InputError, match="an Engine runs an opened FrameSource, got a str"):
        list(ms.Engine().run("clip.mp4"))


def test_one_engine_runs_one_source_at_a_time(difference_profile, static_square_frames):
    from motionscope.errors import MotionscopeError

    engine = ms.Engine(ms.EngineSettings(recognise=False))
    first = api.detect_with(engine, static_square_frames)
    next(first)
    second = api.detect_with(engine, static_square_frames)
    alone = [r.to_dict()["detections"] for r in api.detect_with(ms.Engine(), static_square_frames)]
    # the second run is its own (the detector reset for it) ...
    assert [r.to_dict()["detections"] for r in second] == alone
    # ... and the first, whose state it replaced, says so instead of going on with mixed state
    with pytest.raises(MotionscopeError, match="one engine runs one source at a time"):
        next(first)
    abandoned = api.detect_with(engine, static_square_frames)
    next(abandoned)  # left unfinished, as by break: the next run simply replaces it
    assert [r.to_dict()["detections"] for r in api.detect_with(engine, static_square_frames)] == alone


def test_threads_is_the_runs_own_setting(difference_profile, static_square_frames):
    import cv2

    before = cv2.getNumThreads()
    wanted = 1 if before != 1 else 2
    list(ms.detect(static_square_frames, threads=wanted))
    assert cv2.getNumThreads() == before


def test_detection_masks_are_read_only_views(difference_profile, static_square_frames):
    results = list(ms.detect(static_square_frames, recognise=False))
    masked = [d for r in results for d in r.detections if d.mask is not None]
    assert masked
    with pytest.raises(ValueError, match="read-only"):
        masked[0].mask[:] = 0


def test_an_opened_video_read_twice_is_read_from_its_start(tmp_path, static_square_frames):
    import cv2

    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (96, 64))
    for frame in static_square_frames:
        writer.write(frame)
    writer.release()
    source = ms.open_source(path)
    first = [r.frame_index for r in ms.detect(source, recognise=False)]
    assert first == [0, 1, 2, 3, 4, 5]
    # it said the video was corrupt
    assert [r.frame_index for r in ms.detect(source, recognise=False)] == first


def test_detect_on_arrays(difference_profile, static_square_frames):
    gray = [f[:, :, 0] for f in static_square_frames]  # grayscale input is converted, not rejected
    results = list(ms.detect(iter(gray), recognise=False))
    assert [r.frame_name for r in results] == [f"{i:05d}" for i in range(6)]
    assert all(r.detections for r in results[1:])
    stack = np.stack(static_square_frames)  # an (N, H, W, 3) array is N frames
    assert len(list(ms.detect(stack, end=3))) == 3
    with pytest.raises(InputError, match="single image"):
        ms.detect(static_square_frames[0])
    with pytest.raises(InputError, match="not a NumPy image"):
        list(ms.detect([static_square_frames[0], "frame.png"]))
    with pytest.raises(InputError, match=r"frame 1 is an empty array \(shape \(0, 5, 3\)\)"):
        list(ms.detect([static_square_frames[0], np.zeros((0, 5, 3), np.uint8)]))


def test_16_bit_values_held_in_wider_integers_are_read_as_16_bit(difference_profile, static_square_frames):
    # int32 frames of a 16-bit image (as some readers give them) were clipped to white: nothing found.
    as_uint16 = [f.astype(np.uint16) * 257 for f in static_square_frames]
    expected = [r.to_dict() for r in ms.detect(as_uint16, recognise=False)]
    for dtype in (np.int32, np.int64):
        wide = [f.astype(dtype) for f in as_uint16]
        found = [r.to_dict() for r in ms.detect(iter(wide), recognise=False)]
        assert [r["detections"] for r in found] == [r["detections"] for r in expected]
        assert any(r["detections"] for r in found)
    # 8-bit values in int32 stay 8-bit
    small = [
        r.to_dict() for r in ms.detect([f.astype(np.int32) for f in static_square_frames], recognise=False)
    ]
    assert [r["detections"] for r in small] == [r["detections"] for r in expected]


class _CountingSource(FrameSource):
    def __init__(self, frames):
        super().__init__()
        self.frames, self.closed = frames, 0

    def _frames(self):
        for i, f in enumerate(self.frames):
            yield SourceFrame(i, f"f{i}", f)

    def close(self):
        self.closed += 1


def test_stream_closes_its_source(difference_profile, static_square_frames):
    source = _CountingSource(static_square_frames)
    with ms.detect(source) as stream:
        next(stream)
    assert source.closed == 1
    stream.close()  # idempotent
    assert source.closed == 1
    source = _CountingSource(static_square_frames)
    assert len(list(ms.detect(source))) == 6 and source.closed == 1  # closed when exhausted
    with pytest.raises(OptionError, match="start/end/step"):
        ms.detect(_CountingSource(static_square_frames), start=2)


def test_detect_with_reuses_one_pipeline(difference_profile, static_square_frames):
    pipe = ms.Pipeline(PipelineSettings(recognise=False))
    a = list(api.detect_with(pipe, static_square_frames))
    b = list(api.detect_with(pipe, static_square_frames))
    assert len(difference_profile) == 1  # one detector, reset between sources
    assert [r.to_dict()["detections"] for r in a] == [r.to_dict()["detections"] for r in b]


def test_read_results_matches_detect(difference_profile, image_folder, tmp_path):
    out = tmp_path / "out"
    detect_to_folder(str(image_folder), out, PipelineSettings(), OutputOptions(progress="quiet"))
    from_file = ms.read_results(out)
    assert ms.read_results(out / "detections.jsonl") == from_file
    live = list(ms.detect(image_folder))
    strip = [{k: v for k, v in r.to_dict().items() if k != "timings_ms"} for r in live]
    assert [{k: v for k, v in r.to_dict().items() if k != "timings_ms"} for r in from_file] == strip
    with pytest.raises(InputError, match="results not found"):
        ms.read_results(tmp_path / "empty")


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        # Values given as themselves are checked against the setting's type, NumPy numbers included.
        ({"merge_frac": np.float32("nan")}, "must be a finite number"),
        ({"mask_threshold": np.float32("inf")}, "must be a finite number"),
        ({"min_object": None}, "min_object: must be a number, got None"),
        ({"long_gap": 2.5}, "long_gap: must be a whole number"),
        ({"cue_groups": 1}, "cue_groups: must be true or false"),
        ({"flow_preset": 3}, "flow_preset: must be text"),
    ],
)
def test_settings_given_as_values_are_checked_against_their_type(static_square_frames, overrides, message):
    with pytest.raises(OptionError, match=message):
        ms.detect(static_square_frames, overrides=overrides)


def test_settings_given_as_numpy_values_are_taken(static_square_frames):
    stream = ms.detect(static_square_frames, overrides={"long_gap": np.int64(2), "min_object": np.float32(8)})
    motion = stream.engine.detector.settings
    assert motion.motion.long_gap == 2 and type(motion.motion.long_gap) is int
    assert motion.frame.min_object == 8.0


def test_a_non_finite_float_setting_is_refused_as_its_text_is(static_square_frames):
    for value in (float("nan"), float("inf"), np.float64("nan")):  # floats, as the API gives them
        with pytest.raises(OptionError, match="--set merge_frac: must be a finite number"):
            ms.detect(static_square_frames, overrides={"merge_frac": value}, recognise=False)


@pytest.mark.parametrize("shape", [(4, 854, 3), (2, 854, 3), (1, 3000, 3)])
def test_frames_a_few_rows_high_are_processed_not_an_internal_error(shape):
    # the scene's colour rules shrank them to no rows at all (an OpenCV assertion)
    frames = [np.random.default_rng(k).integers(0, 256, shape, dtype=np.uint8) for k in range(4)]
    results = list(ms.detect(frames))
    assert [(r.width, r.height) for r in results] == [(shape[1], shape[0])] * 4


@pytest.mark.parametrize("profile", ["default", "thesis"])
def test_real_profiles_through_the_api(profile):
    """Smoke test of the real detectors through ms.detect on a small synthetic panning clip."""
    from motionscope.synthetic import make_sequence

    seq = make_sequence(6, size=(160, 120), motion="pan", seed=3)
    results = list(ms.detect(seq.frames, profile=profile, recognise=False))
    assert [r.frame_index for r in results] == list(range(6))
    assert {(r.width, r.height) for r in results} == {(160, 120)}
    found = [d for r in results for d in r.detections]
    assert found, f"the {profile} profile found nothing on the synthetic clip"
    assert all(0 <= d.box[0] < d.box[2] <= 160 and 0 <= d.box[1] < d.box[3] <= 120 for d in found)


def test_the_readme_snippet_prints_plain_numbers(tmp_path, monkeypatch, capsys):
    # The README's first Python example, run as written on a synthetic clip.mp4 with the default profile.
    from pathlib import Path

    from motionscope.synthetic import make_sequence, write_video

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    block = readme.split("```python\n", 1)[1].split("```", 1)[0]
    snippet = "\n\n".join(block.split("\n\n")[:2])  # the import and the with-block
    assert snippet.startswith("import motionscope as ms\n") and "print(" in snippet
    write_video(str(tmp_path / "clip.mp4"), make_sequence(6, size=(320, 240), motion="pan", seed=1).frames)
    monkeypatch.chdir(tmp_path)
    exec(compile(snippet, "README.md", "exec"), {})
    printed = capsys.readouterr().out
    assert printed.count("\n") >= 3  # the moving objects were found and printed
    assert "np." not in printed and "float64" not in printed, printed[:300]


def test_float_frames_keep_their_sequences_range():
    # a [0, 255] float sequence with a frame dark enough to pass for [0, 1] (all under 1) keeps it
    # dark, instead of multiplying it by 255
    from motionscope.api import ArraySource

    frames = [np.full((16, 16, 3), v, np.float32) for v in (200.0, 150.0, 0.8, 120.0)]
    images = [f.image for f in ArraySource(frames)]
    assert [int(i.max()) for i in images] == [200, 150, 0, 120]
    unit = [np.full((16, 16, 3), v, np.float32) for v in (0.8, 0.5, 0.0)]  # [0, 1] all through
    assert [int(f.image.max()) for f in ArraySource(unit)] == [204, 127, 0]


def test_the_version_is_the_installed_packages():
    from importlib.metadata import version

    # the deprecation notes speak of the 0.2 layout: the package is that release
    assert ms.__version__ == version("motionscope") and ms.__version__.startswith("0.2")


@pytest.mark.parametrize(
    ("call", "error", "message"),
    [
        (lambda: ms.fit_camera_homography(np.zeros((20, 20, 2), np.float32), method="bogus"), OptionError,
         "unknown camera fit method 'bogus'"),
        (lambda: ms.fit_camera_homography(np.zeros((20, 20), np.float32)), InputError, r"\(H, W, 2\) field"),
        (lambda: ms.residual_flow(np.zeros((20, 20, 2), np.float32), np.eye(2)), InputError, "3x3 homography"),
        (lambda: ms.recognise_scene(np.zeros((48, 85, 3), np.uint8), setting_hint="underwater"), OptionError,
         "setting_hint must be indoor, outdoor or None"),
        (lambda: ms.recognise_scene(np.zeros((480, 854, 3), np.float32)), InputError,
         r"got \(480, 854, 3\) float32"),  # the image as given, not the working copy
        (lambda: ms.BoxTracker(velocity_smoothing=1.5), OptionError, r"in \[0, 1\)"),
        (lambda: ms.cluster_points(np.zeros((5, 3)), 10, 10), InputError, r"\(N, 2\)"),
    ],
)  # fmt: skip
def test_stage_functions_raise_the_librarys_own_errors(call, error, message):
    # they raised KeyError, an OpenCV assertion, or (cluster_points) paired coordinates up wrongly
    with pytest.raises(error, match=message):
        call()


def test_scene_recognition_takes_gray_and_bgra_images():
    bgr = np.random.default_rng(0).integers(0, 256, (48, 85, 3), dtype=np.uint8)
    gray = bgr[..., 1].copy()
    import cv2

    as_bgr = ms.recognise_scene(cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR))
    assert ms.recognise_scene(gray).parts == as_bgr.parts
    assert ms.recognise_scene(gray[..., None]).parts == as_bgr.parts
    bgra = cv2.cvtColor(bgr, cv2.COLOR_BGR2BGRA)
    assert ms.recognise_scene(bgra).parts == ms.recognise_scene(bgr).parts


def test_a_results_file_sink_makes_its_folder(difference_profile, static_square_frames, tmp_path):
    from motionscope.outputs.sinks import JsonlSink

    path = tmp_path / "new" / "detections.jsonl"  # its folder made by no other sink first
    engine = ms.Engine(ms.EngineSettings(recognise=False))
    engine.run_into(api.as_source(static_square_frames), [JsonlSink(path)])
    assert len(ms.read_results(path)) == len(static_square_frames)


def test_a_stream_asked_for_a_result_while_it_makes_one_says_so(difference_profile, static_square_frames):
    # what a second thread meets when it reads a stream another thread is reading (made
    # deterministic: the stream's own source asks it for a result while it is making one)
    from motionscope.errors import MotionscopeError

    def frames():
        for k, frame in enumerate(static_square_frames):
            if k == 3:
                next(stream)
            yield frame

    stream = ms.detect(frames(), recognise=False)
    with pytest.raises(MotionscopeError, match="a result stream is read by one thread at a time"):
        list(stream)  # it was Python's ValueError: generator already executing
