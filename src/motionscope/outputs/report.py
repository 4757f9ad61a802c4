"""``DIR/report.html``: one self-contained page about a results folder (no network, images inlined).

Sections (their HTML ids are stable, tests and links rely on them):

``summary``
    Figures from ``summary.json`` plus counts from ``detections.jsonl``.
``timing``
    Median milliseconds per stage (``stages_median_ms``).
``timeline``
    Detections per frame for each label, and the camera shift.
``frames``
    A strip of annotated key frames. The results folder holds no images, so the frames come from
    ``source`` (the input, re-read) when given, else from ``DIR/masks`` (the masks drawn with the boxes),
    else the section says how to get them.
``scene``
    Setting (indoor/outdoor) per frame and the mean share of each scene part (``scene`` field).
``accuracy``
    Only with an eval JSON (``motionscope eval --json``): the per-sequence table and plot next to the
    fastMCD baseline figures (:data:`BASELINE`).

Plots need matplotlib (optional extra ``report``); without it the page keeps every table and says the
plots were left out.
"""

from __future__ import annotations

import base64
import html
import importlib.util
import io
import json
import statistics
from collections import Counter
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from ..errors import InputError, OptionError, OutputError, warn
from ..jsonio import read_json_file
from ..results import FrameResult, read_jsonl
from ..sources import read_image_file
from .annotate import annotate_frame
from .writers import write_text_file

SECTION_IDS = ("summary", "timing", "timeline", "frames", "scene", "accuracy")

#: fastMCD (Yi et al., CVPRW 2013) on the 20 davis2016-train sequences, scored by ``motionscope eval``
#: rules (see ../shared/baselines/fastmcd/README.md).
BASELINE: dict[str, Any] = {
    "name": "fastMCD (Yi et al. 2013)",
    "data": "davis2016-train, 20 sequences",
    "J": 0.359,
    "box_recall": 0.547,
    "box_precision": 0.239,
    "box_f1": 0.332,  # 0.3325 (713 / 2273 / 590): 0.333 here said more than eval prints
}

THUMB_WIDTH = 360
LIVE_PREFIXES = (
    "rtsp://",
    "rtsps://",
    "rtmp://",
    "http://",
    "https://",
    "udp://",
    "tcp://",
    "srt://",
    "camera:",
)


@dataclass
class ReportData:
    """Everything the page is made from, read from the results folder and the optional files."""

    results_dir: Path
    summary: dict[str, Any]
    results: list[FrameResult]
    key_frames: list[tuple[str, np.ndarray]] = field(default_factory=list)  # (caption, BGR image)
    frames_origin: str = ""
    evaluation: dict[str, Any] | None = None
    baseline_eval: dict[str, Any] | None = None


# -- reading ---------------------------------------------------------------------------------------


def _read_json(path: Path, what: str) -> dict[str, Any]:
    data = read_json_file(path, what)
    if not isinstance(data, dict):
        raise InputError(f"{what} {path} must hold a JSON object")
    return data


def _read_eval(path: Path) -> dict[str, Any]:
    """An ``eval --json`` file, checked for what the report reads: a list of sequences, each an object
    with a ``name``, and its figures (and the overall ones) numbers in [0, 1] or null. (A sequence that
    was a number, or without a name, was an internal error; NaN drew matplotlib warnings.)"""
    data = _read_json(path, "eval JSON")
    not_eval = f"{path} is not the output of 'motionscope eval --json'"
    if not isinstance(data.get("sequences"), list):
        raise InputError(f"{not_eval} (no 'sequences' list)")

    def check_figures(entry: dict[str, Any], where: str) -> None:
        for key, _ in METRICS:
            value = entry.get(key)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0.0 <= value <= 1.0:
                raise InputError(f"{not_eval} ({where}: {key} is {json.dumps(value)}, not a number in 0..1)")

    for k, seq in enumerate(data["sequences"]):
        if not isinstance(seq, dict) or not isinstance(seq.get("name"), str):
            raise InputError(f"{not_eval} (sequence {k + 1} is not an object with a 'name')")
        check_figures(seq, f"sequence {seq['name']!r}")
    check_figures(data, "overall")
    return data


def _spread(items: list[int], count: int) -> list[int]:
    """``count`` items taken evenly over ``items`` (all of them when there are fewer)."""
    if count >= len(items):
        return list(items)
    return [items[round((k + 0.5) * len(items) / count - 0.5)] for k in range(count)]


def choose_key_frames(results: list[FrameResult], count: int) -> list[FrameResult]:
    """Up to ``count`` frames spread over the run, frames with detections first.

    Frame 0 has no reference frame, so it is avoided when the run has others.
    """
    if count <= 0 or not results:
        return []
    candidates = results[1:] if len(results) > 1 else results
    with_dets = [i for i, r in enumerate(candidates) if r.detections]
    picks = _spread(with_dets, count)
    if len(picks) < count:  # too few frames with detections: fill with others, also spread out
        others = [i for i in range(len(candidates)) if i not in set(with_dets)]
        picks += _spread(others, count - len(picks))
    return [candidates[i] for i in sorted(picks)]


def _frames_from_source(spec: str, wanted: list[FrameResult]) -> list[tuple[str, np.ndarray]]:
    from ..sources import open_source

    if spec.lower().startswith(LIVE_PREFIXES):
        raise OptionError("--source must be a recorded input (video, folder, glob), not a camera or stream")
    by_index = {r.frame_index: r for r in wanted}
    out: list[tuple[str, np.ndarray]] = []
    with open_source(spec, start=min(by_index), end=max(by_index) + 1) as source:
        for frame in source:
            result = by_index.get(frame.index)
            if result is None:
                continue
            if frame.image.shape[:2] != (result.height, result.width):
                raise InputError(
                    f"--source {spec}: frame {frame.index} is {frame.image.shape[1]}x{frame.image.shape[0]} "
                    f"but the results are for {result.width}x{result.height}; is it the same input?"
                )
            out.append((_caption(result), annotate_thumbnail(frame.image, result)))
    return out


def _same_input(given: str, recorded: str) -> bool:
    """Whether ``given`` names the input ``summary.json`` records (paths compared resolved)."""
    try:
        return Path(given).resolve() == Path(recorded).resolve()
    except (OSError, RuntimeError):
        return given == recorded


def _frames_from_masks(mask_dir: Path, wanted: list[FrameResult]) -> list[tuple[str, np.ndarray]]:
    out: list[tuple[str, np.ndarray]] = []
    for result in wanted:
        mask = read_image_file(mask_dir / f"{result.frame_name}.png", cv2.IMREAD_GRAYSCALE)
        if mask is None:
            continue
        # Moving pixels light grey on dark grey, so boxes and labels stay readable on top.
        base = np.where(mask > 0, 200, 40).astype(np.uint8)
        out.append((_caption(result), annotate_thumbnail(cv2.cvtColor(base, cv2.COLOR_GRAY2BGR), result)))
    return out


def annotate_thumbnail(image: np.ndarray, result: FrameResult, width: int = THUMB_WIDTH) -> np.ndarray:
    """Scale ``image`` to ``width`` px and draw ``result`` on it at that size (lines and text stay legible)."""
    h, w = image.shape[:2]
    size = (width, max(1, round(h * width / w)))
    small = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    sx, sy = size[0] / w, size[1] / h
    scaled = replace(
        result, width=size[0], height=size[1], detections=[d.scaled(sx, sy) for d in result.detections]
    )
    return annotate_frame(small, scaled)


def _caption(result: FrameResult) -> str:
    labels = Counter(d.label for d in result.detections)
    what = ", ".join(f"{n} {label}" for label, n in sorted(labels.items())) or "no detections"
    return f"frame {result.frame_name}: {what}"


def load_report_data(
    results_dir: Path,
    *,
    source: str | None = None,
    eval_json: Path | None = None,
    baseline_eval_json: Path | None = None,
    key_frames: int = 6,
) -> ReportData:
    """Read a results folder (``summary.json``, ``detections.jsonl``, ``masks/``) and the optional files.

    Raises
    ------
    InputError
        When the folder has neither file, or a file is malformed.
    """
    results_dir = Path(results_dir)
    if not results_dir.is_dir():
        raise InputError(f"results folder not found: {results_dir}")
    summary_path, jsonl_path = results_dir / "summary.json", results_dir / "detections.jsonl"
    if not summary_path.exists() and not jsonl_path.exists():
        raise InputError(
            f"{results_dir} holds no summary.json or detections.jsonl (run 'motionscope detect')"
        )
    summary = _read_json(summary_path, "summary") if summary_path.exists() else {}
    if not jsonl_path.exists():
        warn(f"{jsonl_path} is missing: the report has the run's summary but no detections")
    results = read_jsonl(jsonl_path) if jsonl_path.exists() else []
    data = ReportData(results_dir=results_dir, summary=summary, results=results)
    wanted = choose_key_frames(results, key_frames)
    if wanted and source:
        # Read first: a --source that is not there is one error, not a warning that it differs and then one.
        data.key_frames, data.frames_origin = _frames_from_source(source, wanted), f"re-read from {source}"
        recorded = summary.get("input_path")
        if isinstance(recorded, str) and not _same_input(source, recorded):
            warn(f"--source {source} is not the input this run was made on ({recorded}): the key frames show "
                 "its frames under the run's boxes")  # fmt: skip
    elif wanted and (results_dir / "masks").is_dir():
        data.key_frames = _frames_from_masks(results_dir / "masks", wanted)
        data.frames_origin = "drawn on the masks in masks/ (pass --source INPUT for the real frames)"
    if eval_json is not None:
        data.evaluation = _read_eval(Path(eval_json))
    if baseline_eval_json is not None:
        data.baseline_eval = _read_eval(Path(baseline_eval_json))
    return data


# -- plots -----------------------------------------------------------------------------------------


def have_matplotlib() -> bool:
    return importlib.util.find_spec("matplotlib") is not None


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # no display: render to memory only
    import matplotlib.pyplot as plt

    return plt


def _figure_png(fig) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    _pyplot().close(fig)
    return base64.b64encode(buf.getvalue()).decode("ascii")


#: Label colours for plots on a white page (the video colours in LABEL_COLOURS are picked for frames).
PLOT_COLOURS = {
    "person": "#dd8452",
    "vehicle": "#4c72b0",
    "animal": "#55a868",
    "other": "#8172b3",
    "unknown": "#777777",
}


def plot_timing(stages: dict[str, float]) -> str:
    """Horizontal bars of median ms per stage; base64 PNG."""
    plt = _pyplot()
    # "detect" is the sum of the detector's own stages and "total" of everything: titles, not bars.
    names = [k for k in stages if k not in ("total", "detect")] or list(stages)
    fig, ax = plt.subplots(figsize=(5.5, 0.28 * len(names) + 1.0))
    ax.barh(names[::-1], [stages[k] for k in names[::-1]], color="#4c72b0")
    ax.set_xlabel("median ms per frame")
    title = [f"{k} {stages[k]:.1f} ms" for k in ("detect", "total") if k in stages]
    if title:
        ax.set_title(", ".join(title) + " (medians)", fontsize=10)
    return _figure_png(fig)


def plot_timeline(results: list[FrameResult]) -> str:
    """Detections per frame for each label, and the camera shift; base64 PNG."""
    plt = _pyplot()
    index = [r.frame_index for r in results]
    labels = sorted({d.label for r in results for d in r.detections})
    fig, (ax, cam) = plt.subplots(2, 1, figsize=(10, 3.4), sharex=True, gridspec_kw={"height_ratios": [2, 1]})
    for label in labels:
        counts = [sum(d.label == label for d in r.detections) for r in results]
        ax.step(
            index,
            counts,
            where="mid",
            label=label,
            color=PLOT_COLOURS.get(label, PLOT_COLOURS["unknown"]),
            linewidth=1.5,
        )
    ax.set_ylabel("detections")
    if labels:
        ax.legend(loc="upper right", fontsize=8)
    cam.plot(index, [r.camera.shift for r in results], color="#555555", linewidth=1)
    cam.set_ylabel("camera px")
    cam.set_xlabel("frame")
    return _figure_png(fig)


def plot_accuracy(evaluation: dict[str, Any], baseline_eval: dict[str, Any] | None) -> str:
    """Per-sequence J and box F1 bars with the run's and the baseline's overall figures; base64 PNG."""
    plt = _pyplot()
    seqs = evaluation["sequences"]
    names = [s["name"] for s in seqs]
    base_by_name = {s["name"]: s for s in (baseline_eval or {}).get("sequences", [])}
    fig, axes = plt.subplots(1, 2, figsize=(11, 0.28 * len(names) + 1.6), sharey=True)
    y = np.arange(len(names))
    for ax, key, title in zip(axes, ("J", "box_f1"), ("J (mask IoU)", "box F1 (IoU >= 0.5)"), strict=True):
        ours = [s.get(key) or 0.0 for s in seqs]
        height = 0.4 if base_by_name else 0.8
        ax.barh(y - (0.2 if base_by_name else 0), ours, height=height, color="#4c72b0", label="this run")
        if base_by_name:
            theirs = [(base_by_name.get(n) or {}).get(key) or 0.0 for n in names]
            ax.barh(y + 0.2, theirs, height=height, color="#dd8452", label=BASELINE["name"])
        if evaluation.get(key) is not None:
            ax.axvline(
                evaluation[key], color="#4c72b0", linestyle="--", label=f"this run {evaluation[key]:.3f}"
            )
        # The overall figure of the baseline run given (--baseline-eval), else the one it is known by.
        theirs_overall = (baseline_eval or {}).get(key, BASELINE[key])
        if theirs_overall is not None:
            ax.axvline(
                theirs_overall,
                color="#dd8452",
                linestyle=":",
                label=f"{BASELINE['name']} {theirs_overall:.3f}",
            )
        ax.set_title(title)
        ax.set_xlim(0, 1)
        # Below the axes: inside, the legend would cover the bars of the last sequences.
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), fontsize=7, ncol=2, frameon=False)
    axes[0].set_yticks(y, names, fontsize=8)
    axes[0].invert_yaxis()
    return _figure_png(fig)


# -- HTML ------------------------------------------------------------------------------------------

CSS = """
body { font-family: system-ui, sans-serif; margin: 24px auto; max-width: 1150px; color: #222; }
h1 { font-size: 1.5em; } h2 { border-bottom: 1px solid #ccc; padding-bottom: 4px; margin-top: 1.6em; }
table { border-collapse: collapse; margin: 8px 0; font-size: 0.9em; }
th, td { border: 1px solid #ddd; padding: 3px 8px; text-align: left; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
tr.baseline td { background: #fdf1e8; } tr.overall td { font-weight: bold; }
.strip { display: flex; flex-wrap: wrap; gap: 10px; }
figure { margin: 0; } figcaption { font-size: 0.8em; color: #555; max-width: 360px; }
.bar { background: #4c72b0; height: 10px; display: inline-block; }
.note { color: #666; font-size: 0.9em; }
.row { display: flex; flex-wrap: wrap; gap: 24px; align-items: flex-start; }
img.plot { max-width: 100%; }
"""

# Records in the DOM whether every inlined image decoded, so a headless browser run can check it.
CHECK_SCRIPT = """
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var broken = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); }).length;
  document.body.setAttribute('data-images', String(imgs.length));
  document.body.setAttribute('data-images-broken', String(broken));
});
"""


def _esc(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _num(value: Any, digits: int = 3) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return _esc(value)


def _img(b64: str, alt: str, mime: str = "image/png", css: str = "plot") -> str:
    return f'<img class="{css}" alt="{_esc(alt)}" src="data:{mime};base64,{b64}">'


def _table(header: list[str], rows: list[list[str]], row_classes: list[str] | None = None) -> str:
    head = "".join(f"<th>{_esc(h)}</th>" for h in header)
    body = []
    for n, row in enumerate(rows):
        cls = f' class="{row_classes[n]}"' if row_classes and row_classes[n] else ""
        body.append(f"<tr{cls}>" + "".join(row) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _td(value: Any, numeric: bool = False, digits: int = 3) -> str:
    return f'<td class="num">{_num(value, digits)}</td>' if numeric else f"<td>{_esc(value)}</td>"


def _no_plots_note() -> str:
    return (
        '<p class="note">Plots left out: matplotlib is not installed '
        "(<code>pip install 'motionscope[report]'</code>).</p>"
    )


def _section_summary(data: ReportData) -> str:
    s, results = data.summary, data.results
    labels = Counter(d.label for r in results for d in r.detections)
    settings = s.get("settings") or {}
    dropped = s.get("dropped_frames")
    rows = [
        ("input", s.get("input", "–")),
        ("status", s.get("status", "unknown (no summary.json)")),
        ("profile", settings.get("profile", "–")),
        ("frames processed", s.get("frames", len(results))),
        ("frames with detections", sum(1 for r in results if r.detections)),
        ("detections", sum(labels.values())),
        ("detections per label", ", ".join(f"{k}: {v}" for k, v in sorted(labels.items())) or "–"),
        ("median ms per frame", _num(s.get("median_ms_per_frame"), 1)),
        ("frames per second", _num(s.get("fps"), 1)),
        ("wall time (s)", _num(s.get("wall_s"), 1)),
        ("skipped frames", len(s.get("skipped_frames") or [])),
    ]
    if dropped is not None:
        rows.append(("dropped frames (live)", dropped))
    if s.get("error"):
        rows.append(("error", s["error"]))
    machine = s.get("machine") or {}
    if machine:
        rows.append(("machine", ", ".join(f"{k} {v}" for k, v in machine.items())))
    if s.get("version"):
        rows.append(("motionscope", s["version"]))
    # Two figure/value pairs per row keeps the first screen for the charts.
    half = (len(rows) + 1) // 2
    left, right = rows[:half], rows[half:] + [("", "")] * (2 * half - len(rows))
    table = _table(
        ["figure", "value", "figure", "value"],
        [[_td(k1), _td(v1), _td(k2), _td(v2)] for (k1, v1), (k2, v2) in zip(left, right, strict=True)],
    )
    warnings = s.get("warnings") or []
    warn_html = ""
    if warnings:
        items = "".join(f"<li>{_esc(w)}</li>" for w in warnings[:20])
        more = f"<li>… {len(warnings) - 20} more</li>" if len(warnings) > 20 else ""
        warn_html = f"<p>Warnings:</p><ul>{items}{more}</ul>"
    return f'<section id="summary"><h2>Summary</h2>{table}{warn_html}</section>'


def _stage_medians(data: ReportData) -> dict[str, float]:
    stages = dict(data.summary.get("stages_median_ms") or {})
    if stages or len(data.results) < 2:
        return stages
    # No summary: the same figure from the per-frame timings (frame 0 has no reference, left out).
    values: dict[str, list[float]] = {}
    for r in data.results[1:]:
        for k, v in r.timings_ms.items():
            values.setdefault(k, []).append(v)
    return {k: statistics.median(v) for k, v in values.items()}


def _section_timing(data: ReportData, plots: bool) -> str:
    stages = _stage_medians(data)
    if not stages:
        return (
            '<section id="timing"><h2>Time per stage</h2><p class="note">No timings recorded.</p></section>'
        )
    top = max(stages.values()) or 1.0
    rows = [
        [_td(k), _td(v, True, 2), f'<td><span class="bar" style="width:{int(200 * v / top)}px"></span></td>']
        for k, v in stages.items()
    ]
    body = _table(["stage", "median ms", ""], rows)
    chart = _img(plot_timing(stages), "median milliseconds per stage") if plots else _no_plots_note()
    return f'<section id="timing"><h2>Time per stage</h2><div class="row">{chart}{body}</div></section>'


def _section_timeline(data: ReportData, plots: bool) -> str:
    if not data.results:
        body = '<p class="note">No frames in detections.jsonl.</p>'
    elif plots:
        body = _img(plot_timeline(data.results), "detections per frame for each label, and camera shift")
    else:
        body = _no_plots_note()
    return f'<section id="timeline"><h2>Detections over time</h2>{body}</section>'


def _section_frames(data: ReportData) -> str:
    if not data.key_frames:
        body = (
            '<p class="note">No frames to show: the results folder holds no images. Run '
            "<code>motionscope report DIR --source INPUT</code> with the input that was detected, or detect "
            "with <code>--masks</code>.</p>"
        )
    else:
        figures = []
        for caption, image in data.key_frames:
            h, w = image.shape[:2]
            thumb = cv2.resize(
                image, (THUMB_WIDTH, max(1, round(h * THUMB_WIDTH / w))), interpolation=cv2.INTER_AREA
            )
            ok, buf = cv2.imencode(".jpg", thumb, [cv2.IMWRITE_JPEG_QUALITY, 85])
            if not ok:
                raise OutputError("cannot encode a key frame as JPEG")
            b64 = base64.b64encode(buf.tobytes()).decode("ascii")
            figures.append(
                f"<figure>{_img(b64, caption, 'image/jpeg', 'frame')}<figcaption>{_esc(caption)}</figcaption></figure>"
            )
        body = f'<p class="note">Frames {_esc(data.frames_origin)}.</p><div class="strip">{"".join(figures)}</div>'
    return f'<section id="frames"><h2>Key frames</h2>{body}</section>'


def summarise_scene(results: list[FrameResult]) -> tuple[Counter, dict[str, float]]:
    """Frames per setting, and the mean share of each scene part over frames that report parts."""
    settings: Counter = Counter()
    sums: dict[str, float] = {}
    with_parts = 0
    for r in results:
        scene = r.scene or {}
        if scene.get("setting"):
            settings[str(scene["setting"])] += 1
        parts = scene.get("parts")
        if isinstance(parts, dict) and parts:
            with_parts += 1
            for name, share in parts.items():
                if isinstance(share, (int, float)):
                    sums[str(name)] = sums.get(str(name), 0.0) + float(share)
    means = {k: v / with_parts for k, v in sorted(sums.items(), key=lambda kv: -kv[1])} if with_parts else {}
    return settings, means


def _section_scene(data: ReportData) -> str:
    settings, parts = summarise_scene(data.results)
    if not settings and not parts:
        body = '<p class="note">No scene information (recognition was off or found nothing).</p>'
    else:
        total = sum(settings.values()) or 1
        setting_rows = [[_td(k), _td(v, True), _td(v / total, True, 2)] for k, v in settings.most_common()]
        top = max(parts.values(), default=1.0) or 1.0
        part_rows = [
            [
                _td(k),
                _td(v, True, 3),
                f'<td><span class="bar" style="width:{int(200 * v / top)}px"></span></td>',
            ]
            for k, v in parts.items()
        ]
        body = _table(["setting", "frames", "share"], setting_rows) if setting_rows else ""
        body += _table(["scene part", "mean share of the frame", ""], part_rows) if part_rows else ""
    return f'<section id="scene"><h2>Scene</h2>{body}</section>'


METRICS = [
    ("J", "J"),
    ("box_recall", "box recall"),
    ("box_precision", "box precision"),
    ("box_f1", "box F1"),
    ("class_accuracy", "class accuracy"),
]


def _section_accuracy(data: ReportData, plots: bool) -> str:
    ev = data.evaluation
    if ev is None:
        return ""
    header = ["sequence"] + [title for _, title in METRICS] + ["frames scored"]
    base_by_name = {s["name"]: s for s in (data.baseline_eval or {}).get("sequences", [])}
    rows, classes, incomplete = [], [], []
    for seq in ev["sequences"]:
        missing, status = seq.get("frames_without_result") or 0, seq.get("run_status")
        scored = seq.get("frames_scored")
        if missing:  # scored as frames where nothing was found, as eval warns
            scored = f"{scored} ({missing} without a result)"
        if missing or status not in (None, "done"):
            incomplete.append(
                f"{seq['name']} (run {status})" if status not in (None, "done") else seq["name"]
            )
        rows.append([_td(seq["name"])] + [_td(seq.get(k), True) for k, _ in METRICS] + [_td(scored, True)])
        classes.append("")
        if seq["name"] in base_by_name:
            b = base_by_name[seq["name"]]
            rows.append(
                [_td(f"  {BASELINE['name']}")]
                + [_td(b.get(k), True) for k, _ in METRICS]
                + [_td(b.get("frames_scored"), True)]
            )
            classes.append("baseline")
    rows.append(
        [_td(f"all {len(ev['sequences'])} sequences")]
        + [_td(ev.get(k), True) for k, _ in METRICS]
        + [_td(ev.get("frames_scored"), True)]
    )
    classes.append("overall")
    overall = data.baseline_eval or BASELINE  # the baseline run given, else its known figures
    where = (
        BASELINE["data"]
        if data.baseline_eval is None
        else f"all {len(data.baseline_eval.get('sequences') or [])} sequences"
    )
    rows.append(
        [_td(f"{BASELINE['name']}, {where}")]
        + [_td(overall.get(k), True) for k, _ in METRICS]
        + [_td(overall.get("frames_scored", ""), True)]
    )
    classes.append("baseline")
    chart = (
        _img(plot_accuracy(ev, data.baseline_eval), "per-sequence J and box F1")
        if plots
        else _no_plots_note()
    )
    note = (
        f'<p class="note">Baseline row: {_esc(BASELINE["name"])} scored by the same rules on '
        f"{_esc(BASELINE['data'])}; compare the overall rows only when this evaluation used the same data."
        "</p>"
    )
    if incomplete:
        note += (
            '<p class="note">Incomplete results (frames without a result are scored as frames '
            f"where nothing was found): {_esc(', '.join(incomplete))}.</p>"
        )
    return f'<section id="accuracy"><h2>Accuracy</h2>{chart}{_table(header, rows, classes)}{note}</section>'


def render_html(data: ReportData, plots: bool | None = None) -> str:
    """The whole page as one string (``plots=None``: plot when matplotlib is installed)."""
    plots = have_matplotlib() if plots is None else plots
    title = f"motionscope report: {data.summary.get('input') or data.results_dir.name}"
    sections = [
        _section_summary(data),
        _section_timing(data, plots),
        _section_timeline(data, plots),
        _section_frames(data),
        _section_scene(data),
        _section_accuracy(data, plots),
    ]
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        f"<title>{_esc(title)}</title><style>{CSS}</style></head><body>"
        f"<h1>{_esc(title)}</h1>{''.join(sections)}<script>{CHECK_SCRIPT}</script></body></html>\n"
    )


def write_report(
    data: ReportData, out_path: Path, plots: bool | None = None, reads: tuple[Path, ...] = ()
) -> Path:
    """Render ``data`` and write it whole to ``out_path`` (:func:`~.writers.write_text_file`; not over
    one of ``reads``, the files the report was made from)."""
    return write_text_file(Path(out_path), render_html(data, plots), reads)
