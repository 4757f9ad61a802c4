"""Interop: supervision / pandas conversions and the MOT, COCO and CSV exports, read back by standard readers."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from motionscope.cli.main import main
from motionscope.convert import CLASS_NAMES, from_dataframe, from_supervision, to_dataframe, to_supervision
from motionscope.errors import InputError, OptionError
from motionscope.outputs.export import CSV_COLUMNS, export_results, export_text, mot_rows
from motionscope.results import CameraMotion, Detection, FrameResult, read_jsonl


def sample_results() -> list[FrameResult]:
    """Three frames: none, tracked + untracked + unusual label, and a repeated track id."""
    cam = CameraMotion(
        shift=3.5,
        angle=180.0,
        direction="left",
        transform=[[1.0, 0.0, -3.5], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        model="translation",
        inliers=120,
        reliable=True,
        diagnostics={"keypoints": 300, "note": "ok"},
    )
    return [
        FrameResult(0, "00000", 320, 240, camera=CameraMotion(), timings_ms={"total": 1.5}),
        FrameResult(
            1,
            "00001",
            320,
            240,
            camera=cam,
            detections=[
                Detection(
                    (10.25, 20.5, 60.0, 140.75),
                    0.875,
                    "person",
                    {"person": 0.7, "vehicle": 0.3},
                    (1.5, -0.25),
                    42,
                    7,
                    "tall, narrow",
                ),
                Detection((100.0, 50.0, 180.0, 90.0), 0.5, "vehicle", {}, (4.0, 0.0), 12, None, ""),
                Detection(
                    (200.0, 10.0, 230.0, 30.0), 0.25, "kite", {"kite": 1.0}, (0.0, 0.0), 3, None, "odd"
                ),
            ],
            scene={"setting": "outdoor", "parts": {"sky": 0.4, "road": 0.2}},
            timings_ms={"detect": 4.25, "total": 5.0},
        ),
        FrameResult(
            2,
            "00002",
            320,
            240,
            camera=cam,
            detections=[
                Detection((12.0, 20.0, 62.0, 140.0), 0.9, "person", {}, (2.0, 0.0), 40, 7, ""),
                Detection((14.0, 22.0, 40.0, 60.0), 0.4, "unknown", {}, (0.0, 0.0), 5, 7, ""),
            ],
        ),
    ]


@pytest.fixture
def results_dir(tmp_path) -> Path:
    folder = tmp_path / "run"
    folder.mkdir()
    with open(folder / "detections.jsonl", "w", encoding="utf-8") as fh:
        for r in sample_results():
            fh.write(r.to_json() + "\n")
    return folder


# -------------------------------------------------------------------------------------- supervision


def test_supervision_round_trip_is_lossless():
    sv = pytest.importorskip("supervision", reason="supervision not installed (pip install supervision)")
    frame = sample_results()[1]
    dets = to_supervision(frame)
    assert isinstance(dets, sv.Detections) and len(dets) == 3
    np.testing.assert_array_equal(dets.xyxy, [d.box for d in frame.detections])
    assert dets.class_id.tolist() == [CLASS_NAMES.index("person"), CLASS_NAMES.index("vehicle"), -1]
    assert dets.tracker_id.tolist() == [7, -1, -1]
    assert list(dets.data["label"]) == ["person", "vehicle", "kite"]
    assert dets.data["motion"].shape == (3, 2) and dets.data["points"].tolist() == [42, 12, 3]
    assert dets.metadata["frame_index"] == 1
    assert from_supervision(dets) == frame.detections
    # supervision operations keep our data aligned: filtering by confidence keeps the rows' fields
    kept = dets[dets.confidence > 0.3]
    assert from_supervision(kept) == frame.detections[:2]


def test_supervision_without_tracks_and_empty():
    pytest.importorskip("supervision", reason="supervision not installed (pip install supervision)")
    untracked = [Detection((0.0, 0.0, 5.0, 5.0), 0.5, "animal")]
    dets = to_supervision(untracked)
    assert dets.tracker_id is None
    assert from_supervision(dets) == untracked
    empty = to_supervision(sample_results()[0])
    assert len(empty) == 0 and from_supervision(empty) == []


def test_from_foreign_supervision_detections_uses_class_names():
    sv = pytest.importorskip("supervision", reason="supervision not installed (pip install supervision)")
    dets = sv.Detections(
        xyxy=np.array([[1, 2, 3, 4], [5, 6, 7, 8]], dtype=np.float32), class_id=np.array([1, 9])
    )
    back = from_supervision(dets)
    assert [d.label for d in back] == ["vehicle", "unknown"]  # 9 is outside CLASS_NAMES
    assert [d.score for d in back] == [1.0, 1.0] and back[0].track_id is None
    named = sv.Detections(
        xyxy=np.zeros((1, 4)), class_id=np.array([0]), data={"class_name": np.array(["car"])}
    )
    assert from_supervision(named)[0].label == "car"


# ------------------------------------------------------------------------------------------- pandas


def test_dataframe_round_trip_is_lossless():
    pd = pytest.importorskip("pandas", reason="pandas not installed (pip install pandas)")
    results = sample_results()
    df = to_dataframe(results)
    assert isinstance(df, pd.DataFrame)
    assert len(df) == 1 + 3 + 2  # the empty frame keeps one row
    assert df["det_index"].isna().tolist() == [True] + [False] * 5
    assert df["track_id"].dtype == "Int64" and df["track_id"].isna().sum() == 3
    assert df.loc[1, "label"] == "person" and df.loc[1, "x1"] == 10.25 and df.loc[1, "camera_shift"] == 3.5
    assert from_dataframe(df) == results
    # and through the JSON file format as well
    assert from_dataframe(to_dataframe([FrameResult.from_json(r.to_json()) for r in results])) == results


def test_dataframe_rejects_a_foreign_table():
    pd = pytest.importorskip("pandas", reason="pandas not installed (pip install pandas)")
    with pytest.raises(InputError, match="missing columns"):
        from_dataframe(pd.DataFrame({"a": [1]}))


def test_conversions_take_one_result_and_say_what_they_want(results_dir, tmp_path):
    import io

    pd = pytest.importorskip("pandas", reason="pandas not installed (pip install pandas)")
    results = sample_results()
    # one frame's result is a list of one (it was a TypeError: not iterable)
    assert len(to_dataframe(results[1])) == len(to_dataframe([results[1]]))
    assert export_results(results[1], "mot", tmp_path / "one.txt").read_text() == export_text(
        [results[1]], "mot"
    )
    with pytest.raises(InputError, match="expected FrameResult objects, got int among them"):
        to_dataframe([1, 2])
    with pytest.raises(InputError, match="expected FrameResult objects, got str"):
        export_text("results.jsonl", "csv")
    with pytest.raises(InputError, match="to_supervision converts one frame"):
        to_supervision(results)
    # a table read back from CSV has lost its dict and matrix columns: said, not a float() error
    table = pd.read_csv(io.StringIO(to_dataframe(results).to_csv(index=False)))
    with pytest.raises(InputError, match="do not survive a CSV file"):
        from_dataframe(table)


def test_missing_optional_package_says_what_to_install(monkeypatch):
    # a None entry in sys.modules makes "import pandas" raise ImportError, as if it were not installed
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"pip install pandas .*motionscope\[interop\]"):
        to_dataframe(sample_results())
    monkeypatch.setitem(sys.modules, "supervision", None)
    with pytest.raises(ImportError, match=r"pip install supervision"):
        to_supervision(sample_results()[1])


# ---------------------------------------------------------------------------------------------- MOT


def test_mot_ids_frames_and_coordinates():
    rows = mot_rows(sample_results())
    assert [(f, i) for f, i, *_ in rows] == [(2, 7), (2, 8), (2, 9), (3, 7), (3, 10)]
    frame, ident, x, y, w, h, conf = rows[0]
    assert (x, y, w, h, conf) == (11.25, 21.5, 49.75, 120.25, 0.875)


# motmetrics 1.4 itself triggers a pandas deprecation warning inside loadtxt; not ours to fix.
@pytest.mark.filterwarnings("ignore:Operation with tuple is deprecated")
def test_mot_file_reads_back_with_motmetrics(results_dir):
    mm = pytest.importorskip("motmetrics", reason="motmetrics not installed (pip install motmetrics)")
    assert main(["export", str(results_dir), "--to", "mot"]) == 0
    path = results_dir / "mot.txt"
    assert path.read_text().splitlines()[0] == "2,7,11.25,21.5,49.75,120.25,0.875,-1,-1,-1"
    df = mm.io.loadtxt(str(path), fmt="mot15-2D")
    assert len(df) == 5 and not df.index.duplicated().any()
    person = df.loc[(2, 7)]
    # motmetrics converts the 1-based MOT corner back to 0-based pixels: our box exactly
    assert (person["X"], person["Y"], person["Width"], person["Height"]) == (10.25, 20.5, 49.75, 120.25)
    assert person["Confidence"] == pytest.approx(0.875)
    assert sorted(df.loc[3].index) == [7, 10]


# --------------------------------------------------------------------------------------------- COCO


def test_coco_file_loads_with_pycocotools(results_dir, tmp_path, capsys):
    pytest.importorskip("pycocotools", reason="pycocotools not installed (pip install pycocotools)")
    from pycocotools.coco import COCO
    from pycocotools.cocoeval import COCOeval

    out = tmp_path / "dets.json"
    assert main(["export", str(results_dir), "--to", "coco", "--out", str(out)]) == 0
    gt = COCO(str(out))
    assert sorted(gt.getImgIds()) == [1, 2, 3]
    # No summary.json names an image input here, so the file name is the frame's name as a JPEG.
    assert gt.loadImgs(2)[0]["file_name"] == "00001.jpg" and gt.loadImgs(2)[0]["width"] == 320
    names = [c["name"] for c in gt.loadCats(gt.getCatIds())]
    assert names == [*CLASS_NAMES, "kite"]
    person = gt.loadAnns(gt.getAnnIds(imgIds=2, catIds=gt.getCatIds(catNms=["person"])))[0]
    assert person["bbox"] == [10.25, 20.5, 49.75, 120.25] and person["track_id"] == 7
    assert person["score"] == 0.875
    assert len(gt.getAnnIds(imgIds=1)) == 0  # the frame without detections is an image with no boxes
    # the annotations are also a valid results list; scored against themselves they are perfect
    dt = gt.loadRes(json.loads(out.read_text())["annotations"])
    evaluator = COCOeval(gt, dt, "bbox")
    evaluator.evaluate()
    evaluator.accumulate()
    evaluator.summarize()
    assert evaluator.stats[0] == pytest.approx(1.0)  # AP@[.5:.95]
    capsys.readouterr()


# ---------------------------------------------------------------------------------------------- CSV


def test_csv_reads_back_with_csv_and_pandas(results_dir):
    assert main(["export", str(results_dir / "detections.jsonl"), "--to", "csv"]) == 0
    path = results_dir / "detections.csv"
    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0]) == list(CSV_COLUMNS)
    assert len(rows) == 5
    assert rows[0]["why"] == "tall, narrow" and rows[0]["track_id"] == "7" and rows[1]["track_id"] == ""
    assert json.loads(rows[0]["label_scores"]) == {"person": 0.7, "vehicle": 0.3}
    assert float(rows[0]["w"]) == 49.75 and rows[0]["camera_direction"] == "left"
    pd = pytest.importorskip("pandas", reason="pandas not installed (pip install pandas)")
    df = pd.read_csv(path)
    assert df["frame_index"].tolist() == [1, 1, 1, 2, 2]
    assert df["x2"].tolist() == [d.box[2] for r in sample_results() for d in r.detections]


# ------------------------------------------------------------------------------------ CLI and errors


def test_export_to_stdout(results_dir, capsys):
    assert main(["export", str(results_dir), "--to", "mot", "--out", "-"]) == 0
    assert len(capsys.readouterr().out.splitlines()) == 5


def test_export_errors_are_one_line(tmp_path, results_dir, capsys):
    assert main(["export", str(tmp_path / "nothing"), "--to", "csv"]) == 2
    assert "results not found" in capsys.readouterr().err
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["export", str(empty), "--to", "csv"]) == 2
    assert "no detections.jsonl" in capsys.readouterr().err
    (results_dir / "detections.jsonl").write_text("{not json\n")
    assert main(["export", str(results_dir), "--to", "coco"]) == 2
    assert "detections.jsonl:1" in capsys.readouterr().err
    assert main(["export", str(tmp_path), "--to", "xml"]) == 2
    assert "invalid choice" in capsys.readouterr().err


def test_export_output_errors(tmp_path):
    from motionscope.errors import OutputError

    with pytest.raises(OutputError, match="is a folder"):
        export_results(sample_results(), "csv", tmp_path)
    with pytest.raises(OutputError, match="cannot write"):
        export_results(sample_results(), "csv", tmp_path / "no" / "such" / "dir.csv")
    with pytest.raises(OptionError, match="unknown export format"):
        export_text(sample_results(), "yaml")


def test_out_never_overwrites_the_results_and_writes_through_links_and_pipes(results_dir, tmp_path, capsys):
    import os
    import threading

    jsonl = results_dir / "detections.jsonl"
    before = jsonl.read_bytes()
    assert main(["export", str(results_dir), "--to", "csv", "--out", str(jsonl)]) == 3
    assert "is the file this command reads" in capsys.readouterr().err and jsonl.read_bytes() == before
    assert main(["report", str(results_dir), "--out", str(jsonl)]) == 3  # the report too
    assert jsonl.read_bytes() == before
    # A link is written through: the file it points to gets the export, the link stays a link.
    target, link = tmp_path / "target.csv", tmp_path / "link.csv"
    target.write_text("old")
    link.symlink_to(target)
    assert main(["export", str(results_dir), "--to", "csv", "--out", str(link)]) == 0
    assert link.is_symlink() and target.read_text().startswith("frame_index")
    # A named pipe (as /dev/stdout or a device) is written into, not renamed over.
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    got = []
    reader = threading.Thread(target=lambda: got.append(fifo.read_text()), daemon=True)
    reader.start()
    assert main(["export", str(results_dir), "--to", "mot", "--out", str(fifo)]) == 0
    reader.join(timeout=10)
    assert got and len(got[0].splitlines()) == 5 and fifo.is_fifo()


@pytest.mark.skipif(not Path("/dev/stdout").exists(), reason="needs /dev/stdout")
def test_out_dev_stdout_writes_to_the_pipe_or_appends_to_the_file_it_is(results_dir, tmp_path, capsys):
    import os
    import subprocess

    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1] / "src")}
    (results_dir / "summary.json").write_text(json.dumps({"status": "done"}))  # a finished run's
    argv = [sys.executable, "-m", "motionscope.cli.main", "export", str(results_dir), "--to", "mot",
            "--out", "/dev/stdout"]  # fmt: skip
    piped = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=60)
    assert piped.returncode == 0 and len(piped.stdout.splitlines()) == 5, piped.stderr
    log = tmp_path / "log.txt"
    log.write_text("previous line\n")
    with open(log, "a") as appended:  # motionscope export ... --out /dev/stdout >> log.txt
        done = subprocess.run(argv, stdout=appended, stderr=subprocess.PIPE, env=env, timeout=60)
    assert done.returncode == 0
    assert log.read_text().splitlines()[0] == "previous line" and len(log.read_text().splitlines()) == 6
    # A reader that went away (| head) ends it quietly, as for --out -
    for out in ("/dev/stdout", "-"):
        gone = subprocess.Popen([*argv[:-1], out], stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
        gone.stdout.close()
        assert gone.wait(timeout=60) == 1 and gone.stderr.read() == b""
        gone.stderr.close()
    # The run's summary is an input of the export too; a loop of links is one line.
    (results_dir / "summary.json").write_text("{}")
    assert main(["export", str(results_dir), "--to", "coco", "--out", str(results_dir / "summary.json")]) == 3
    assert (results_dir / "summary.json").read_text() == "{}"
    loop = tmp_path / "loop"
    loop.symlink_to(loop)
    assert main(["export", str(results_dir), "--to", "csv", "--out", str(loop)]) == 3
    assert "cannot write" in capsys.readouterr().err


def test_export_of_a_run_that_did_not_finish_says_so(results_dir, capsys):
    (results_dir / "summary.json").write_text(json.dumps({"status": "interrupted"}))
    assert main(["export", str(results_dir), "--to", "mot"]) == 0
    assert "ended interrupted: its results stop where it did" in capsys.readouterr().err
    (results_dir / "summary.json").unlink()  # killed before it could write one
    assert main(["export", str(results_dir), "--to", "mot"]) == 0
    assert "no summary.json: its run may not have finished" in capsys.readouterr().err
    (results_dir / "summary.json").write_text("{garbled")  # there, but not one: not "has no summary.json"
    assert main(["export", str(results_dir), "--to", "mot"]) == 0
    assert "summary.json cannot be read as a run's summary" in capsys.readouterr().err
    (results_dir / "summary.json").unlink()
    # a results file given on its own (a copy) has nothing beside it to say either way
    assert main(["export", str(results_dir / "detections.jsonl"), "--to", "csv"]) == 0
    assert "warning" not in capsys.readouterr().err
    (results_dir / "summary.json").write_text(json.dumps({"status": "done"}))
    assert main(["export", str(results_dir), "--to", "mot"]) == 0
    assert "warning" not in capsys.readouterr().err


def test_export_refuses_a_frame_twice_and_says_when_there_is_nothing(results_dir, capsys):
    jsonl = results_dir / "detections.jsonl"
    jsonl.write_bytes(jsonl.read_bytes() * 2)  # two runs appended into one file
    assert main(["export", str(results_dir), "--to", "coco"]) == 2
    assert "frame_index 0 appears twice" in capsys.readouterr().err
    jsonl.write_text("")
    assert main(["export", str(results_dir), "--to", "csv"]) == 0
    assert "holds no frames" in capsys.readouterr().err


def test_export_to_a_full_standard_output_is_one_line(results_dir, monkeypatch, capsys):
    import errno
    import os

    class FullStdout:
        def write(self, text):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

        def flush(self):
            pass

    monkeypatch.setattr(sys, "stdout", FullStdout())
    assert main(["export", str(results_dir), "--to", "mot", "--out", "-"]) == 3
    assert "cannot write to standard output: No space left on device" in capsys.readouterr().err


def test_exports_of_real_detect_output(difference_profile, image_folder, tmp_path):
    from motionscope.pipeline import OutputOptions, PipelineSettings, detect_to_folder

    out = tmp_path / "det"
    detect_to_folder(str(image_folder), out, PipelineSettings(), OutputOptions(progress="quiet"))
    results = read_jsonl(out / "detections.jsonl")
    n = sum(len(r.detections) for r in results)
    assert n > 0
    for fmt in ("mot", "coco", "csv"):
        assert main(["export", str(out), "--to", fmt]) == 0
    assert len((out / "mot.txt").read_text().splitlines()) == n
    assert len(json.loads((out / "coco.json").read_text())["annotations"]) == n
    # no track ids from this detector: every MOT row has its own id
    ids = [line.split(",")[1] for line in (out / "mot.txt").read_text().splitlines()]
    assert len(set(ids)) == n


def test_coco_file_names_do_not_depend_on_the_folder_export_runs_in(
    difference_profile, image_folder, tmp_path, monkeypatch
):
    from motionscope.pipeline import OutputOptions, PipelineSettings, detect_to_folder

    monkeypatch.chdir(image_folder.parent)
    out = tmp_path / "rel"
    detect_to_folder(image_folder.name, out, PipelineSettings(), OutputOptions(progress="quiet"))  # relative
    monkeypatch.chdir(tmp_path.parent)  # export from elsewhere
    assert main(["export", str(out), "--to", "coco"]) == 0
    names = [i["file_name"] for i in json.loads((out / "coco.json").read_text())["images"]]
    assert names == [f"img_{i}.png" for i in range(6)]


def test_coco_file_names_have_the_extension(difference_profile, image_folder, tmp_path, capsys):
    from motionscope.pipeline import OutputOptions, PipelineSettings, detect_to_folder
    from motionscope.synthetic import make_sequence, write_video

    # An image folder: the real file names, extension included.
    out = tmp_path / "images"
    detect_to_folder(str(image_folder), out, PipelineSettings(), OutputOptions(progress="quiet"))
    assert main(["export", str(out), "--to", "coco"]) == 0
    names = [i["file_name"] for i in json.loads((out / "coco.json").read_text())["images"]]
    assert names == [f"img_{i}.png" for i in range(6)]
    # A video: the zero-padded frame name as a JPEG (what ffmpeg -start_number 0 %05d.jpg writes).
    video = tmp_path / "clip.avi"
    write_video(str(video), make_sequence(4, size=(96, 64), seed=1).frames)
    out = tmp_path / "video"
    detect_to_folder(str(video), out, PipelineSettings(), OutputOptions(progress="quiet"))
    assert main(["export", str(out), "--to", "coco"]) == 0
    names = [i["file_name"] for i in json.loads((out / "coco.json").read_text())["images"]]
    assert names == ["00000.jpg", "00001.jpg", "00002.jpg", "00003.jpg"]
