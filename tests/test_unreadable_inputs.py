"""Unreadable inputs (issue 12, items 2, 6 and 8): broken images are skipped and named like broken video
frames, a range past the end reads the same for videos and folders, and library noise stays hidden."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import pytest

import motionscope
from motionscope.cli.main import main
from motionscope.errors import InputError
from motionscope.sources import open_source
from motionscope.synthetic import make_sequence, write_video

#: The src folder of the motionscope these tests imported, for the subprocesses.
SRC = Path(motionscope.__file__).resolve().parents[1]


def break_jpeg(path: Path, how: str) -> None:
    """Damage one JPEG: ``cut`` (first half only), ``empty`` (0 bytes) or ``junk`` (not an image)."""
    data = path.read_bytes()
    path.write_bytes({"cut": data[: len(data) // 2], "empty": b"", "junk": b"not a jpeg " * 40}[how])


@pytest.fixture
def jpeg_folder(tmp_path) -> Path:
    """20 JPEG frames of a panning synthetic clip, named 000.jpg ... 019.jpg."""
    folder = tmp_path / "jpegs"
    folder.mkdir()
    for i, frame in enumerate(make_sequence(20, size=(160, 120), motion="pan", seed=5).frames):
        cv2.imwrite(str(folder / f"{i:03d}.jpg"), frame)
    return folder


def detect(args: list, capsys) -> tuple[int, str]:
    code = main([str(a) for a in args] + ["--quiet"])
    return code, capsys.readouterr().err


# ------------------------------------------------------------------------------------ item 2: images


def test_three_broken_jpegs_among_twenty_are_skipped_and_named(
    difference_profile, jpeg_folder, tmp_path, capsys
):
    for index, how in ((5, "cut"), (9, "empty"), (14, "junk")):
        break_jpeg(jpeg_folder / f"{index:03d}.jpg", how)
    out = tmp_path / "run"
    code, err = detect(["detect", jpeg_folder, "--out", out], capsys)
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "done" and summary["frames"] == 17
    assert summary["skipped_frames"] == [5, 9, 14]
    assert any("005.jpg, 009.jpg, 014.jpg" in w for w in summary["warnings"])
    for name, reason in (("005.jpg", "cut short"), ("009.jpg", "empty file"), ("014.jpg", "not an image")):
        assert any(name in w and reason in w for w in summary["warnings"]), (name, summary["warnings"])
    lines = [json.loads(line) for line in (out / "detections.jsonl").read_text().splitlines()]
    assert [r["frame_index"] for r in lines] == [i for i in range(20) if i not in (5, 9, 14)]
    # The frame after a skipped one is compared with the last good frame before it.
    calls = dict(difference_profile[0].calls)
    assert calls[6] == 4 and calls[10] == 8 and calls[15] == 13


def test_too_many_unreadable_images_fail_naming_all_and_the_rule(
    difference_profile, jpeg_folder, tmp_path, capsys
):
    broken = [2, 4, 6, 8, 10, 12]  # 6 of 20 > 25 %
    for index in broken:
        break_jpeg(jpeg_folder / f"{index:03d}.jpg", "junk")
    out = tmp_path / "run"
    code, err = detect(["detect", jpeg_folder, "--out", out], capsys)
    assert code == 2
    error = [line for line in err.splitlines() if line.startswith("motionscope: error:")]
    assert len(error) == 1 and "Traceback" not in err
    assert all(f"{i:03d}.jpg" in error[0] for i in broken) and "more than 25%" in error[0]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "error" and summary["skipped_frames"] == broken
    # Results of the good frames read before the limit was passed are kept.
    lines = (out / "detections.jsonl").read_text().splitlines()
    assert [json.loads(line)["frame_index"] for line in lines] == [0, 1, 3, 5, 7, 9, 11]


def test_the_limit_is_a_share_of_the_requested_range(jpeg_folder):
    from motionscope.sources.images import MAX_UNREADABLE_FRACTION

    assert MAX_UNREADABLE_FRACTION == 0.25
    for index in (1, 2, 3, 4, 5):
        break_jpeg(jpeg_folder / f"{index:03d}.jpg", "junk")
    # 5 of 20 is exactly a quarter: allowed.
    source = open_source(jpeg_folder)
    assert len(list(source)) == 15 and source.skipped_frames == [1, 2, 3, 4, 5]
    # With --end 8 the third unreadable one is already more than a quarter of the range: it stops there.
    source = open_source(jpeg_folder, end=8)
    with pytest.raises(InputError, match=r"images 001.jpg, 002.jpg, 003.jpg \(3 of 8 in the requested range"):
        list(source)
    assert source.skipped_frames == [1, 2, 3]


def test_a_cut_short_jpeg_is_used_in_part_only_when_asked(difference_profile, jpeg_folder, tmp_path, capsys):
    break_jpeg(jpeg_folder / "007.jpg", "cut")
    code, err = detect(["detect", jpeg_folder, "--out", tmp_path / "skip"], capsys)
    assert code == 0 and "skipped" in err and "--partial-images" in err
    assert json.loads((tmp_path / "skip" / "summary.json").read_text())["skipped_frames"] == [7]

    code, err = detect(["detect", jpeg_folder, "--out", tmp_path / "use", "--partial-images"], capsys)
    assert code == 0, err
    summary = json.loads((tmp_path / "use" / "summary.json").read_text())
    assert summary["skipped_frames"] == [] and summary["frames"] == 20
    assert any("007.jpg" in w and "used the part that decodes" in w for w in summary["warnings"])
    frames = {f.index: f.image for f in open_source(jpeg_folder, partial_images=True)}
    good = cv2.imread(str(jpeg_folder / "006.jpg"))
    assert frames[7].shape == good.shape
    assert abs(float(frames[7][:10].mean()) - float(good[:10].mean())) < 40  # the top rows did decode


# --------------------------------------------------------------------- item 6: range past the end


def test_start_past_the_end_reads_the_same_for_a_video_and_a_folder(
    difference_profile, jpeg_folder, tmp_path, capsys
):
    video = tmp_path / "clip.avi"
    write_video(str(video), make_sequence(20, size=(160, 120), motion="pan", seed=5).frames)
    errors = []
    for source in (video, jpeg_folder):
        code, err = detect(["detect", source, "--out", tmp_path / "out", "--start", 25], capsys)
        assert code == 2
        errors.append(err.strip())
    assert (
        errors[0]
        == f"motionscope: error: no frames in the requested range of {video}: --start 25 but it has 20 frame(s)"
    )
    assert errors[1] == (
        f"motionscope: error: no frames in the requested range of folder {jpeg_folder}: --start 25 but it has "
        "20 frame(s)"
    )


def test_an_input_too_short_for_a_run_is_refused_before_the_last_results_are_cleared(
    difference_profile, jpeg_folder, tmp_path, capsys
):
    out = tmp_path / "out"
    assert detect(["detect", jpeg_folder, "--out", out, "--masks", "--end", 4], capsys)[0] == 0
    kept = (out / "detections.jsonl").read_bytes()
    one = tmp_path / "one"
    one.mkdir()
    cv2.imwrite(str(one / "000.png"), cv2.imread(str(jpeg_folder / "000.jpg")))
    video = tmp_path / "one.avi"
    write_video(str(video), make_sequence(1, size=(160, 120), motion="pan", seed=5).frames)
    text = tmp_path / "notes.txt"  # FFmpeg would draw it as frames of white text
    text.write_text("a text file\n" * 50)
    for args, message in (
        ([one], f"{one} has only one frame in the requested range; motion needs at least two"),
        ([video], f"{video} has only one frame in the requested range; motion needs at least two"),
        ([jpeg_folder, "--start", 19], "has only one frame in the requested range"),
        ([jpeg_folder, "--start", 25], f"of folder {jpeg_folder}: --start 25 but it has 20 frame(s)"),
        (
            [jpeg_folder, "--end", 3, "--pair-gap", 3],
            "has only 3 frame(s) in the requested range; motion with --pair-gap 3",
        ),
        ([text], f"cannot open video {text} (a text file, not a video)"),
    ):
        code, err = detect(["detect", *args, "--out", out, "--masks"], capsys)
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1
        assert (out / "detections.jsonl").read_bytes() == kept
        assert len(list((out / "masks").glob("*.png"))) == 4


def test_a_video_header_that_undercounts_is_checked_by_counting(difference_profile, tmp_path):
    from motionscope.engine import Engine, EngineSettings

    video = tmp_path / "clip.avi"
    write_video(str(video), make_sequence(6, size=(160, 120), motion="pan", seed=5).frames)
    engine = Engine(EngineSettings(recognise=False, pair_gap=2))
    source = open_source(str(video), start=3)
    source._count = 1  # as an estimated header may say: the file has 6 frames
    engine.check_frame_count(source, str(video))  # frames 3, 4 and 5: enough for --pair-gap 2
    with pytest.raises(InputError, match="--start 6 but it has 6 frame"):
        engine.check_frame_count(open_source(str(video), start=6), str(video))
    with pytest.raises(InputError, match="has only 1 frame"):
        engine.check_frame_count(open_source(str(video), start=4, step=2), str(video))


# --------------------------------------------------------------------------- item 8: library noise


def _cli_stderr(args: list[str], tmp_path: Path) -> str:
    """stderr of the CLI in a fresh process (FFmpeg's log level is fixed at the first capture)."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("OPENCV_")}
    env["PYTHONPATH"] = str(SRC)
    proc = subprocess.run(
        [sys.executable, "-m", "motionscope.cli.main", *args, "--out", str(tmp_path / "out"), "--quiet"],
        capture_output=True,
        text=True,
        env=env,
        timeout=60,
    )
    assert proc.returncode == 2
    return proc.stderr


def test_a_broken_video_is_one_line_without_library_noise_unless_verbose(tmp_path):
    # An MP4 cut in half has no 'moov' atom: FFmpeg and OpenCV each print a line of their own.
    good = tmp_path / "good.mp4"
    writer = cv2.VideoWriter(str(good), cv2.VideoWriter_fourcc(*"mp4v"), 25, (64, 48))
    for frame in make_sequence(10, size=(64, 48), motion="pan").frames:
        writer.write(frame)
    writer.release()
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])

    quiet = _cli_stderr(["detect", str(cut)], tmp_path)
    assert quiet.splitlines() == [
        f"motionscope: error: cannot open video {cut} (unreadable, corrupt or unsupported format)"
    ]
    verbose = _cli_stderr(["detect", str(cut), "--verbose"], tmp_path)
    assert "moov atom not found" in verbose and verbose.splitlines()[-1] == quiet.strip()


def test_the_readme_states_the_rules_the_code_applies():
    from motionscope.sources import live, video
    from motionscope.sources.images import MAX_UNREADABLE_FRACTION

    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text()
    section = readme.split("\n## Reliability\n", 1)[1].split("\n## ", 1)[0]
    section = " ".join(section.split())
    assert f"more than {MAX_UNREADABLE_FRACTION:.0%} of the images in the requested range" in section
    assert f"(up to {video.MAX_CORRUPT_RUN} in a row)" in section
    assert f"stalls for {live.READ_TIMEOUT_MS / 1000:g} s" in section
    assert f"back-off ({live.DEFAULT_RECONNECT} tries)" in section
    assert "--partial-images" in section and "--verbose" in section
