"""``motionscope report``: one self-contained HTML page, checked as text and in a real headless browser."""

from __future__ import annotations

import base64
import json
import re
import shutil
import subprocess
from pathlib import Path

import cv2
import numpy as np
import pytest

from motionscope.cli.main import main
from motionscope.errors import InputError
from motionscope.outputs.report import (
    BASELINE,
    SECTION_IDS,
    choose_key_frames,
    have_matplotlib,
    load_report_data,
    render_html,
    summarise_scene,
    write_report,
)
from motionscope.pipeline import OutputOptions, PipelineSettings, detect_to_folder
from motionscope.results import Detection, FrameResult, read_jsonl

DATA_URI = re.compile(r'src="data:(image/(?:png|jpeg));base64,([A-Za-z0-9+/=]+)"')


@pytest.fixture
def results_dir(tmp_path, pan_video, difference_profile) -> tuple[Path, Path]:
    """A real detect run (stand-in detector, masks on), then labels and scene added as recognition would."""
    video, _ = pan_video
    out = tmp_path / "run"
    detect_to_folder(str(video), out, PipelineSettings(), OutputOptions(masks=True, progress="quiet"))
    results = read_jsonl(out / "detections.jsonl")
    lines = []
    for r in results:
        for n, d in enumerate(r.detections):
            d.label = "person" if n % 2 == 0 else "vehicle"
        r.scene = {"setting": "outdoor", "parts": {"sky": 0.25, "road": 0.5 if r.frame_index % 2 else 0.3}}
        lines.append(r.to_json())
    (out / "detections.jsonl").write_text("\n".join(lines) + "\n")
    return out, video


@pytest.fixture
def eval_json(tmp_path) -> Path:
    report = {
        "J": 0.41,
        "box_recall": 0.5,
        "box_precision": 0.6,
        "box_f1": 0.545,
        "class_accuracy": 0.9,
        "frames_scored": 40,
        "sequences": [
            {"name": "car-turn", "J": 0.5, "box_recall": 0.6, "box_precision": 0.7, "box_f1": 0.646,
             "class_accuracy": 1.0, "frames_scored": 20},
            {"name": "boat", "J": 0.32, "box_recall": 0.4, "box_precision": 0.5, "box_f1": 0.444,
             "class_accuracy": None, "frames_scored": 20},
        ],
    }  # fmt: skip
    path = tmp_path / "eval.json"
    path.write_text(json.dumps(report))
    return path


def _inline_images(page: str) -> list[np.ndarray | None]:
    return [cv2.imdecode(np.frombuffer(base64.b64decode(b64), np.uint8), cv2.IMREAD_COLOR)
            for _, b64 in DATA_URI.findall(page)]  # fmt: skip


def test_page_is_self_contained_with_every_section(results_dir, eval_json):
    out, video = results_dir
    data = load_report_data(out, source=str(video), eval_json=eval_json)
    page = write_report(data, out / "report.html").read_text()
    for section in SECTION_IDS:
        assert f'<section id="{section}">' in page
    # Nothing is fetched: no external src/href at all, every image inlined and decodable.
    assert not re.search(r'(src|href)="(?!data:)', page)
    images = _inline_images(page)
    assert images and all(img is not None for img in images)
    # 6 key frames, each the source frame drawn on at thumbnail size
    assert page.count("<figure>") == 6
    assert "re-read from" in page
    summary = json.loads((out / "summary.json").read_text())
    assert f"<td>{summary['frames']}</td>" in page


def test_key_frames_fall_back_to_masks_then_to_a_note(results_dir):
    out, _ = results_dir
    page = render_html(load_report_data(out), plots=False)
    assert page.count("<figure>") == 6 and "drawn on the masks" in page
    shutil.rmtree(out / "masks")
    page = render_html(load_report_data(out), plots=False)
    assert "<figure>" not in page and "--source INPUT" in page


def test_accuracy_section_has_per_sequence_rows_and_the_baseline(results_dir, eval_json):
    out, _ = results_dir
    page = render_html(load_report_data(out, eval_json=eval_json, baseline_eval_json=eval_json), plots=False)
    accuracy = page[page.index('<section id="accuracy">') :]
    assert "<td>car-turn</td>" in accuracy and "<td>boat</td>" in accuracy
    given = json.loads(eval_json.read_text())
    # The overall baseline row is the baseline run given, not the figures it is known by.
    overall = accuracy[accuracy.rindex('<tr class="baseline">') :]
    assert "all 2 sequences" in overall and f"{given['box_f1']:.3f}" in overall
    assert "0.646" in accuracy  # per-sequence F1
    assert accuracy.count('class="baseline"') == 3  # two per-sequence baseline rows + the overall one
    known = render_html(load_report_data(out, eval_json=eval_json), plots=False)
    known = known[known.rindex('<tr class="baseline">') :]
    assert f"{BASELINE['J']:.3f}" in known and f"{BASELINE['box_f1']:.3f}" in known
    assert BASELINE["box_f1"] == 0.332  # what eval prints for fastMCD's run (0.3325)
    # Without an eval file there is no accuracy section.
    assert '<section id="accuracy">' not in render_html(load_report_data(out), plots=False)


def test_accuracy_section_says_which_sequences_had_incomplete_results(results_dir, eval_json, tmp_path):
    out, _ = results_dir
    report = json.loads(eval_json.read_text())
    report["sequences"][0].update(frames_without_result=12, run_status="done")  # a run over part of it
    report["sequences"][1].update(frames_without_result=0, run_status="interrupted")
    partial = tmp_path / "partial.json"
    partial.write_text(json.dumps(report))
    accuracy = render_html(load_report_data(out, eval_json=partial), plots=False)
    accuracy = accuracy[accuracy.index('<section id="accuracy">') :]
    assert "20 (12 without a result)" in accuracy
    assert "Incomplete results" in accuracy and "car-turn, boat (run interrupted)" in accuracy
    complete = render_html(load_report_data(out, eval_json=eval_json), plots=False)
    assert "Incomplete results" not in complete and "without a result" not in complete


@pytest.mark.parametrize(
    "sequences, message",
    [
        ([5, "x"], "sequence 1 is not an object with a 'name'"),  # an internal error (AttributeError)
        ([{}], "sequence 1 is not an object with a 'name'"),  # KeyError: 'name'
        ([{"name": "boat", "J": float("nan")}], "sequence 'boat': J is NaN, not a number in 0..1"),
        ([{"name": "boat", "box_f1": "high"}], 'box_f1 is "high"'),
    ],
)
def test_a_malformed_eval_file_is_refused_in_one_line(results_dir, tmp_path, capsys, sequences, message):
    from motionscope.cli.main import main

    out, _ = results_dir
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"sequences": sequences}))
    for option in ("--eval", "--baseline-eval"):
        assert main(["report", str(out), option, str(bad), "--out", str(tmp_path / "r.html")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert (
            len(err) == 1 and "is not the output of 'motionscope eval --json'" in err[0] and message in err[0]
        )
    assert not (tmp_path / "r.html").exists()


def test_scene_section_reports_setting_and_mean_part_shares(results_dir):
    out, _ = results_dir
    settings, parts = summarise_scene(read_jsonl(out / "detections.jsonl"))
    assert settings == {"outdoor": 12}
    assert parts["sky"] == pytest.approx(0.25)
    assert parts["road"] == pytest.approx(0.4)  # half the frames 0.5, half 0.3
    assert list(parts) == ["road", "sky"]  # largest share first
    page = render_html(load_report_data(out), plots=False)
    scene = page[
        page.index('<section id="scene">') : page.index("</section>", page.index('<section id="scene">'))
    ]
    assert "<td>outdoor</td>" in scene and "<td>road</td>" in scene


def test_choose_key_frames_prefers_frames_with_detections():
    results = [FrameResult(frame_index=i, frame_name=f"{i:05d}", width=10, height=10) for i in range(20)]
    for i in (5, 6, 15):
        results[i].detections = [Detection(box=(0, 0, 2, 2))]
    picked = [r.frame_index for r in choose_key_frames(results, 3)]
    assert picked == sorted(set(picked)) and set(picked) <= {5, 6, 15}
    assert 0 not in [r.frame_index for r in choose_key_frames(results[:3], 6)]
    assert choose_key_frames(results, 0) == []


def test_without_matplotlib_the_tables_stay(results_dir):
    out, _ = results_dir
    page = render_html(load_report_data(out), plots=False)
    assert "matplotlib is not installed" in page
    assert "<td>detect</td>" in page  # the timing table


@pytest.mark.skipif(
    not have_matplotlib(), reason="matplotlib not installed (pip install 'motionscope[report]')"
)
def test_plots_are_inlined_pngs(results_dir, eval_json):
    out, _ = results_dir
    page = render_html(load_report_data(out, eval_json=eval_json, key_frames=0), plots=True)
    kinds = [kind for kind, _ in DATA_URI.findall(page)]
    assert kinds == ["image/png"] * 3  # timing, timeline, accuracy
    assert all(img is not None and img.shape[1] > 300 for img in _inline_images(page))


def test_bad_inputs_are_one_line_errors(tmp_path, results_dir, capsys):
    out, _ = results_dir
    assert main(["report", str(tmp_path / "nope")]) == 2
    assert "results folder not found" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text("{not json")
    assert main(["report", str(out), "--eval", str(tmp_path / "bad.json")]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    (tmp_path / "other.json").write_text('{"J": 1}')
    with pytest.raises(InputError, match="motionscope eval --json"):
        load_report_data(out, eval_json=tmp_path / "other.json")
    other = tmp_path / "other.avi"
    from motionscope.synthetic import write_video

    write_video(str(other), [np.zeros((50, 60, 3), np.uint8)] * 12)
    with pytest.raises(InputError, match="same input"):
        load_report_data(out, source=str(other))


def test_cli_writes_dir_report_html(results_dir, capsys):
    out, video = results_dir
    assert main(["report", str(out), "--source", str(video), "--frames", "2"]) == 0
    page = (out / "report.html").read_text()
    assert page.count("<figure>") == 2
    assert "report ->" in capsys.readouterr().err


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (Debian: apt-get install -y chromium)")
def test_report_renders_in_headless_chromium(results_dir, eval_json, tmp_path):
    out, video = results_dir
    assert main(["report", str(out), "--source", str(video), "--eval", str(eval_json)]) == 0
    cmd = [
        CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run",
        f"--user-data-dir={tmp_path / 'chromium-profile'}", "--enable-logging=stderr", "--v=0",
        "--dump-dom", (out / "report.html").resolve().as_uri(),
    ]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=90)
    assert proc.returncode == 0, proc.stderr[-2000:]
    dom = proc.stdout
    for section in SECTION_IDS:
        assert f'id="{section}"' in dom
    # The page's own load handler records how many inlined images decoded in the browser.
    n_images = int(re.search(r'data-images="(\d+)"', dom).group(1))
    assert n_images == 6 + (3 if have_matplotlib() else 0)
    assert 'data-images-broken="0"' in dom
    console = [line for line in proc.stderr.splitlines() if ":CONSOLE" in line]
    assert console == []


def test_key_frames_from_another_input_of_the_same_size_are_flagged(results_dir, tmp_path, capsys):
    from motionscope.synthetic import make_sequence, write_video

    out, video = results_dir
    other = tmp_path / "other.avi"
    write_video(str(other), make_sequence(12, size=(160, 120), motion="pan", seed=9).frames)
    load_report_data(out, source=str(other))
    assert f"--source {other} is not the input this run was made on ({video})" in capsys.readouterr().err
    load_report_data(out, source=str(video))
    assert "warning" not in capsys.readouterr().err
    # A --source that is not there is its error alone, without the warning that it differs first.
    from motionscope.errors import InputError

    with pytest.raises(InputError, match="input not found"):
        load_report_data(out, source=str(tmp_path / "missing.avi"))
    assert "warning" not in capsys.readouterr().err
