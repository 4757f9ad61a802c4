"""Pipeline and `motionscope detect`: outputs, scaling to source pixels, pair gap, bad inputs."""

from __future__ import annotations

import json
import os

import cv2
import jsonschema
import numpy as np
import pytest

from motionscope.cli.main import main
from motionscope.pipeline import Pipeline, PipelineSettings
from motionscope.results import read_jsonl
from motionscope.sources import open_source

from .test_results import schema


def run_cli(args, capsys):
    code = main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_detect_writes_jsonl_summary_masks_and_video(difference_profile, image_folder, tmp_path, capsys):
    out = tmp_path / "run"
    code, _, err = run_cli(["detect", image_folder, "--out", out, "--masks", "--video", "--quiet"], capsys)
    assert code == 0, err
    results = read_jsonl(out / "detections.jsonl")
    assert [r.frame_name for r in results] == [f"img_{i}" for i in range(6)]
    s = schema()
    for line in (out / "detections.jsonl").read_text().splitlines():
        jsonschema.validate(json.loads(line), s)
    # The square moved 4 px right per frame: the difference detector boxes it from frame 1 on.
    assert results[0].detections == [] and all(r.detections for r in results[1:])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "done" and summary["frames"] == 6
    assert (
        summary["median_ms_per_frame"] > 0
        and "difference" in summary["stages_median_ms"]
        and summary["fps"] > 0
    )
    masks = sorted(os.listdir(out / "masks"))
    assert masks == [f"img_{i}.png" for i in range(6)]
    m = cv2.imread(str(out / "masks" / "img_3.png"), cv2.IMREAD_UNCHANGED)
    assert m.shape == (64, 96) and set(np.unique(m)) <= {0, 255} and m.max() == 255
    cap = cv2.VideoCapture(str(out / "annotated.mp4"))
    assert cap.isOpened() and int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 6


def test_results_are_in_source_pixels_when_processing_smaller(difference_profile, image_folder):
    full = list(Pipeline(PipelineSettings()).run(open_source(image_folder)))
    half = list(Pipeline(PipelineSettings(max_side=48)).run(open_source(image_folder)))
    assert half[3].result.width == 96 and half[3].mask.shape == (64, 96)
    b_full, b_half = full[3].result.detections[0].box, half[3].result.detections[0].box
    assert np.allclose(b_full, b_half, atol=4.0)
    resized = list(Pipeline(PipelineSettings(resize=(48, 32))).run(open_source(image_folder)))
    assert np.allclose(resized[3].result.detections[0].box, b_full, atol=4.0)


def test_pair_gap_pairs_frame_t_with_t_minus_k(difference_profile, image_folder):
    pipe = Pipeline(PipelineSettings(pair_gap=2))
    list(pipe.run(open_source(image_folder)))
    assert difference_profile[-1].calls == [(0, None), (1, None), (2, 0), (3, 1), (4, 2), (5, 3)]


def test_step_and_range(difference_profile, image_folder, tmp_path, capsys):
    out = tmp_path / "r"
    code, _, err = run_cli(
        ["detect", image_folder, "--out", out, "--start", 1, "--end", 6, "--step", 2, "--quiet"], capsys
    )
    assert code == 0, err
    assert [r.frame_index for r in read_jsonl(out / "detections.jsonl")] == [1, 3, 5]


def test_json_progress_lines(difference_profile, image_folder, tmp_path, capsys):
    code, _, err = run_cli(["detect", image_folder, "--out", tmp_path / "j", "--json-progress"], capsys)
    assert code == 0
    events = [json.loads(line) for line in err.splitlines()]
    assert [e["event"] for e in events].count("frame") == 6 and events[-1]["event"] == "summary"


def _one_line_error(code, err):
    assert code != 0
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("motionscope: error:"), err
    assert "Traceback" not in err


@pytest.mark.parametrize(
    "args",
    [
        ["detect", "MISSING/clip.mp4"],
        ["detect", "{empty}"],
        ["detect", "{folder}", "--profile", "nope"],
        ["detect", "{folder}", "--step", "0"],
        ["detect", "{folder}", "--pair-gap", "0"],
        ["detect", "{folder}", "--pair-gap", "6"],  # 6 frames: none has a reference 6 back
        ["detect", "{folder}", "--models", "MISSING/models"],
        ["detect", "{folder}", "--resize", "ax3"],
        ["detect", "{folder}", "--max-side", "4"],
        ["detect", "{folder}", "--exposure-floor", "300"],
        ["detect", "{folder}", "--set", "novalue"],
        ["detect", "{corrupt}"],
        ["detect", "{one}"],
    ],
)
def test_bad_inputs_give_one_clear_line(difference_profile, image_folder, tmp_path, capsys, args):
    (tmp_path / "empty").mkdir()
    corrupt = tmp_path / "corrupt.mp4"
    corrupt.write_bytes(os.urandom(5000))
    one = tmp_path / "one"
    one.mkdir()
    cv2.imwrite(str(one / "a.png"), np.zeros((10, 10, 3), np.uint8))
    subst = {"{empty}": tmp_path / "empty", "{folder}": image_folder, "{corrupt}": corrupt, "{one}": one}
    argv = [str(subst.get(a, a)) for a in args] + ["--out", str(tmp_path / "out"), "--quiet"]
    code, _, err = run_cli(argv, capsys)
    _one_line_error(code, err)


@pytest.mark.parametrize(
    "setting, message",
    [
        ("merge_frac=nan", "--set merge_frac: must be a finite number"),  # crashed in find_regions
        ("object_work_px=inf", "--set object_work_px: must be a finite number"),
        ("hug_bins=100000", "--set hug_bins:"),  # overflowed the colour codes
        ("merge_frac=100000", "--set merge_frac:"),  # asked for petabytes
        ("guided_radius=100000", "--set guided_radius:"),  # ran for minutes
        ("cue_z=-1", "--set cue_z: must be >= 0"),  # a recogniser setting: ran, every track significant
        ("z_low=-5", "--set z_low: must be >= 0"),
        ("nonsense=1", "unknown setting 'nonsense'"),
        # a recogniser setting: ran on the packaged model, silently
        ("models_dir=MISSING/models", "models folder not found: MISSING/models"),
    ],
)
def test_a_set_value_out_of_range_is_refused_before_the_run(image_folder, tmp_path, capsys, setting, message):
    out = tmp_path / "out"
    code, _, err = run_cli(["detect", image_folder, "--out", out, "--quiet", "--set", setting], capsys)
    _one_line_error(code, err)
    assert code == 2 and message in err, err
    assert not out.exists()


def test_an_internal_error_is_one_line_unless_verbose_and_keeps_the_results(
    difference_profile, image_folder, tmp_path, fail_engine_after, capsys
):
    fail_engine_after(3, ValueError("cannot convert float NaN to integer"))
    out = tmp_path / "out"
    code, _, err = run_cli(["detect", image_folder, "--out", out, "--quiet"], capsys)
    assert code == 1
    _one_line_error(code, err)
    assert "internal error (ValueError: cannot convert float NaN to integer)" in err and "--verbose" in err
    assert len(read_jsonl(out / "detections.jsonl")) == 3
    assert json.loads((out / "summary.json").read_text())["status"] == "error"
    with pytest.raises(ValueError, match="NaN"):  # --verbose: the traceback, for a bug report
        run_cli(["detect", image_folder, "--out", out, "--quiet", "--verbose"], capsys)


def test_json_progress_makes_every_stderr_line_json_warnings_and_the_error_too(
    difference_profile, image_folder, tmp_path, capsys
):
    (image_folder / "img_6.png").write_bytes(b"not a png")  # skipped, with a warning
    cv2.imwrite(str(image_folder / "img_9.png"), np.zeros((50, 50, 3), np.uint8))  # another size: the error
    code, _, err = run_cli(["detect", image_folder, "--out", tmp_path / "out", "--json-progress"], capsys)
    assert code == 2
    events = [json.loads(line) for line in err.splitlines() if line.strip()]  # every line is JSON
    kinds = [e["event"] for e in events]
    assert "warning" in kinds and "img_6.png" in events[kinds.index("warning")]["message"]
    end, error = events[-2], events[-1]
    assert end["event"] == "end" and end["status"] == "error" and "same size" in end["error"]
    assert error == {"event": "error", "message": end["error"], "exit_code": 2}
    # The next run in this process is back to plain lines.
    code, _, err = run_cli(["detect", image_folder, "--out", tmp_path / "out2", "--quiet"], capsys)
    assert err.startswith("motionscope: warning:") and err.splitlines()[-1].startswith("motionscope: error:")


def test_json_progress_makes_a_bad_option_beside_it_a_json_event(image_folder, tmp_path, capsys):
    # argparse's error came as plain text before --json-progress was read
    args = ["detect", image_folder, "--out", tmp_path / "out", "--json-progress", "--resize", "abc"]
    code, _, err = run_cli(args, capsys)
    assert code == 2
    assert json.loads(err) == {
        "event": "error",
        "message": "argument --resize: expected WxH (e.g. 640x360), got 'abc'",
        "exit_code": 2,
    }
    code, _, err = run_cli(["detect", image_folder, "--out", tmp_path / "out", "--resize", "abc"], capsys)
    assert err.startswith("motionscope: error: argument --resize")
    # argparse takes "--json" for --json-progress: its errors were plain lines then
    code, _, err = run_cli(["detect", image_folder, "--out", tmp_path / "out", "--json", "--bogus"], capsys)
    assert code == 2 and json.loads(err)["message"] == "unrecognized arguments: --bogus"
    # eval's own --json prints a report: its errors stay plain lines
    code, _, err = run_cli(["eval", "--gt", tmp_path, "--pred", tmp_path, "--json", "--bogus"], capsys)
    assert code == 2 and err.startswith("motionscope: error: unrecognized arguments: --bogus")


def test_mixed_frame_sizes_error_keeps_earlier_results(difference_profile, image_folder, tmp_path, capsys):
    cv2.imwrite(str(image_folder / "img_9.png"), np.zeros((50, 50, 3), np.uint8))
    out = tmp_path / "mixed"
    code, _, err = run_cli(["detect", image_folder, "--out", out, "--quiet"], capsys)
    _one_line_error(code, err)
    assert "same size" in err
    assert len(read_jsonl(out / "detections.jsonl")) == 6
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "error" and summary["frames"] == 6


def test_unwritable_output_folder(difference_profile, image_folder, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, err = run_cli(["detect", image_folder, "--out", blocker / "sub", "--quiet"], capsys)
    _one_line_error(code, err)


def test_interrupt_keeps_results(difference_profile, image_folder, tmp_path, fail_engine_after, capsys):
    fail_engine_after(3)
    out = tmp_path / "int"
    code, _, err = run_cli(["detect", image_folder, "--out", out, "--quiet"], capsys)
    assert code == 130 and "Traceback" not in err
    assert len(read_jsonl(out / "detections.jsonl")) == 3
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"


def test_the_bar_and_the_closing_line_say_what_their_rates_count(
    difference_profile, image_folder, tmp_path, capsys
):
    from motionscope.outputs.progress import Progress

    out = tmp_path / "run"
    code, _, err = run_cli(["detect", image_folder, "--out", out], capsys)
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    line = err.strip().splitlines()[-1]
    assert f"{out}/detections.jsonl, {out}/summary.json" in line
    assert f"{summary['frames'] / summary['wall_s']:.1f} frames/s wall clock (all included)" in line
    assert f"= {summary['fps']:.1f} fps (decoding and writing excluded)" in line
    bar = Progress("json", total=3)
    bar.mode = "bar"  # as on a terminal
    bar.update(0, 0, 1.0)
    assert capsys.readouterr().err.rstrip().endswith("/s wall clock")


def test_the_demo_names_every_file_it_wrote(tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path / "demo"), "--frames", "3", "--quiet"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    listed = last.split("(", 1)[1].rstrip(")").split(", ")
    written = sorted(p.name + ("/" if p.is_dir() else "") for p in (tmp_path / "demo" / "results").iterdir())
    assert listed == written and "summary.json" in listed
    # A second demo into it writes over its own clip; a file of the user's beside its results is
    # not listed as its own, and a demo.avi no demo wrote is not overwritten.
    (tmp_path / "demo" / "results" / "notes.txt").write_text("mine")
    assert main(["demo", "--out", str(tmp_path / "demo"), "--frames", "3", "--quiet"]) == 0
    assert "notes.txt" not in capsys.readouterr().out
    (tmp_path / "user").mkdir()
    (tmp_path / "user" / "demo.avi").write_text("precious")
    assert main(["demo", "--out", str(tmp_path / "user"), "--frames", "3", "--quiet"]) == 3
    assert "demo.avi is in the way" in capsys.readouterr().err
    assert (tmp_path / "user" / "demo.avi").read_text() == "precious"


@pytest.mark.parametrize("frames", ["2", "601", "100000000"])
def test_the_demo_refuses_a_clip_length_out_of_range_before_making_it(tmp_path, capsys, frames):
    # 10^8 frames were made in memory first: past 2.4 GB in 45 s, nothing written.
    assert main(["demo", "--out", str(tmp_path / "demo"), "--frames", frames, "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--frames must be" in err[0]
    assert not (tmp_path / "demo").exists()
