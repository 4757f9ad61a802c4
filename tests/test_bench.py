"""`motionscope bench`: the profile is timed next to DIS in the same run and reported as a ratio."""

from __future__ import annotations

import json
import time

import cv2

from motionscope.bench.speed import _processing_text
from motionscope.cli.main import main
from motionscope.synthetic import make_sequence


def make_dataset(root, names=("a", "b"), n=6):
    for k, name in enumerate(names):
        folder = root / "JPEGImages" / "480p" / name
        folder.mkdir(parents=True)
        for i, f in enumerate(make_sequence(n, size=(160, 96), seed=k).frames):
            cv2.imwrite(str(folder / f"{i:05d}.jpg"), f)
    return root


def test_bench_reports_ratio_to_dis_and_stage_medians(difference_profile, tmp_path, capsys):
    root = make_dataset(tmp_path / "data")
    assert main(["bench", "--data", str(root), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert [s["sequence"] for s in report["sequences"]] == ["a", "b"]
    assert report["frames_timed"] == 2 * (6 - 2)
    assert report["dis_median_ms"] > 0 and report["median_ms"] > 0
    assert abs(report["ratio_to_dis"] - report["median_ms"] / report["dis_median_ms"]) < 0.01
    # fastMCD's factor was measured at 854x480: no comparison for these 160x96 frames
    assert report["ratio_to_fastmcd"] is None
    assert "difference" in report["stages_median_ms"]
    # the report says how it was made
    assert report["settings"]["profile"] == "default" and report["data"] == str(root)
    assert report["threads"] == 1 and report["warmup_frames"] == 2 and report["version"]
    assert [s["frames_timed"] for s in report["sequences"]] == [4, 4]
    assert [s["size"] for s in report["sequences"]] == [[160, 96], [160, 96]]
    # the stages are listed flat but nest: the report says how they add up
    assert report["stage_nesting"].startswith("total = prepare + detect + recognition")


def test_bench_text_report_shows_timed_frames_and_no_fastmcd_off_its_size(
    difference_profile, tmp_path, capsys
):
    root = make_dataset(tmp_path / "data")
    assert main(["bench", "--data", str(root), "--sequences", "a,", "--no-recognition"]) == 0  # a stray comma
    out = capsys.readouterr().out
    assert "fastMCD" not in out and "amortised" not in out  # (it said "amortised " with nothing after it)
    assert out.splitlines()[2].split() == ["sequence", "frames", "timed", "ms/frame", "DIS", "ms", "ratio"]


def test_bench_selects_sequences_and_rejects_unknown(difference_profile, tmp_path, capsys):
    root = make_dataset(tmp_path / "data")
    assert main(["bench", "--data", str(root), "--sequences", "b"]) == 0
    assert "b " in capsys.readouterr().out
    assert main(["bench", "--data", str(root), "--sequences", "zzz"]) != 0
    assert "unknown sequence" in capsys.readouterr().err
    assert main(["bench", "--data", str(root), "--sequences", ","]) == 2  # it ran every sequence
    assert "--sequences: no sequence name in ','" in capsys.readouterr().err


def test_a_sequence_of_mixed_frame_sizes_is_named(difference_profile, tmp_path, capsys):
    root = make_dataset(tmp_path / "data")
    odd = root / "JPEGImages" / "480p" / "b" / "00003.jpg"
    cv2.imwrite(str(odd), cv2.resize(cv2.imread(str(odd)), (140, 100)))
    assert main(["bench", "--data", str(root)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("motionscope: error: sequence b: frame 00003 is 140x100") and "\n" not in err
    assert "kept" not in err  # a bench keeps no results


def test_the_stage_nesting_names_the_profiles_own_stages():
    from motionscope.bench.speed import stage_nesting

    # bench --profile thesis described the default profile's stages
    thesis = ["decode", "prepare", "contrast", "edges", "keypoints", "camera", "flow", "outliers"]
    text = stage_nesting([*thesis, "clustering", "detect", "learned", "cue", "recognition", "total"])
    assert "detect holds contrast, edges, keypoints, camera, flow, outliers and clustering;" in text
    assert "segmentation" not in text and "_long" not in text


def test_bench_thesis_refuses_the_profile_benchs_options(tmp_path, capsys):
    # it would have run the thesis tables with its own settings, the options dropped without a word
    root = make_dataset(tmp_path / "data")
    for extra, named in (
        (["--set", "keypoint_method=sift"], "--set"),
        (["--max-frames", "4"], "--max-frames"),
        (["--profile", "thesis", "--resize", "640x360"], "--profile, --resize"),
    ):
        assert main(["bench", "thesis", "--data", str(root), *extra]) == 2
        err = capsys.readouterr().err
        assert f"{named}: options of the profile bench" in err and len(err.strip().splitlines()) == 1
    # and the profile bench's header says what a frame over 1920 px gets
    assert _processing_text({}) == "source, scaled to 1920 px a side where larger"


def test_bench_thesis_refuses_pairs_and_speed_frames_the_data_lacks_before_measuring(tmp_path, capsys):
    # It measured for a minute, then failed on the first missing frame, the tables lost.
    root = make_dataset(tmp_path / "data", n=17)  # frames 0-16: pairs at 10-11 and 15-16 only
    from motionscope.bench.thesis_tables import choose_pairs

    assert choose_pairs(root, 4) == [("a", 10, 11), ("b", 10, 11), ("a", 15, 16), ("b", 15, 16)]
    started = time.monotonic()
    assert main(["bench", "thesis", "--data", str(root), "--pairs", "5"]) == 2
    err = capsys.readouterr().err
    assert "--pairs 5: " in err and "holds 4 pair(s)" in err and len(err.strip().splitlines()) == 1
    assert main(["bench", "thesis", "--data", str(root), "--pairs", "1", "--speed"]) == 2
    err = capsys.readouterr().err
    assert "--speed times frames 10-13 of bmx-bumps" in err and "is missing" in err
    assert time.monotonic() - started < 20  # refused, not measured first


def test_help_texts_show_no_rest_markup(capsys):
    # Module docstrings double as --help text; their ``literals`` must not reach the terminal raw.
    from motionscope.cli.main import VERBS

    for verb in VERBS:
        assert main([verb, "--help"]) == 0
        text = capsys.readouterr().out
        assert "``" not in text, (verb, text[:400])
