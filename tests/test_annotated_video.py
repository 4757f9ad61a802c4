"""annotated.mp4 plays in a browser (issue 12, item 4): H.264 in MP4 through PyAV, OpenCV's mp4v otherwise."""

from __future__ import annotations

import json
import shutil
import subprocess

import cv2
import numpy as np
import pytest

from motionscope.cli.main import main
from motionscope.synthetic import make_sequence

av = pytest.importorskip("av", reason="PyAV not installed (pip install 'motionscope[video]')")


def probe(path) -> dict:
    """Container, codec, pixel format, stored size and decoded frame count, read back with PyAV."""
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        frames = [f.to_ndarray(format="bgr24") for f in container.decode(stream)]
        return {
            "formats": set(container.format.name.split(",")),
            "codec": stream.codec_context.name,
            "pix_fmt": stream.codec_context.pix_fmt,
            "size": (stream.codec_context.width, stream.codec_context.height),
            "frames": frames,
        }


@pytest.fixture
def odd_video(tmp_path):
    """15 PNG frames of 161x121: odd sizes, which H.264's 4:2:0 cannot store as they are."""
    folder = tmp_path / "odd"
    folder.mkdir()
    for i, frame in enumerate(make_sequence(15, size=(160, 120), seed=2).frames):
        cv2.imwrite(str(folder / f"{i:02d}.png"), cv2.copyMakeBorder(frame, 0, 1, 0, 1, cv2.BORDER_REFLECT))
    return folder


def test_annotated_video_is_h264_in_mp4_with_every_frame(difference_profile, odd_video, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["detect", str(odd_video), "--out", str(out), "--video", "--quiet"]) == 0
    assert "warning" not in capsys.readouterr().err
    info = probe(out / "annotated.mp4")
    assert "mp4" in info["formats"] and info["codec"] == "h264" and info["pix_fmt"] == "yuv420p"
    assert info["size"] == (162, 122)  # padded by one replicated column and row
    assert len(info["frames"]) == json.loads((out / "summary.json").read_text())["frames"] == 15
    # The index is at the front, so a browser can start playing before it has the whole file.
    data = (out / "annotated.mp4").read_bytes()
    assert data.index(b"moov") < data.index(b"mdat")
    # The picture is the annotated frame, not noise: close to the source frame away from the drawings.
    first = cv2.imread(str(odd_video / "00.png"))
    assert (
        first.shape == (121, 161, 3)
        and np.abs(info["frames"][0][60:120, :161].astype(int) - first[60:120]).mean() < 6
    )


def test_without_an_h264_encoder_it_falls_back_to_mp4v_with_one_warning(
    difference_profile, odd_video, tmp_path, capsys, monkeypatch
):
    monkeypatch.setattr("motionscope.outputs.video_encode.h264_encoder_name", lambda: None)
    out = tmp_path / "run"
    assert main(["detect", str(odd_video), "--out", str(out), "--video", "--quiet"]) == 0
    warnings = [line for line in capsys.readouterr().err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and "H.264" in warnings[0] and "motionscope[video]" in warnings[0]
    info = probe(out / "annotated.mp4")
    assert info["codec"] == "mpeg4" and len(info["frames"]) == 15


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(CHROMIUM is None, reason="chromium not installed (Debian: apt-get install -y chromium)")
def test_annotated_video_plays_in_headless_chromium(difference_profile, odd_video, tmp_path):
    out = tmp_path / "run"
    assert main(["detect", str(odd_video), "--out", str(out), "--video", "--quiet"]) == 0
    page = out / "play.html"
    page.write_text(
        "<video id=v src='annotated.mp4' muted></video><script>const v=document.getElementById('v');"
        "v.onloadeddata=()=>{document.title='PLAYS '+v.videoWidth};"
        "v.onerror=()=>{document.title='ERROR '+v.error.message};</script>"
    )
    proc = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", f"--user-data-dir={tmp_path / 'profile'}",
         "--virtual-time-budget=5000", "--dump-dom", page.as_uri()],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert "<title>PLAYS 162</title>" in proc.stdout, proc.stdout[-500:] + proc.stderr[-500:]


def test_every_second_frame_plays_at_half_the_rate(difference_profile, tmp_path):
    clip = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(clip), cv2.VideoWriter_fourcc(*"MJPG"), 24, (160, 120))
    for frame in make_sequence(12, size=(160, 120), seed=2).frames:
        writer.write(frame)
    writer.release()
    out = tmp_path / "run"
    assert main(["detect", str(clip), "--out", str(out), "--video", "--step", "2", "--quiet"]) == 0
    video = cv2.VideoCapture(str(out / "annotated.mp4"))
    # 6 frames at 12 fps: the clip's half second, not a quarter of a second at 24 fps
    assert video.get(cv2.CAP_PROP_FPS) == pytest.approx(12.0) and video.get(cv2.CAP_PROP_FRAME_COUNT) == 6


def test_every_third_image_of_a_folder_plays_at_a_third_of_the_assumed_rate(
    difference_profile, image_folder, tmp_path
):
    out = tmp_path / "run"
    assert main(["detect", str(image_folder), "--out", str(out), "--video", "--step", "3", "--quiet"]) == 0
    video = cv2.VideoCapture(str(out / "annotated.mp4"))
    # a folder has no rate of its own: 25 fps is assumed, and every third frame plays at 25 / 3
    assert video.get(cv2.CAP_PROP_FPS) == pytest.approx(25 / 3, abs=0.01)
    assert video.get(cv2.CAP_PROP_FRAME_COUNT) == 2
