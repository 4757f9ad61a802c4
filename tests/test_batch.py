"""``motionscope batch``: one folder per input, manifest, resume, worker crashes, and the Ray engine."""

from __future__ import annotations

import importlib.util
import json
import multiprocessing
import os
import time
from pathlib import Path

import pytest

from motionscope.batch import (
    BatchOptions,
    assign_folders,
    expand_inputs,
    input_stem,
    process_input,
    read_manifest,
    run_batch,
)
from motionscope.cli.main import main
from motionscope.errors import OptionError
from motionscope.pipeline import PipelineSettings
from motionscope.synthetic import make_sequence, write_video

# Workers are spawned (see motionscope.batch._default_context): they start from a fresh interpreter, so
# the stand-in detector is installed inside each worker by the per-input functions below.
SPAWN = multiprocessing.get_context("spawn")


def with_stand_in(spec: str, out_dir: str, folder: str, options: BatchOptions) -> dict:
    """The real per-input function, with the fast stand-in detector installed in the worker."""
    import motionscope.engine
    from tests.conftest import DifferenceDetector

    motionscope.engine.build_detector = lambda name, overrides=None: DifferenceDetector()
    motionscope.engine.make_recogniser = lambda settings: None
    return process_input(spec, out_dir, folder, options)


@pytest.fixture
def stand_in_workers(monkeypatch, difference_profile):
    """Stand-in detector in this process (option checks) and in every worker (the runs)."""
    monkeypatch.setattr("motionscope.batch.process_input", with_stand_in)


@pytest.fixture
def clips(tmp_path) -> list[Path]:
    """Three 10-frame clips, two of them with the same stem, and one file that is not a video."""
    paths = [tmp_path / "a" / "clip.avi", tmp_path / "b" / "clip.avi", tmp_path / "other.avi"]
    for n, path in enumerate(paths):
        path.parent.mkdir(exist_ok=True)
        write_video(str(path), make_sequence(10, size=(96, 64), motion="pan", seed=n).frames)
    broken = tmp_path / "broken.avi"
    broken.write_bytes(b"this is not a video" * 10)
    return [*paths, broken]


def test_folder_names_are_stems_made_unique_and_stable():
    # Equal stems in different folders: the folders name them (many <clip>/video.mp4 -> the clip names).
    assert assign_folders(["x/clip.mp4", "y/clip.mp4", "z/clip.avi", "w/other.mp4"]) == [
        "x", "y", "z", "other",
    ]  # fmt: skip
    # Equal stems whose folders do not tell them apart: -2, -3 in input order.
    assert assign_folders(["clip.mp4", "clip.avi", "a/x/clip.mp4", "b/x/clip.mp4"]) == [
        "clip", "clip-2", "clip-3", "clip-4",
    ]  # fmt: skip
    # A folder name that is already taken by another input's stem still gets a suffix.
    assert assign_folders(["x.mp4", "x/clip.mp4", "y/clip.mp4"]) == ["x", "x-2", "y"]
    # An earlier manifest keeps its assignment even when the order changes.
    previous = {os.path.abspath("y/clip.mp4"): "clip", os.path.abspath("x/clip.mp4"): "clip-2"}
    assert assign_folders(["x/clip.mp4", "y/clip.mp4", "v/clip.mp4"], previous) == [
        "clip-2",
        "clip",
        "v",
    ]
    assert input_stem("frames/seq01/") == "seq01"
    # a pattern is named after the folder it reads from (it was the pattern mangled: "data_.png",
    # and "work_shared_..._bus_0001_.jpg" for a long one, a folder named like an image)
    assert input_stem("data/*.png") == "data"
    assert input_stem("/data/JPEGImages/480p/bus/000*.jpg") == "bus"
    assert input_stem("../..") == "input"


def test_an_existing_file_with_glob_characters_in_its_name_is_named_as_a_file(tmp_path):
    # as open_source reads it: a file, so its stem (or its folder's name), not a cleaned-up pattern
    for parent in ("a", "b"):
        (tmp_path / parent).mkdir()
        (tmp_path / parent / "take[1].mp4").write_bytes(b"")
    a, b = (str(tmp_path / p / "take[1].mp4") for p in ("a", "b"))
    assert input_stem(a) == "take_1"
    assert assign_folders([a, b]) == ["a", "b"]
    # one that does not exist is a pattern, named after its folder
    assert input_stem("clips/take[2].mp4") == "clips"


def test_a_quoted_pattern_of_videos_is_one_input_per_video_and_one_of_images_a_sequence(tmp_path, clips):
    frames = tmp_path / "frames"
    frames.mkdir()
    for k in range(3):
        (frames / f"{k:05d}.png").write_bytes(b"")
    videos = str(tmp_path / "*.avi")
    assert expand_inputs([videos, str(frames / "*.png")]) == [
        str(tmp_path / "broken.avi"),
        str(tmp_path / "other.avi"),
        str(frames / "*.png"),  # an image sequence, as detect reads it
    ]
    assert expand_inputs([str(tmp_path / "?")]) == [str(tmp_path / "a"), str(tmp_path / "b")]  # folders
    nothing = str(tmp_path / "*.mkv")
    assert expand_inputs([nothing, "camera:0", "rtsp://host/live?x=[1]"]) == [
        nothing,
        "camera:0",
        "rtsp://host/live?x=[1]",
    ]
    (frames / "notes.txt").write_text("left out, as detect leaves it out")
    assert expand_inputs([str(frames / "*")]) == [str(frames / "*")]
    (frames / "clip.avi").write_bytes(b"")
    with pytest.raises(OptionError, match="matches images and videos or folders"):
        expand_inputs([str(frames / "*")])
    # A name with glob characters that exists is that file, not a pattern (here matching clip1.avi).
    (tmp_path / "clip[1].avi").write_bytes(b"")
    (tmp_path / "clip1.avi").write_bytes(b"")
    assert expand_inputs([str(tmp_path / "clip[1].avi")]) == [str(tmp_path / "clip[1].avi")]


def test_an_interrupt_counts_the_frames_this_run_kept_and_the_manifest_those_each_folder_holds(tmp_path):
    from motionscope.batch import BatchItem, _mark_interrupted

    def folder(name, status, frames, age_s=0.0):
        (tmp_path / name).mkdir()
        path = tmp_path / name / "summary.json"
        path.write_text(json.dumps({"status": status, "frames": frames}))
        os.utime(path, (path.stat().st_atime, path.stat().st_mtime - age_s))

    folder("stopped", "interrupted", 12)  # kept by the worker this run stopped
    folder("finished", "done", 30)  # finished as the signal came
    folder("stale", "error", 40, age_s=3600)  # an earlier run's: this run never started it
    items = [BatchItem(input=n, folder=n) for n in ("stopped", "finished", "stale", "never")]
    items.append(BatchItem(input="failed", folder="failed", status="error"))
    assert _mark_interrupted(items, tmp_path, since=time.time() - 60) == 12 + 30
    assert [(i.status, i.frames) for i in items] == [
        ("interrupted", 12),
        ("done", 30),
        ("interrupted", 40),  # what its folder holds (the manifest said 0 beside 40 records)
        ("interrupted", 0),
        ("error", 0),  # already recorded: left as it is
    ]


def test_batch_writes_one_folder_per_input_and_a_manifest(tmp_path, clips, stand_in_workers, capsys):
    out = tmp_path / "out"
    code = main(["batch", *map(str, clips), "--out", str(out), "--workers", "2", "--masks"])
    assert code == 1  # the broken input failed, the others did not
    manifest = read_manifest(out)
    by_folder = {e["folder"]: e for e in manifest["inputs"]}
    assert set(by_folder) == {"a", "b", "other", "broken"}  # a/clip.avi, b/clip.avi: named by folder
    for name in ("a", "b", "other"):
        assert by_folder[name]["status"] == "done" and by_folder[name]["frames"] == 10
        summary = json.loads((out / name / "summary.json").read_text())
        assert summary["status"] == "done" and summary["frames"] == 10
        assert len((out / name / "detections.jsonl").read_text().splitlines()) == 10
        assert len(list((out / name / "masks").glob("*.png"))) == 10
    assert by_folder["broken"]["status"] == "error" and "cannot open video" in by_folder["broken"]["error"]
    assert manifest["counts"] == {"done": 3, "error": 1}
    assert manifest["workers"] == 2 and manifest["engine"] == "local"
    assert [p.name for p in out.glob(".*")] == [".batch.lock"]  # no temporary folders left (the lock stays)
    err = capsys.readouterr().err
    assert "3 done, 0 already done, 1 failed" in err


def test_a_second_run_skips_done_inputs_and_redoes_unfinished_ones(tmp_path, clips, stand_in_workers):
    out = tmp_path / "out"
    good = [str(p) for p in clips[:3]]
    run_batch(good, out, workers=2)
    kept = (out / "a" / "detections.jsonl").stat().st_mtime_ns
    # "other" was interrupted last time: its summary says so, so it is redone.
    summary_path = out / "other" / "summary.json"
    summary_path.write_text(summary_path.read_text().replace('"status": "done"', '"status": "interrupted"'))
    result = run_batch(good, out, workers=2)
    status = {i.folder: (i.status, i.skipped) for i in result.items}
    assert status == {"a": ("done", True), "b": ("done", True), "other": ("done", False)}
    assert (out / "a" / "detections.jsonl").stat().st_mtime_ns == kept
    assert json.loads(summary_path.read_text())["status"] == "done"
    assert read_manifest(out)["throughput"]["videos_per_min"] > 0


def test_another_input_of_the_same_name_gets_its_own_folder(tmp_path, clips, stand_in_workers, monkeypatch):
    # day1/cam1.avi, then in a later batch day2/cam1.avi: the second was "already done", with the
    # first one's results
    out = tmp_path / "out"
    first, second = tmp_path / "day1" / "cam1.avi", tmp_path / "day2" / "cam1.avi"
    for path, clip in ((first, clips[0]), (second, clips[2])):
        path.parent.mkdir()
        path.write_bytes(clip.read_bytes())
    run_batch([str(first)], out)
    result = run_batch([str(second)], out)
    assert [(i.folder, i.status, i.skipped) for i in result.items] == [("cam1-2", "done", False)]
    recorded = {
        f: json.loads((out / f / "summary.json").read_text())["input_path"] for f in ("cam1", "cam1-2")
    }
    assert recorded == {"cam1": str(first), "cam1-2": str(second)}
    # run from another folder with relative paths, in the other order: each input finds its own
    monkeypatch.chdir(tmp_path)
    result = run_batch(["day2/cam1.avi", "day1/cam1.avi"], out)
    assert [(i.folder, i.skipped) for i in result.items] == [("cam1-2", True), ("cam1", True)]


def test_a_rerun_asking_for_more_files_redoes_the_inputs_without_them(tmp_path, clips, stand_in_workers):
    from motionscope.pipeline import OutputOptions

    out = tmp_path / "out"
    (item,) = run_batch([str(clips[0])], out).items
    assert item.status == "done" and not (out / item.folder / "masks").exists()
    # done, but without masks: skipped as done, it left the masks out without a word
    masks = BatchOptions(outputs=OutputOptions(masks=True, progress="quiet"))
    result = run_batch([str(clips[0])], out, masks)
    assert [(i.folder, i.status, i.skipped) for i in result.items] == [(item.folder, "done", False)]
    assert len(list((out / item.folder / "masks").glob("*.png"))) == 10


@pytest.mark.parametrize(
    "damage",
    ["records cut to part of a line", "settings garbled", "frames null", "records missing"],
)
def test_a_rerun_redoes_a_done_input_whose_results_are_damaged(tmp_path, clips, stand_in_workers, damage):
    # Each was counted as done and skipped: "0 done, 1 already done".
    out = tmp_path / "out"
    (item,) = run_batch([str(clips[0])], out).items
    folder = out / item.folder
    records, summary_path = folder / "detections.jsonl", folder / "summary.json"
    whole = records.read_bytes()
    summary = json.loads(summary_path.read_text())
    if damage == "records cut to part of a line":
        records.write_bytes(whole[:500])
    elif damage == "records missing":
        records.unlink()
    elif damage == "settings garbled":  # it skipped the settings check too
        summary_path.write_text(json.dumps({**summary, "settings": "x"}))
    else:
        summary_path.write_text(json.dumps({**summary, "frames": None}))
    (again,) = run_batch([str(clips[0])], out).items
    assert again.status == "done" and not again.skipped
    assert records.read_bytes().count(b"\n") == json.loads(summary_path.read_text())["frames"] == 10
    # and whole results are still skipped
    assert run_batch([str(clips[0])], out).items[0].skipped


def test_a_second_batch_into_the_same_folder_is_refused_while_the_first_runs(tmp_path, clips):
    import fcntl

    from motionscope.errors import OutputError

    out = tmp_path / "out"
    out.mkdir()
    with open(out / ".batch.lock", "a+") as held:  # as the first batch holds it
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        with pytest.raises(OutputError, match="another batch is writing into"):
            run_batch([str(clips[0])], out)
    assert not (out / "manifest.json").exists()


def test_a_stopped_redo_does_not_replace_the_longer_results_kept_before(tmp_path):
    from motionscope.batch import keep_partial

    final, partial = tmp_path / "bear", tmp_path / ".bear.partial-1-abc"
    for folder, frames in ((final, 68), (partial, 9)):
        folder.mkdir()
        (folder / "detections.jsonl").write_text("{}\n" * frames)
    (final / "summary.json").write_text(json.dumps({"status": "interrupted", "frames": 68}))
    keep_partial(partial, final)
    assert not partial.exists() and json.loads((final / "summary.json").read_text())["frames"] == 68
    partial.mkdir()
    (partial / "detections.jsonl").write_text("{}\n" * 70)  # one that came further replaces it
    keep_partial(partial, final)
    assert json.loads((final / "summary.json").read_text())["frames"] == 70


def test_a_stopped_inputs_summary_says_its_input_and_settings(tmp_path):
    # (it held version, status, error and frames only: report showed no input and no profile)
    from motionscope.batch import keep_partial

    settings = {"profile": "default", "overrides": {}}
    (tmp_path / "bear.mp4").write_bytes(b"")
    manifest = {"settings": settings, "inputs": [{"input": str(tmp_path / "bear.mp4"), "folder": "bear"}]}
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    partial = tmp_path / ".bear.partial-1-abc"
    partial.mkdir()
    (partial / "detections.jsonl").write_text("{}\n" * 5)
    (partial / ".motionscope.lock").write_text("")  # a worker ended by the batch left its run's lock
    keep_partial(partial, tmp_path / "bear")
    assert not (tmp_path / "bear" / ".motionscope.lock").exists()
    summary = json.loads((tmp_path / "bear" / "summary.json").read_text())
    assert summary["input"] == str(tmp_path / "bear.mp4") and summary["settings"] == settings
    assert summary["input_path"] == str(tmp_path / "bear.mp4")  # a later batch finds its folder by it
    assert (summary["status"], summary["frames"]) == ("interrupted", 5)


def test_a_worker_ends_when_its_batch_is_gone():
    import subprocess
    import sys

    code = "from motionscope.batch import _exit_with_parent; _exit_with_parent(-5, 0.01); print('still here')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1 and "still here" not in done.stdout and done.stderr == ""


@pytest.mark.skipif(not hasattr(os, "fork"), reason="POSIX locks")
def test_an_input_whose_folder_a_run_is_writing_is_not_redone(tmp_path, clips, stand_in_workers, capsys):
    # The batch redid it and renamed the folder away under the running detect: its frames were lost.
    import fcntl

    out = tmp_path / "out"
    good = [str(p) for p in clips[:2]]
    run_batch(good, out, workers=1)
    # a detect into out/a: it removed the batch's summary and writes its own records
    (out / "a" / "summary.json").unlink()
    (out / "a" / "detections.jsonl").write_text('{"frame_index": 0}\n')
    with open(out / "a" / ".motionscope.lock", "a+") as held:
        fcntl.flock(held, fcntl.LOCK_EX | fcntl.LOCK_NB)
        result = run_batch(good, out, workers=1)
    statuses = {i.folder: (i.status, i.error) for i in result.items}
    assert statuses["a"][0] == "error" and "another run is writing into" in statuses["a"][1]
    assert statuses["b"][0] == "done"  # (done before: skipped)
    assert (out / "a" / "detections.jsonl").read_text() == '{"frame_index": 0}\n'  # left to the detect
    assert "another run is writing into" in capsys.readouterr().err


def test_a_rerun_with_other_settings_is_refused_not_mixed_in(tmp_path, clips, stand_in_workers, capsys):
    out = tmp_path / "out"
    good = [str(p) for p in clips[:2]]
    run_batch(good, out, workers=1)
    kept = (out / "a" / "detections.jsonl").stat().st_mtime_ns
    other = BatchOptions(settings=PipelineSettings(max_side=64))
    with pytest.raises(
        OptionError, match=r"a holds results made with other settings \(max_side: null there, 64"
    ):
        run_batch(good, out, options=other, workers=1)
    with pytest.raises(OptionError, match="step: 1 there, 2 now"):
        run_batch(good, out, options=BatchOptions(step=2), workers=1)
    assert (out / "a" / "detections.jsonl").stat().st_mtime_ns == kept  # nothing redone or lost
    # The same settings with another thread count are the same results: skipped.
    same = BatchOptions(settings=PipelineSettings(threads=3))
    assert all(i.skipped for i in run_batch(good, out, options=same, workers=1).items)
    assert main(["batch", *good, "--out", str(out), "--step", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "holds results made with other settings" in err[0]


def test_set_values_are_compared_as_the_values_they_give(tmp_path):
    from motionscope.batch import check_same_settings

    done = {"settings": {"overrides": {"cue_z": "6", "second_plane": "true"}, "step": 1}}
    # --set cue_z=6.0 is --set cue_z=6: it was refused as other settings
    check_same_settings(tmp_path, done, {"overrides": {"cue_z": "6.0", "second_plane": "True"}, "step": 1})
    with pytest.raises(OptionError, match='overrides: .*"6".* there'):
        check_same_settings(tmp_path, done, {"overrides": {"cue_z": "7", "second_plane": "true"}, "step": 1})
    with pytest.raises(OptionError, match="overrides"):
        check_same_settings(tmp_path, done, {"overrides": {"cue_z": "6"}, "step": 1})


def test_ctrl_c_stops_the_workers_and_a_rerun_finishes(tmp_path, clips, stand_in_workers):
    out = tmp_path / "out"
    good = [str(p) for p in clips[:3]]

    def interrupt(item):  # Ctrl-C arrives in the main process as the first input finishes
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_batch(good, out, workers=2, on_done=interrupt)
    manifest = read_manifest(out)
    # The first input is done; the others are interrupted, or done where their worker finished before
    # it was stopped: the manifest says what each folder holds.
    assert manifest["counts"].get("done", 0) >= 1 and sum(manifest["counts"].values()) == 3
    assert set(manifest["counts"]) <= {"done", "interrupted"}
    for entry in manifest["inputs"]:  # (a queued input the interrupt cancelled has no folder)
        summary = out / entry["folder"] / "summary.json"
        finished = summary.is_file() and json.loads(summary.read_text())["status"] == "done"
        assert (entry["status"] == "done") == finished, entry
    assert not list(out.glob(".*.partial-*"))
    result = run_batch(good, out, workers=2)
    assert [i.status for i in result.items] == ["done"] * 3
    assert sum(i.skipped for i in result.items) >= 1
    # Interrupted again with one more input: the frames it says it wrote are this run's, not those of
    # the inputs an earlier run finished (skipped now)
    fourth = tmp_path / "fourth.avi"
    write_video(str(fourth), make_sequence(10, size=(96, 64), motion="pan", seed=9).frames)
    with pytest.raises(KeyboardInterrupt) as stopped:
        run_batch([*good, str(fourth)], out, workers=1, on_done=interrupt)
    assert stopped.value.frames == 10  # the fourth input's; the three done before are not this run's


def crash_first_attempt(spec: str, out_dir: str, folder: str, options: BatchOptions) -> dict:
    """The real per-input function, except that the worker dies the first time it sees each input."""
    marker = Path(out_dir).parent / f"attempted-{folder}"
    if not marker.exists():
        marker.write_text("1")
        os._exit(1)
    return with_stand_in(spec, out_dir, folder, options)


def crash_midway_first_attempt(spec: str, out_dir: str, folder: str, options: BatchOptions) -> dict:
    """As :func:`crash_first_attempt`, but the worker dies with some frames in its partial folder."""
    marker = Path(out_dir).parent / f"attempted-{folder}"
    if not marker.exists():
        marker.write_text("1")
        partial = Path(out_dir) / f".{folder}.partial-{os.getpid()}-dead"
        partial.mkdir(parents=True)
        (partial / "detections.jsonl").write_text("{}\n" * 3)
        os._exit(1)
    return with_stand_in(spec, out_dir, folder, options)


def crash_always(spec: str, out_dir: str, folder: str, options: BatchOptions) -> dict:
    os._exit(1)


def test_a_dead_worker_is_retried_in_a_fresh_pool(tmp_path, clips, stand_in_workers):
    result = run_batch([str(clips[2])], tmp_path / "out", process=crash_first_attempt)
    (item,) = result.items
    assert (item.status, item.attempts, item.frames) == ("done", 2, 10)


def test_a_dead_workers_partial_folder_is_cleared_once_its_input_is_done(tmp_path, clips, stand_in_workers):
    out = tmp_path / "out"
    (item,) = run_batch([str(clips[2])], out, process=crash_midway_first_attempt).items
    assert (item.status, item.attempts) == ("done", 2)
    assert [p.name for p in out.glob(".*")] == [".batch.lock"]  # it stayed until the next run


def test_a_worker_that_keeps_dying_is_an_error_after_max_retries(tmp_path, clips, stand_in_workers):
    result = run_batch([str(clips[2])], tmp_path / "out", max_retries=1, process=crash_always)
    (item,) = result.items
    assert item.status == "error" and item.attempts == 2 and "worker process died" in item.error
    assert read_manifest(tmp_path / "out")["counts"] == {"error": 1}


def test_fork_is_not_used_for_workers():
    # A forked child hangs in OpenCV once the parent has used OpenCV's thread pool.
    from motionscope.batch import _default_context

    assert _default_context().get_start_method() == "spawn"


def test_bad_batch_options(tmp_path, clips):
    with pytest.raises(OptionError, match="--workers"):
        run_batch([str(clips[0])], tmp_path, workers=0)
    with pytest.raises(OptionError, match="engine"):
        run_batch([str(clips[0])], tmp_path, engine="spark")
    with pytest.raises(OptionError, match="live streams"):
        run_batch(["rtsp://127.0.0.1/x"], tmp_path)
    with pytest.raises(OptionError, match="--address"):
        run_batch([str(clips[0])], tmp_path, address="auto")
    # a bad frame range once, before any worker (it was one error per input, exit 1)
    with pytest.raises(OptionError, match="--step must be >= 1"):
        run_batch([str(clips[0])], tmp_path / "range", BatchOptions(step=0))
    with pytest.raises(OptionError, match="must be greater than --start"):
        run_batch([str(clips[0])], tmp_path / "range", BatchOptions(start=10, end=5))
    assert not (tmp_path / "range").exists()
    if importlib.util.find_spec("ray") is None:  # refused before a manifest of pending inputs is written
        with pytest.raises(OptionError, match="needs Ray"):
            run_batch([str(clips[0])], tmp_path / "ray", engine="ray")
        assert not (tmp_path / "ray").exists()
    assert main(["batch", str(clips[0]), "--out", str(tmp_path), "--profile", "nope"]) == 2


def _real_profile() -> str:
    from motionscope.profiles import PROFILES

    return next(p for p in ("default", "thesis") if importlib.util.find_spec(PROFILES[p]) is not None)


@pytest.mark.skipif(
    importlib.util.find_spec("ray") is None, reason="ray not installed (pip install 'motionscope[ray]')"
)
def test_ray_engine_runs_the_same_function_and_retries_a_dead_worker(tmp_path, clips):
    ray = pytest.importorskip("ray")
    marker = tmp_path / "ray-attempts"

    def crash_once(spec, out_dir, folder, options):
        # Pickled by value into the Ray worker; the first attempt at b/clip.avi kills its worker process.
        if folder == "b" and not marker.exists():
            marker.write_text("died once")
            os._exit(1)
        return process_input(spec, out_dir, folder, options)

    options = BatchOptions(settings=PipelineSettings(profile=_real_profile(), recognise=False))
    try:
        result = run_batch(
            [str(p) for p in clips[:2]], tmp_path / "out", options, workers=2, engine="ray",
            max_retries=2, process=crash_once,
        )  # fmt: skip
    finally:
        if ray.is_initialized():
            ray.shutdown()
    assert marker.exists()
    assert [(i.folder, i.status, i.frames) for i in result.items] == [
        ("a", "done", 10),
        ("b", "done", 10),
    ]
    for name in ("a", "b"):
        assert json.loads((tmp_path / "out" / name / "summary.json").read_text())["status"] == "done"
    assert read_manifest(tmp_path / "out")["engine"] == "ray"


def test_quiet_still_says_when_an_input_failed(tmp_path, clips, stand_in_workers, capsys):
    out = tmp_path / "out"
    assert main(["batch", str(clips[0]), str(clips[3]), "--out", str(out), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "1 done, 0 already done, 1 failed" in err and "[1]" not in err  # no line per input
    assert main(["batch", str(clips[0]), "--out", str(out), "--quiet"]) == 0
    assert capsys.readouterr().err == ""


def test_a_script_that_batches_at_its_top_level_is_told_to_guard_the_call(tmp_path):
    # Spawned workers import the script that started the batch: an unguarded run_batch started a
    # batch again in each, which failed on the batch's lock ("another batch is writing into runs").
    import subprocess
    import sys

    write_video(str(tmp_path / "a.avi"), make_sequence(4, size=(64, 48), motion="pan", seed=0).frames)
    (tmp_path / "unguarded.py").write_text(
        "from motionscope.batch import run_batch\n"
        "result = run_batch(['a.avi'], 'runs', workers=1, max_retries=0)\n"
        "print('statuses', [i.status for i in result.items])\n"
    )
    done = subprocess.run(
        [sys.executable, "unguarded.py"], cwd=tmp_path, capture_output=True, text=True, timeout=300
    )
    assert "call it under `if __name__ == '__main__':`" in done.stderr
    assert "another batch is writing" not in done.stderr
    assert "statuses ['error']" in done.stdout


def test_a_workers_warnings_name_its_input(tmp_path, difference_profile, capsys):
    # The workers' warnings come interleaved on one stderr: each said "skipped .../03.png" without
    # saying of which input (the path named the worker's hidden partial folder).
    import cv2

    folder = tmp_path / "frames"
    folder.mkdir()
    for i, frame in enumerate(make_sequence(6, size=(96, 64), motion="pan", seed=1).frames):
        cv2.imwrite(str(folder / f"{i:02d}.png"), frame)
    (folder / "03.png").write_bytes(b"broken")
    outcome = with_stand_in(str(folder), str(tmp_path / "out"), "cam7", BatchOptions())
    assert outcome["status"] == "done" and outcome["frames"] == 5
    assert "motionscope: warning: cam7: skipped" in capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "cam7" / "summary.json").read_text())
    assert summary["warnings"] == [f"skipped {folder / '03.png'} (corrupt or not an image)"]
    from motionscope.errors import warn

    warn("after it")  # and only while the input runs
    assert capsys.readouterr().err == "motionscope: warning: after it\n"
