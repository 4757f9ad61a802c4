"""Fault injection: what a run keeps when it is killed, runs out of disk, meets bad input or a bad stream.

Each test injects one fault and checks the same guarantee: no result written before the fault is lost
or mixed with another run's. Results folders hold one run's files; ``detections.jsonl`` holds whole
records only, each written after its frame's files; a write error or Ctrl-C ends in one line on stderr
and a non-zero exit. The table in README.md ("Reliability") maps each fault to its test here.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

import motionscope as ms
from motionscope.batch import BatchOptions, process_input, read_manifest
from motionscope.cli.main import main
from motionscope.engine import EngineSettings
from motionscope.pipeline import OutputOptions, detect_to_folder
from motionscope.results import read_jsonl
from motionscope.synthetic import make_sequence, write_video

REPO = Path(__file__).resolve().parents[1]


def run_cli(args, capsys) -> tuple[int, str]:
    try:
        code = main([str(a) for a in args])
    except KeyboardInterrupt:  # must never escape main(): fail the test, not the test session
        pytest.fail("KeyboardInterrupt escaped motionscope's main()")
    return code, capsys.readouterr().err


def one_error_line(err: str, start: str = "motionscope: error:") -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(start), err
    assert "Traceback" not in err
    return lines[0]


def whole_records(path: Path) -> list:
    """The records of a results file, checking that it ends with a complete line."""
    data = path.read_bytes()
    assert data == b"" or data.endswith(b"\n"), f"{path} ends in a partial line"
    return read_jsonl(path, on_torn_line=None)


def without_timings(results) -> list[dict]:
    out = []
    for r in results:
        d = r.to_dict()
        d.pop("timings_ms")
        out.append(d)
    return out


def subprocess_env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO / "src"), "PYTHONDONTWRITEBYTECODE": "1"}


def test_runs_into_several_results_folders_may_share_one_figures_folder(
    tmp_path, image_folder, difference_profile, capsys
):
    # The second run's --out held no earlier run, so the first run's panels were "in the way".
    figures = tmp_path / "figs"
    (figures).mkdir()
    (figures / "img_0_detection.png").write_bytes(b"a panel of an earlier run")
    for out in ("r1", "r2"):
        argv = ["detect", image_folder, "--out", tmp_path / out, "--figures", figures, "--quiet"]
        code, err = run_cli(argv, capsys)
        assert code == 0, err
    assert not (figures / "img_0_detection.png").exists()  # the panels are the tool's, replaced


def test_a_rerun_whose_second_frame_has_another_size_keeps_the_earlier_run(
    tmp_path, image_folder, difference_profile, capsys
):
    out = tmp_path / "out"
    assert run_cli(["detect", image_folder, "--out", out, "--masks", "--quiet"], capsys)[0] == 0
    earlier = (out / "detections.jsonl").read_bytes()
    mixed = tmp_path / "mixed"
    shutil.copytree(image_folder, mixed)
    cv2.imwrite(str(mixed / "img_1.png"), np.zeros((30, 40, 3), np.uint8))
    code, err = run_cli(["detect", mixed, "--out", out, "--masks", "--quiet"], capsys)
    assert code == 2 and "frame img_1 is 40x30 but earlier frames are" in one_error_line(err)
    assert (out / "detections.jsonl").read_bytes() == earlier and len(
        list((out / "masks").glob("*.png"))
    ) == 6


def test_scene_reruns_are_locked_and_stop_before_clearing_what_they_cannot_write(
    tmp_path, image_folder, capsys
):
    import fcntl

    out = tmp_path / "out"
    assert main(["scene", str(image_folder), "--out", str(out), "--legend"]) == 0
    earlier = (out / "scene.jsonl").read_bytes()
    with open(out / ".motionscope.lock", "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        code, err = run_cli(["scene", image_folder, "--out", out], capsys)
    assert code == 3 and "another run is writing into" in err
    shutil.rmtree(out / "scene")
    (out / "scene").write_text("in the way")
    code, err = run_cli(["scene", image_folder, "--out", out], capsys)
    assert code == 3 and "a file of that name is in the way" in err
    assert (out / "scene.jsonl").read_bytes() == earlier and len(list((out / "legend").glob("*.png"))) == 6


def test_a_demo_reruns_into_its_folder_from_another_working_folder(tmp_path, capsys, monkeypatch):
    (tmp_path / "sub").mkdir()
    monkeypatch.chdir(tmp_path / "sub")
    for _ in range(2):  # its recorded input path was "sub/../d/demo.avi", not its clip's
        assert main(["demo", "--out", "../d", "--frames", "3", "--quiet"]) == 0, capsys.readouterr().err
    # a second demo into the folder while one runs there: it rewrote demo.avi under the first
    import fcntl

    clip = (tmp_path / "d" / "demo.avi").read_bytes()
    with open(tmp_path / "d" / ".motionscope.lock", "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        code, err = run_cli(["demo", "--out", "../d", "--frames", "3", "--quiet"], capsys)
    assert code == 3 and "another demo is running in" in one_error_line(err)
    assert (tmp_path / "d" / "demo.avi").read_bytes() == clip


def test_figures_options_that_would_write_nothing_or_in_the_wrong_place_are_refused(
    tmp_path, image_folder, capsys, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    out = tmp_path / "out"
    # an empty FIGDIR wrote the panels into the current folder
    code, err = run_cli(["detect", image_folder, "--out", out, "--figures", ""], capsys)
    assert code == 2 and "--figures: expected a path, got an empty one" in one_error_line(err)
    # the default profile's only panels are the recognition's: FIGDIR stayed empty without a word
    code, err = run_cli(["detect", image_folder, "--out", out, "--figures", "f", "--no-recognition"], capsys)
    assert code == 2 and "cannot go with --no-recognition" in one_error_line(err)
    # the input in the figures folder: the message blamed --out
    code, err = run_cli(["detect", image_folder, "--out", out, "--figures", image_folder], capsys)
    assert code == 3 and "choose another --figures" in one_error_line(err)
    assert not list(tmp_path.glob("*.png")) and not (tmp_path / "f").exists()
    assert sorted(p.name for p in image_folder.iterdir()) == [f"img_{i}.png" for i in range(6)]


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX locks")
def test_a_second_writer_into_a_results_folder_is_refused(tmp_path, image_folder, difference_profile, capsys):
    # Two detects into one folder removed each other's files and mixed their masks; a detect into a
    # folder of a running batch left the batch's records under its own summary.
    import fcntl

    out = tmp_path / "out"
    assert run_cli(["detect", image_folder, "--out", out, "--masks", "--quiet"], capsys)[0] == 0
    assert not (out / ".motionscope.lock").exists()  # a finished run leaves no lock behind
    earlier = (out / "detections.jsonl").read_bytes()
    with open(out / ".motionscope.lock", "a+") as held:  # as a run writing there holds it
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        code, err = run_cli(["detect", image_folder, "--out", out, "--quiet"], capsys)
    assert code == 3 and "another run is writing into" in one_error_line(err)
    assert (out / "detections.jsonl").read_bytes() == earlier
    batch = tmp_path / "batch"
    batch.mkdir()
    with open(batch / ".batch.lock", "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        code, err = run_cli(["detect", image_folder, "--out", batch / "a", "--quiet"], capsys)
        assert code == 3 and "a batch is writing into" in one_error_line(err)
        (batch / "b").mkdir()
        (tmp_path / "link").symlink_to(batch / "b", target_is_directory=True)  # a link into it
        code, err = run_cli(["detect", image_folder, "--out", tmp_path / "link", "--quiet"], capsys)
        assert code == 3 and "a batch is writing into" in one_error_line(err)
        code, err = run_cli(["batch", image_folder, "--out", batch / "c", "--quiet"], capsys)
        assert code == 3 and "a batch is writing into" in one_error_line(err)  # a batch in a batch
    assert not (batch / "a" / "detections.jsonl").exists()


# -- stderr ----------------------------------------------------------------------------------------


def test_a_reader_of_stderr_that_goes_away_does_not_end_the_run(tmp_path, image_folder):
    # `2>&1 | head -1`: the progress events' BrokenPipeError ended the run (exit 1, no summary.json)
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "motionscope.cli.main", "detect", str(image_folder), "--out", str(out),
            "--json-progress", "--no-recognition"]  # fmt: skip
    proc = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=subprocess_env())
    proc.stderr.readline()  # one line, then the reader goes away
    proc.stderr.close()
    assert proc.wait(timeout=120) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "done" and summary["frames"] == 6
    assert len(whole_records(out / "detections.jsonl")) == 6


def test_a_process_without_stderr_warns_without_failing(monkeypatch):
    # (pythonw, a service: sys.stderr is None) print() said nothing; a write to it raised
    from motionscope.errors import warn

    monkeypatch.setattr(sys, "stderr", None)
    warn("nobody reads this")


def test_messages_from_several_threads_are_whole_lines(monkeypatch):
    # A live stream's reader thread warned beside the main thread's frame events: print() writes a
    # line and its end apart, and two JSON objects came out on one line.
    import io

    from motionscope.errors import set_json_messages, warn

    class SwitchingStream(io.StringIO):
        def write(self, text: str) -> int:  # lets another thread in after each write, as a pipe may
            written = super().write(text)
            time.sleep(0.0002)
            return written

    captured = SwitchingStream()
    monkeypatch.setattr(sys, "stderr", captured)
    set_json_messages(True)
    try:
        threads = [
            threading.Thread(target=lambda k=k: [warn(f"thread {k} message {i}") for i in range(100)])
            for k in range(4)
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        set_json_messages(False)
    lines = captured.getvalue().splitlines()
    assert len(lines) == 4 * 100 and all(json.loads(line)["event"] == "warning" for line in lines)


# -- disk full -------------------------------------------------------------------------------------


def _limit_file_size(limit: int):
    def apply() -> None:
        import resource

        # Python ignores SIGXFSZ, so a write past the limit fails with EFBIG after writing what fits:
        # exactly what a filling disk does to a buffered writer (the line is cut off part-way).
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return apply


@pytest.mark.skipif(sys.platform == "win32", reason="RLIMIT_FSIZE is POSIX")
def test_disk_full_mid_run_ends_in_one_line_keeps_whole_records_and_a_summary(tmp_path, image_folder):
    # A file-size limit makes detections.jsonl fill up after a few records, mid-line.
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "motionscope.cli.main", "detect", str(image_folder), "--out", str(out),
         "--quiet", "--no-recognition", "--masks"],
        capture_output=True, text=True, env=subprocess_env(), preexec_fn=_limit_file_size(3000), timeout=120,
    )  # fmt: skip
    assert proc.returncode != 0
    line = one_error_line(proc.stderr)
    assert "detections.jsonl" in line
    records = whole_records(out / "detections.jsonl")
    assert 1 <= len(records) < 6
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "error" and summary["frames"] == len(records)
    for r in records:  # every record kept has its mask
        assert (out / "masks" / f"{r.frame_name}.png").is_file()
    assert not list(out.rglob("*.tmp"))
    # The readers take the folder as it is.
    assert len(ms.read_results(out)) == len(records)
    assert main(["export", str(out), "--to", "mot", "--out", str(tmp_path / "mot.txt")]) == 0


def test_enospc_on_every_write_ends_in_one_line_and_never_a_partial_line(
    tmp_path, image_folder, difference_profile, monkeypatch, capsys
):
    """The disk fills up at frame 3 and stays full: the record being written is cut back, the rest fail."""
    import motionscope.outputs.writers as writers

    real_write, calls = os.write, []

    def full_disk_write(fd, data):
        calls.append(len(data))
        if len(calls) < 4:
            return real_write(fd, data)
        if len(calls) == 4:
            return real_write(fd, bytes(data[: len(data) // 2]))  # half a line fits
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    class FullFile:
        def __init__(self, *a, **k):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(writers.os, "write", full_disk_write)
    code, err = run_cli(["detect", image_folder, "--out", tmp_path / "out", "--quiet"], capsys)
    monkeypatch.undo()
    assert code == 3
    assert "No space left on device" in one_error_line(err)
    assert len(whole_records(tmp_path / "out" / "detections.jsonl")) == 3
    # And when the summary cannot be written either, it is still one line (the first error).
    monkeypatch.setattr(writers.os, "write", full_disk_write)
    monkeypatch.setattr(writers, "open", FullFile, raising=False)
    calls.clear()
    code, err = run_cli(["detect", image_folder, "--out", tmp_path / "out2", "--quiet"], capsys)
    assert code == 3 and "detections.jsonl" in one_error_line(err)
    assert len(whole_records(tmp_path / "out2" / "detections.jsonl")) == 3
    assert not list((tmp_path / "out2").glob("*.tmp"))


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs Linux's /dev/full")
def test_a_mask_the_disk_cannot_take_is_a_write_error_not_an_empty_file(tmp_path):
    from motionscope.errors import OutputError
    from motionscope.outputs.writers import write_png_atomic

    path = tmp_path / "00000.png"
    # The temporary file is /dev/full: every write to it fails with ENOSPC, as on a full disk.
    (tmp_path / "00000.png.tmp").symlink_to("/dev/full")
    with pytest.raises(OutputError, match="00000.png: No space left on device"):
        write_png_atomic(path, np.zeros((8, 8), np.uint8))
    assert not path.exists() and not (tmp_path / "00000.png.tmp").exists()


def test_an_annotated_video_the_disk_cannot_finish_is_one_line(tmp_path):
    pytest.importorskip("av")
    from motionscope.errors import OutputError
    from motionscope.outputs.video_encode import h264_encoder_name, open_mp4_encoder

    if h264_encoder_name() is None:
        pytest.skip("PyAV has no H.264 encoder here")
    encoder = open_mp4_encoder(tmp_path / "annotated.mp4", 25.0, (64, 48))
    encoder.write(np.zeros((48, 64, 3), np.uint8))
    real = encoder._container

    class FullDiskContainer:
        """Muxes as the real one; closing fails as PyAV does when the index (moved to the front for
        +faststart) no longer fits on the disk."""

        mux = real.mux

        def close(self):
            real.close()
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp_path / "annotated.mp4"))

    encoder._container = FullDiskContainer()
    with pytest.raises(OutputError) as caught:
        encoder.close()
    assert str(caught.value) == f"cannot write {tmp_path / 'annotated.mp4'}: No space left on device"


def test_a_torn_last_line_is_left_out_and_reported_by_every_reader(
    tmp_path, image_folder, difference_profile, capsys
):
    out = tmp_path / "out"
    detect_to_folder(str(image_folder), out, EngineSettings(), OutputOptions(progress="quiet"))
    path = out / "detections.jsonl"
    data = path.read_bytes()
    path.write_bytes(data + data.splitlines(keepends=True)[2][:57])  # a crash while writing a 7th line
    assert len(read_jsonl(path)) == 6
    assert "incomplete last line left out" in capsys.readouterr().err
    for argv in (["export", out, "--to", "csv", "--out", tmp_path / "x.csv"], ["report", out]):
        assert main([str(a) for a in argv]) == 0, capsys.readouterr().err
    path.write_bytes(data[:-1] + b"\n" + b'{"frame_index": oops\n')  # a bad line is still an error
    with pytest.raises(ms.InputError, match=":7: not valid JSON"):
        read_jsonl(path)


# -- Ctrl-C ----------------------------------------------------------------------------------------


def test_ctrl_c_mid_frame_keeps_every_record_with_its_mask(
    tmp_path, image_folder, difference_profile, monkeypatch, capsys
):
    import motionscope.outputs.writers as writers

    real_encode, count = cv2.imencode, []

    def encode_then_interrupt(ext, image, *a):
        count.append(1)
        if len(count) == 4:  # Ctrl-C while frame 3's mask is being written
            raise KeyboardInterrupt
        return real_encode(ext, image, *a)

    monkeypatch.setattr(writers.cv2, "imencode", encode_then_interrupt)
    out = tmp_path / "out"
    code, err = run_cli(["detect", image_folder, "--out", out, "--masks", "--quiet"], capsys)
    assert code == 130
    assert (
        err.strip() == f"motionscope: interrupted; the results of 3 frame(s) written so far are kept in {out}"
    )
    records = whole_records(out / "detections.jsonl")
    masks = sorted(p.stem for p in (out / "masks").glob("*.png"))
    assert [r.frame_name for r in records] == masks == ["img_0", "img_1", "img_2"]
    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"


def test_a_ctrl_c_signal_between_a_frames_files_lets_the_frame_finish(
    tmp_path, image_folder, difference_profile, monkeypatch, capsys
):
    # The signal, as a user's Ctrl-C sends it, right after frame 3's mask is on disk: its record
    # was then missing (a mask without a record, and in the annotated video a lost packet).
    import motionscope.outputs.sinks as sinks

    real_write, count = sinks.write_png_atomic, []

    def write_then_signal(path, image):
        real_write(path, image)
        count.append(1)
        if len(count) == 4:
            signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(sinks, "write_png_atomic", write_then_signal)
    out = tmp_path / "out"
    code, err = run_cli(["detect", image_folder, "--out", out, "--masks", "--quiet"], capsys)
    assert code == 130
    assert "the results of 4 frame(s) written so far" in err
    records = whole_records(out / "detections.jsonl")
    masks = sorted(p.stem for p in (out / "masks").glob("*.png"))
    assert [r.frame_name for r in records] == masks == ["img_0", "img_1", "img_2", "img_3"]
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # its handler back


def test_ctrl_c_before_anything_is_written_does_not_claim_results(
    tmp_path, image_folder, difference_profile, monkeypatch, capsys
):
    def interrupted_open(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr("motionscope.pipeline.open_source", interrupted_open)
    code, err = run_cli(["detect", image_folder, "--out", tmp_path / "never", "--quiet"], capsys)
    assert code == 130 and err.strip() == "motionscope: interrupted"
    assert not (tmp_path / "never").exists()


def test_ctrl_c_during_start_up_is_one_line_not_a_traceback():
    # In a child process: on a motionscope without the fix the interrupt would end this test session.
    code = (
        "import sys, motionscope.cli.main as m\n"
        "def boom(): raise KeyboardInterrupt\n"
        "m.build_parser = boom\n"
        "sys.exit(m.main(['detect', 'x', '--out', 'y']))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=subprocess_env(), timeout=60
    )
    assert proc.returncode == 130 and proc.stderr.strip() == "motionscope: interrupted", proc.stderr


def test_ctrl_c_in_a_batch_input_keeps_its_partial_results(
    tmp_path, image_folder, difference_profile, fail_engine_after
):
    fail_engine_after(4)
    outcome = process_input(str(image_folder), str(tmp_path), "frames", BatchOptions())
    assert outcome["status"] == "interrupted"
    assert len(whole_records(tmp_path / "frames" / "detections.jsonl")) == 4
    assert json.loads((tmp_path / "frames" / "summary.json").read_text())["status"] == "interrupted"
    assert not list(tmp_path.glob(".*.partial-*"))


# -- SIGTERM (kill, timeout, docker stop, a scheduler) ---------------------------------------------


def _terminate_once(proc: subprocess.Popen, ready, timeout: float = 90) -> None:
    """SIGTERM to ``proc`` as soon as ``ready()`` holds; skip the test when it finished first."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and proc.poll() is None:
        if ready():
            proc.send_signal(signal.SIGTERM)
            return
        time.sleep(0.02)
    proc.kill()
    pytest.skip("the run finished (or hung) before it could be terminated mid-way")


def _lines(path: Path) -> int:
    return path.read_bytes().count(b"\n") if path.is_file() else 0


@pytest.mark.skipif(sys.platform == "win32", reason="SIGTERM is POSIX")
def test_sigterm_mid_run_keeps_the_results_and_writes_the_summary_like_ctrl_c(tmp_path):
    clip = tmp_path / "clip.avi"
    write_video(str(clip), make_sequence(150, size=(160, 120), motion="pan").frames)
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "motionscope.cli.main", "detect", str(clip), "--out", str(out),
            "--quiet", "--no-recognition", "--masks"]  # fmt: skip
    proc = subprocess.Popen(argv, env=subprocess_env(), stderr=subprocess.PIPE, text=True)
    _terminate_once(proc, lambda: _lines(out / "detections.jsonl") >= 3)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    line = one_error_line(err, start="motionscope: terminated; the results of")
    records = whole_records(out / "detections.jsonl")
    assert f"of {len(records)} frame(s)" in line
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["frames"] == len(records)
    for r in records:
        assert (out / "masks" / f"{r.frame_name}.png").is_file()


def test_an_interrupt_under_json_progress_is_a_json_event_and_main_restores_sigterm(
    tmp_path, image_folder, difference_profile, fail_engine_after, capsys
):
    def handler(signum, frame):  # what an embedding program had installed
        pass

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        fail_engine_after(2)
        code, err = run_cli(["detect", image_folder, "--out", tmp_path / "out", "--json-progress"], capsys)
        assert code == 130
        events = [json.loads(line) for line in err.splitlines()]  # every line is JSON
        assert events[-2]["event"] == "end" and events[-2]["status"] == "interrupted"
        assert events[-1]["event"] == "interrupted" and events[-1]["exit_code"] == 130
        # the message alone, as an error event's (the text line adds "motionscope: ")
        assert events[-1]["message"].startswith(
            "interrupted; the results of 2 frame(s) written so far are kept"
        )
        assert signal.getsignal(signal.SIGTERM) is handler
    finally:
        signal.signal(signal.SIGTERM, previous)


@pytest.mark.skipif(sys.platform == "win32", reason="SIGTERM is POSIX")
def test_sigterm_mid_batch_counts_the_frames_of_the_inputs_it_stopped(tmp_path):
    clips = []
    for n in range(2):
        clips.append(tmp_path / f"clip{n}.avi")
        write_video(str(clips[-1]), make_sequence(400, size=(160, 120), motion="pan", seed=n).frames)
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "motionscope.cli.main", "batch", *map(str, clips), "--out", str(out),
            "--quiet", "--workers", "2", "--no-recognition"]  # fmt: skip
    proc = subprocess.Popen(argv, env=subprocess_env(), stderr=subprocess.PIPE, text=True)
    _terminate_once(
        proc,
        lambda: all(
            any(_lines(p / "detections.jsonl") >= 3 for p in out.glob(f".clip{n}.partial-*"))
            for n in range(2)
        ),
    )
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    line = one_error_line(err, start="motionscope: terminated; the results of")
    manifest = read_manifest(out)
    kept = {i["folder"]: i for i in manifest["inputs"]}
    assert {i["status"] for i in kept.values()} == {"interrupted"}
    for folder, item in kept.items():  # each stopped input's frames, as its folder holds them
        assert item["frames"] == len(whole_records(out / folder / "detections.jsonl")) >= 3
    assert f"of {sum(i['frames'] for i in kept.values())} frame(s)" in line
    assert not list(out.glob(".*.partial-*"))


# -- kill -9, then resume --------------------------------------------------------------------------


def test_kill_9_mid_batch_then_resume_keeps_done_inputs_and_finishes(tmp_path):
    clips = []
    for n in range(3):
        path = tmp_path / "in" / f"clip{n}.avi"
        path.parent.mkdir(exist_ok=True)
        write_video(str(path), make_sequence(40, size=(160, 120), motion="pan", seed=n).frames)
        clips.append(str(path))
    out = tmp_path / "out"
    argv = [sys.executable, "-m", "motionscope.cli.main", "batch", *clips, "--out", str(out), "--quiet",
            "--workers", "1", "--no-recognition"]  # fmt: skip
    proc = subprocess.Popen(argv, env=subprocess_env(), start_new_session=True, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 90
    try:  # kill -9 (the whole process group) once clip0 is done and clip1 has results on disk
        while time.monotonic() < deadline and proc.poll() is None:
            partial = [p / "detections.jsonl" for p in out.glob(".clip1.partial-*")]
            if (out / "clip0" / "summary.json").is_file() and any(
                p.is_file() and p.stat().st_size for p in partial
            ):
                break
            time.sleep(0.02)
        else:
            pytest.skip(
                "the batch finished before it could be killed mid-input (machine too fast or too slow)"
            )
        os.killpg(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
        proc.stderr.close()
    done0 = (out / "clip0" / "detections.jsonl").read_bytes()
    stamp0 = (out / "clip0" / "detections.jsonl").stat().st_mtime_ns
    for partial in out.glob(".*.partial-*"):  # what the kill left: whole records only
        if (partial / "detections.jsonl").is_file():
            whole_records(partial / "detections.jsonl")
    resumed = subprocess.run(argv, env=subprocess_env(), capture_output=True, text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr
    manifest = read_manifest(out)
    assert manifest["counts"] == {"done": 3}
    assert [i["skipped"] for i in manifest["inputs"]][0] is True
    assert (out / "clip0" / "detections.jsonl").read_bytes() == done0
    assert (out / "clip0" / "detections.jsonl").stat().st_mtime_ns == stamp0
    assert [p.name for p in out.glob(".*")] == [".batch.lock"]
    # The interrupted input was redone whole: the same records as a clean run, nothing mixed in.
    clean = list(ms.detect(clips[1], recognise=False))
    assert without_timings(whole_records(out / "clip1" / "detections.jsonl")) == without_timings(clean)


# -- stale results folder --------------------------------------------------------------------------


def test_a_rerun_into_the_same_folder_leaves_no_file_of_the_earlier_run(
    tmp_path, image_folder, difference_profile, capsys
):
    out = tmp_path / "out"
    code, err = run_cli(
        ["detect", image_folder, "--out", out, "--masks", "--video", "--scene-maps", "--quiet"], capsys
    )
    assert code == 0, err
    assert main(["export", str(out), "--to", "mot"]) == 0 and main(["export", str(out), "--to", "coco"]) == 0
    assert main(["report", str(out)]) == 0
    (out / "notes.txt").write_text("mine")
    for name in ("mot.txt", "coco.json", "report.html", "annotated.mp4", "masks"):
        assert (out / name).exists()
    earlier = (out / "detections.jsonl").read_bytes()
    # A mistyped option changes nothing.
    code, err = run_cli(["detect", image_folder, "--out", out, "--profile", "nope", "--quiet"], capsys)
    assert code != 0 and (out / "detections.jsonl").read_bytes() == earlier and (out / "masks").is_dir()
    # A real rerun replaces the whole run.
    code, err = run_cli(["detect", image_folder, "--out", out, "--end", "3", "--quiet"], capsys)
    assert code == 0, err
    left = sorted(p.name for p in out.iterdir())
    assert left == ["detections.jsonl", "notes.txt", "summary.json"]
    assert len(whole_records(out / "detections.jsonl")) == 3
    assert json.loads((out / "summary.json").read_text())["frames"] == 3


def test_a_rerun_that_cannot_write_its_files_keeps_the_earlier_run(
    tmp_path, image_folder, difference_profile, capsys, monkeypatch
):
    # Each of these removed the earlier detections.jsonl and summary.json first and failed after.
    import motionscope.pipeline as pipeline

    out = tmp_path / "out"
    assert run_cli(["detect", image_folder, "--out", out, "--masks", "--quiet"], capsys)[0] == 0
    earlier = {name: (out / name).read_bytes() for name in ("detections.jsonl", "summary.json")}

    def kept() -> bool:
        return all((out / name).read_bytes() == data for name, data in earlier.items())

    # annotated.mp4 is a folder (it failed only after 11 frames, the earlier files overwritten)
    (out / "annotated.mp4").mkdir()
    code, err = run_cli(["detect", image_folder, "--out", out, "--video", "--quiet"], capsys)
    assert code == 3 and "annotated.mp4: a folder of that name is in the way" in err and kept()
    (out / "annotated.mp4").rmdir()
    # masks/ holds the earlier masks but cannot be emptied (as with no write access to it)
    real_access = os.access
    monkeypatch.setattr(
        pipeline.os, "access", lambda p, mode: Path(p).name != "masks" and real_access(p, mode)
    )
    code, err = run_cli(["detect", image_folder, "--out", out, "--masks", "--quiet"], capsys)
    assert code == 3 and "cannot remove the earlier run's files in" in err and kept()
    assert len(list((out / "masks").glob("*.png"))) == 6
    monkeypatch.undo()
    # masks is a file where --masks writes a folder
    shutil.rmtree(out / "masks")
    (out / "masks").write_text("not a folder")
    code, err = run_cli(["detect", image_folder, "--out", out, "--masks", "--quiet"], capsys)
    assert code == 3 and "a file of that name is in the way" in err and kept()
    assert len(err.strip().splitlines()) == 1
    # a figures folder of panels it cannot empty, or a file given as one
    (out / "masks").unlink()
    figures = tmp_path / "figures"
    figures.mkdir()
    (figures / "img_1_recognition.png").write_bytes(b"an earlier panel")
    monkeypatch.setattr(
        pipeline.os, "access", lambda p, mode: Path(p).name != "figures" and real_access(p, mode)
    )
    code, err = run_cli(["detect", image_folder, "--out", out, "--figures", figures, "--quiet"], capsys)
    assert code == 3 and f"cannot remove the earlier run's files in {figures}" in err and kept()
    monkeypatch.undo()
    code, err = run_cli(["detect", image_folder, "--out", out, "--figures", out / "summary.json"], capsys)
    assert code == 3 and "it is a file" in err and kept()


def test_a_folder_without_an_earlier_run_keeps_the_users_files(
    tmp_path, image_folder, difference_profile, capsys
):
    # Files named like a run's in a folder no run wrote are the user's: none was removed, a run
    # that would write over them stops before it does.
    out = tmp_path / "out"
    (out / "masks").mkdir(parents=True)
    (out / "masks" / "my_gt.png").write_bytes(b"mine")
    (out / "report.html").write_text("mine")
    (out / "annotated.mp4").write_bytes(b"mine")
    code, err = run_cli(["detect", image_folder, "--out", out, "--masks", "--quiet"], capsys)
    assert code == 3 and "holds no earlier motionscope run" in one_error_line(err, "motionscope:")
    assert not (out / "detections.jsonl").exists()
    code, err = run_cli(["detect", image_folder, "--out", out, "--quiet"], capsys)
    assert code == 0, err
    assert (out / "masks" / "my_gt.png").read_bytes() == b"mine"
    assert (out / "report.html").read_text() == "mine" and (out / "annotated.mp4").read_bytes() == b"mine"
    # A rerun removes what the earlier run says it wrote: it wrote no masks and no video, so the
    # user's masks/my_gt.png and annotated.mp4 stay (the second run removed what the first had kept).
    code, err = run_cli(["detect", image_folder, "--out", out, "--end", "4", "--quiet"], capsys)
    assert code == 0, err
    assert (out / "masks" / "my_gt.png").read_bytes() == b"mine" and (
        out / "annotated.mp4"
    ).read_bytes() == b"mine"
    assert json.loads((out / "summary.json").read_text())["outputs"] == {
        "masks": False,
        "video": False,
        "scene_maps": False,
    }


def test_a_run_never_removes_or_writes_over_its_own_input(tmp_path, image_folder, difference_profile, capsys):
    out = tmp_path / "out"
    assert run_cli(["detect", image_folder, "--out", out, "--masks", "--quiet"], capsys)[0] == 0
    earlier = (out / "detections.jsonl").read_bytes()
    # the run's own masks as input: they were removed under it and the run failed
    code, err = run_cli(["detect", out / "masks", "--out", out, "--masks", "--quiet"], capsys)
    assert code == 3 and "lies among the files a run writes" in one_error_line(err, "motionscope:")
    assert (
        len(list((out / "masks").glob("*.png"))) == 6 and (out / "detections.jsonl").read_bytes() == earlier
    )
    # a video in the results folder under the name of the annotated video
    clip = make_sequence(n_frames=6, size=(64, 48), seed=3)
    write_video(out / "annotated.mp4", clip.frames, fps=10)
    video = (out / "annotated.mp4").read_bytes()
    code, err = run_cli(["detect", out / "annotated.mp4", "--out", out, "--video", "--quiet"], capsys)
    assert code == 3 and "lies among the files a run writes" in err
    assert (out / "annotated.mp4").read_bytes() == video
    # without --video it is only read (the earlier run wrote no annotated.mp4: not its to remove)
    code, err = run_cli(["detect", out / "annotated.mp4", "--out", out, "--quiet"], capsys)
    assert code == 0 and (out / "annotated.mp4").read_bytes() == video
    # the scene verb's legend images as its input
    scene_out = tmp_path / "scene"
    assert main(["scene", str(image_folder), "--out", str(scene_out), "--legend"]) == 0
    code, err = run_cli(["scene", scene_out / "legend", "--out", scene_out], capsys)
    assert code == 3 and "lies among the files a run writes" in err
    assert len(list((scene_out / "legend").glob("*.png"))) == 6


def test_a_rerun_whose_input_fails_in_its_first_frames_keeps_the_earlier_run(
    tmp_path, image_folder, difference_profile, capsys
):
    out = tmp_path / "out"
    assert run_cli(["detect", image_folder, "--out", out, "--masks", "--quiet"], capsys)[0] == 0
    earlier = (out / "detections.jsonl").read_bytes()
    clip = make_sequence(n_frames=12, size=(64, 48), seed=3)
    write_video(tmp_path / "clip.avi", clip.frames, fps=10)
    data = (tmp_path / "clip.avi").read_bytes()
    (tmp_path / "cut.avi").write_bytes(data[: len(data) // 2])  # its header still says 12 frames
    (tmp_path / "still.mp4").write_bytes((image_folder / "img_0.png").read_bytes())  # one frame
    for argv in (
        [tmp_path / "cut.avi", "--start", "10"],
        [tmp_path / "still.mp4"],
        [image_folder, "--start", "5"],  # one image in the range
    ):
        code, err = run_cli(["detect", *argv, "--out", out, "--masks", "--quiet"], capsys)
        assert code == 2, (argv, err)
        one_error_line(err)
        assert (out / "detections.jsonl").read_bytes() == earlier, argv
        assert len(list((out / "masks").glob("*.png"))) == 6, argv


@pytest.mark.skipif(sys.platform != "linux", reason="a file name of bytes that are not UTF-8 is a Linux one")
def test_frame_names_that_are_not_utf8_are_read_reported_exported_and_scored(
    tmp_path, image_folder, difference_profile, capsys
):
    # OpenCV's imread crashed the process (report, eval) on such a name; the CSV export failed.
    odd = tmp_path / os.fsdecode(b"fr\xff")
    odd.mkdir()
    for png in image_folder.glob("*.png"):
        shutil.copy(png, odd / os.fsdecode(b"fr\xff" + png.name.encode()))
    out = tmp_path / "out"
    assert run_cli(["detect", odd, "--out", out, "--masks", "--video", "--quiet"], capsys)[0] == 0
    assert main(["report", str(out)]) == 0 and (out / "report.html").is_file()
    assert main(["export", str(out), "--to", "csv"]) == 0
    assert os.fsencode(odd.name) in (out / "detections.csv").read_bytes()  # the name's own bytes
    gt = tmp_path / "gt" / "Annotations" / "480p" / odd.name
    gt.mkdir(parents=True)
    for mask in (out / "masks").glob("*.png"):
        shutil.copy(mask, gt / mask.name)
    from motionscope.evaluate import evaluate_run

    scored = evaluate_run(tmp_path / "gt", out, warmup=0)
    assert scored.sequences[0].j_frames > 0 and scored.J == 1.0  # the masks scored against themselves


@pytest.mark.parametrize("verb", ["detect", "batch", "scene", "demo", "report"])
def test_an_empty_out_is_refused_not_the_current_folder(tmp_path, image_folder, capsys, monkeypatch, verb):
    monkeypatch.chdir(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    args = {"demo": [], "report": [str(tmp_path)]}.get(verb, [str(image_folder)])
    code, err = run_cli([verb, *args, "--out", ""], capsys)
    assert code == 2 and "--out: expected a path, got an empty one" in one_error_line(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_a_pattern_matching_no_file_says_so(tmp_path, capsys):
    code, err = run_cli(["detect", str(tmp_path / "clips*.mp4"), "--out", tmp_path / "out"], capsys)
    assert code == 2 and "no file matches the pattern" in one_error_line(err)  # was "no images found"


def test_a_scene_rerun_leaves_no_map_of_the_earlier_run(tmp_path, image_folder, capsys):
    out = tmp_path / "out"
    assert main(["scene", str(image_folder), "--out", str(out), "--legend"]) == 0
    assert len(list((out / "scene").glob("*.png"))) == 6
    assert main(["scene", str(image_folder / "img_2.png"), "--out", str(out)]) == 0
    assert sorted(p.name for p in (out / "scene").iterdir()) == ["img_2.png"]
    assert not (out / "legend").exists()
    assert [json.loads(line)["name"] for line in (out / "scene.jsonl").read_text().splitlines()] == ["img_2"]


# -- corrupt input ---------------------------------------------------------------------------------


def test_a_corrupt_image_mid_folder_loses_no_earlier_result(
    tmp_path, image_folder, difference_profile, capsys
):
    clean = without_timings(ms.detect(image_folder, end=3))
    (image_folder / "img_3.png").write_bytes(os.urandom(300))
    out = tmp_path / "out"
    code, err = run_cli(["detect", image_folder, "--out", out, "--masks", "--quiet"], capsys)
    records = whole_records(out / "detections.jsonl")
    summary = json.loads((out / "summary.json").read_text())
    assert without_timings(records[:3]) == clean  # frames before the bad image, exactly as without it
    if code == 0:  # the image is skipped and reported
        assert summary["status"] == "done" and "img_3" not in [r.frame_name for r in records]
        assert len(records) == 5
    else:  # or the run stops there with one line, keeping what it had
        one_error_line(err)
        assert summary["status"] == "error" and len(records) == 3
    assert sorted(p.stem for p in (out / "masks").glob("*.png")) == [r.frame_name for r in records]


def test_corrupt_video_frames_lose_no_result(tmp_path, difference_profile):
    from tests.test_reliability import corrupt_mjpeg_frames

    path = tmp_path / "clip.avi"
    frames = make_sequence(20, size=(160, 120), motion="pan", seed=5).frames
    write_video(str(path), frames)
    clean = {r.frame_index: r for r in ms.detect(path)}
    corrupt_mjpeg_frames(path, [8])
    out = tmp_path / "out"
    summary = detect_to_folder(str(path), out, EngineSettings(), OutputOptions(progress="quiet"))
    records = whole_records(out / "detections.jsonl")
    assert summary["status"] == "done" and summary["skipped_frames"] == [8]
    assert [r.frame_index for r in records] == [i for i in range(20) if i != 8]
    assert without_timings(records[:8]) == without_timings([clean[i] for i in range(8)])


# -- network streams (loopback only) ---------------------------------------------------------------


@pytest.fixture
def quick_stream(monkeypatch):
    monkeypatch.setattr("motionscope.sources.live.DEFAULT_RECONNECT", 1)
    monkeypatch.setattr("motionscope.sources.live.DEFAULT_BACKOFF_S", 0.05)
    monkeypatch.setattr("motionscope.sources.live.READ_TIMEOUT_MS", 1500)


@pytest.mark.parametrize("fault", ["drops", "stalls"])
def test_a_stream_that_drops_or_stalls_keeps_every_frame_received(
    tmp_path, difference_profile, quick_stream, fault
):
    from tests.test_live import MjpegServer

    hold = 30.0 if fault == "stalls" else 0.0
    out = tmp_path / "out"
    t0 = time.monotonic()
    with MjpegServer(fps=50, max_frames=15, max_seconds=40, hold_s=hold) as server:
        summary = detect_to_folder(server.url, out, EngineSettings(), OutputOptions(progress="quiet"))
        sent = server.latest_sent
    assert time.monotonic() - t0 < 20  # a silent server does not hang the run
    records = whole_records(out / "detections.jsonl")
    assert summary["status"] == "done" and summary["frames"] == len(records) >= 2
    indices = [r.frame_index for r in records]
    assert indices == sorted(set(indices)) and indices[-1] <= sent
    assert any("stream ended" in w for w in summary["warnings"])


def test_interrupts_are_held_back_for_a_block_and_dropped_in_an_interrupted_runs_clean_up():
    from motionscope.errors import interrupts_deferred

    done = []
    with pytest.raises(KeyboardInterrupt):
        with interrupts_deferred():
            signal.raise_signal(signal.SIGINT)
            done.append("the rest of the block")  # it ran to its end first
    assert done == ["the rest of the block"]
    with interrupts_deferred(drop=True):  # a second Ctrl-C while a stopped run writes its summary
        signal.raise_signal(signal.SIGINT)
        done.append("clean-up")
    assert done[-1] == "clean-up" and signal.getsignal(signal.SIGINT) is signal.default_int_handler
