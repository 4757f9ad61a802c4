"""Live streams: a local HTTP MJPEG server of our own (loopback only, bounded in frames and time).

Each served frame carries its number as a row of black/white blocks, so the test can tell which frame
it got and how far behind the server it is.
"""

from __future__ import annotations

import http.server
import json
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from motionscope.pipeline import OutputOptions, PipelineSettings, detect_to_folder
from motionscope.sources import LiveSource, open_source

BITS = 12
FRAME_SIZE = (160, 120)


def stamp(index: int) -> np.ndarray:
    """A 160x120 frame with ``index`` written as BITS blocks (white = 1) along the top."""
    img = np.full((FRAME_SIZE[1], FRAME_SIZE[0], 3), 90, np.uint8)
    for bit in range(BITS):
        value = 255 if (index >> bit) & 1 else 0
        img[0:20, bit * 13 : bit * 13 + 12] = value
    # Something that moves, for a detector to find.
    x = 10 + (3 * index) % 120
    img[60:90, x : x + 20] = 230
    return img


def read_stamp(image: np.ndarray) -> int:
    index = 0
    for bit in range(BITS):
        if image[4:16, bit * 13 + 2 : bit * 13 + 10].mean() > 128:
            index |= 1 << bit
    return index


class MjpegServer:
    """``multipart/x-mixed-replace`` JPEG stream on 127.0.0.1, ``fps`` frames a second.

    Every connection gets frames numbered from ``first_index`` up; the server serves at most
    ``max_frames`` frames per connection, answers only ``max_connections`` connections (later ones get
    404) and stops by itself after ``max_seconds``. With ``hold_s`` it then keeps the connection open,
    sending nothing, for that long (a stalled stream) instead of closing it (a dropped one).
    """

    def __init__(
        self,
        fps: float = 25.0,
        max_frames: int = 100,
        max_seconds: float = 10.0,
        port: int = 0,
        first_index: int = 0,
        max_connections: int = 1,
        hold_s: float = 0.0,
        resize_from: int | None = None,
    ):
        self.fps, self.max_frames, self.first_index = fps, max_frames, first_index
        self.resize_from = resize_from  # frames from this index on are served at twice the size
        self.hold_s = hold_s
        self.max_connections = max_connections
        self.latest_sent = -1
        self.connections = 0
        server = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args):  # keep test output clean
                pass

            def do_GET(self):
                server.connections += 1
                if server.connections > server.max_connections:
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.end_headers()
                t0 = time.perf_counter()
                for k in range(server.max_frames):
                    if server.stopping.is_set():
                        return
                    index = server.first_index + k
                    image = stamp(index)
                    if server.resize_from is not None and index >= server.resize_from:
                        image = cv2.resize(image, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
                    data = cv2.imencode(".jpg", image)[1].tobytes()
                    part = b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n" % len(data)
                    try:
                        self.wfile.write(part + data + b"\r\n")
                        self.wfile.flush()
                    except OSError:
                        return
                    server.latest_sent = index
                    # Pace against the clock, not per frame, so the stream keeps its rate.
                    delay = t0 + (k + 1) / server.fps - time.perf_counter()
                    if delay > 0:
                        time.sleep(delay)
                server.stopping.wait(server.hold_s)  # a stall: the connection stays open, silent

        self.stopping = threading.Event()
        http.server.ThreadingHTTPServer.allow_reuse_address = True
        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", port), Handler)
        self.httpd.daemon_threads = True
        self.port = self.httpd.server_address[1]
        self.url = f"http://127.0.0.1:{self.port}/stream.mjpg"
        self._thread = threading.Thread(
            target=self.httpd.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True
        )
        self._timer = threading.Timer(max_seconds, self.stop)
        self._timer.daemon = True

    def __enter__(self):
        self._thread.start()
        self._timer.start()
        return self

    def stop(self) -> None:
        self.stopping.set()
        self._timer.cancel()
        self.httpd.shutdown()
        self.httpd.server_close()

    def __exit__(self, *exc):
        if not self.stopping.is_set():
            self.stop()


@pytest.fixture(autouse=True)
def quick_reconnect(monkeypatch):
    """Give up on a finished test stream after one quick retry instead of ~15 s of back-off."""
    monkeypatch.setattr("motionscope.sources.live.DEFAULT_RECONNECT", 1)
    monkeypatch.setattr("motionscope.sources.live.DEFAULT_BACKOFF_S", 0.05)


def test_stamp_roundtrip_through_jpeg():
    for index in (0, 1, 37, 1000, 4095):
        decoded = cv2.imdecode(cv2.imencode(".jpg", stamp(index))[1], cv2.IMREAD_COLOR)
        assert read_stamp(decoded) == index


def test_frames_arrive_in_order_from_an_http_mjpeg_stream():
    with MjpegServer(fps=50, max_frames=30, max_seconds=8) as server:
        source = open_source(server.url)
        assert isinstance(source, LiveSource)
        stamps = [read_stamp(f.image) for f in source]
        source.close()
    assert len(stamps) >= 25  # a fast consumer gets (almost) every frame
    assert stamps == sorted(stamps)
    assert stamps[-1] == 29
    assert source.dropped_frames == 30 - len(stamps)


def test_slow_consumer_drops_frames_instead_of_lagging():
    with MjpegServer(fps=50, max_frames=400, max_seconds=8) as server:
        source = LiveSource(server.url, reconnect=0)
        lags = []
        for n, frame in enumerate(source):
            time.sleep(0.1)  # the "pipeline" runs at 10 fps, the stream at 50 fps
            lags.append(server.latest_sent - read_stamp(frame.image))
            if n == 14:
                break
        source.close()
    # Without dropping, the lag would grow by ~4 frames per frame taken (~60 by the end).
    assert max(lags[5:]) <= 12, lags
    assert source.dropped_frames >= 30
    assert any("dropped" in w for w in source.warnings)
    assert not source._thread.is_alive()


def test_queueing_every_frame_lags_behind_a_slow_consumer():
    # The control for the test above: with drop_frames=False nothing is dropped and the lag grows.
    with MjpegServer(fps=50, max_frames=400, max_seconds=8) as server:
        source = LiveSource(server.url, reconnect=0, drop_frames=False)
        lags = []
        for n, frame in enumerate(source):
            time.sleep(0.1)
            lags.append(server.latest_sent - read_stamp(frame.image))
            if n == 14:
                break
        source.close()
    assert source.dropped_frames == 0
    assert lags[-1] > 30, lags


def test_stream_restart_is_reconnected():
    first = MjpegServer(fps=50, max_frames=10, max_seconds=8)
    with first:
        source = LiveSource(first.url, reconnect=4, backoff_s=0.2)
        frames = iter(source)
        got = [read_stamp(next(frames).image)]
        while got[-1] < 9:
            got.append(read_stamp(next(frames).image))
    # The first server is gone; a new one comes up on the same port a moment later.
    time.sleep(0.3)
    with MjpegServer(fps=50, max_frames=10, max_seconds=8, port=first.port, first_index=1000) as second:
        got.append(read_stamp(next(frames).image))
        source.close()
    assert got[-1] >= 1000
    assert source.reconnects >= 1
    assert second.connections >= 1
    assert any("reconnecting" in w for w in source.warnings)


def test_close_stops_the_reader_thread_while_the_stream_still_runs():
    with MjpegServer(fps=25, max_frames=500, max_seconds=8) as server:
        source = LiveSource(server.url)
        frames = iter(source)
        next(frames)
        t0 = time.perf_counter()
        source.close()
        assert time.perf_counter() - t0 < 3
        assert not source._thread.is_alive()
        assert list(frames) == []


def test_ctrl_c_flushes_results_and_stops_the_reader(tmp_path: Path, difference_profile, fail_engine_after):
    # Ctrl-C arrives while the pipeline handles frame 5: the run keeps what it has and says so.
    opened = fail_engine_after(5)
    with MjpegServer(fps=50, max_frames=500, max_seconds=8) as server:
        with pytest.raises(KeyboardInterrupt):
            detect_to_folder(server.url, tmp_path, PipelineSettings(), OutputOptions(progress="quiet"))
    summary = (tmp_path / "summary.json").read_text()
    assert '"status": "interrupted"' in summary
    assert len((tmp_path / "detections.jsonl").read_text().splitlines()) == 5
    assert not opened[0]._thread.is_alive()


def test_detect_cli_reads_a_stream(tmp_path: Path, difference_profile):
    from motionscope.cli.main import main

    with MjpegServer(fps=50, max_frames=20, max_seconds=8) as server:
        code = main(["detect", server.url, "--out", str(tmp_path), "--quiet"])
    assert code == 0
    lines = (tmp_path / "detections.jsonl").read_text().splitlines()
    assert len(lines) >= 10


def test_a_recorded_video_served_over_http_is_read_once(tmp_path: Path):
    # Each end of the file was a "break": the run reconnected, read it again from its start, and
    # never ended (frame 1319 after 25 s of a 30-frame clip).
    import functools

    from motionscope.synthetic import make_sequence, write_video

    write_video(str(tmp_path / "clip.avi"), make_sequence(30, size=(160, 120), seed=2).frames)

    class Quiet(http.server.SimpleHTTPRequestHandler):
        def log_message(self, *args):
            pass

    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(Quiet, directory=tmp_path))
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    try:
        source = open_source(f"http://127.0.0.1:{httpd.server_address[1]}/clip.avi")
        assert isinstance(source, LiveSource) and source.recorded_frames == 30
        started = time.monotonic()
        indices = [f.index for f in source]
        source.close()
    finally:
        httpd.shutdown()
    assert time.monotonic() - started < 10
    assert indices and max(indices) == 29 and indices == sorted(set(indices))
    assert not any("reconnect" in w for w in source.warnings)


def test_a_server_sending_one_frame_a_connection_is_given_up_on():
    # a snapshot URL: each reconnection brought one frame, which restarted the count: for ever
    with MjpegServer(fps=50, max_frames=1, max_seconds=20, max_connections=1000) as server:
        source = LiveSource(server.url, reconnect=3, backoff_s=0.05)
        t0 = time.perf_counter()
        frames = list(source)
        assert time.perf_counter() - t0 < 10
    assert len(frames) <= 4 and server.connections <= 4
    assert any("3 reconnection(s) failed" in w for w in source.warnings)


def test_a_stream_that_changes_its_frame_size_starts_afresh(tmp_path: Path, difference_profile):
    from motionscope.cli.main import main

    with MjpegServer(fps=50, max_frames=30, max_seconds=8, resize_from=12) as server:
        code = main(["detect", server.url, "--out", str(tmp_path), "--quiet", "--video", "--end", "25"])
    assert code == 0  # it ended in an error at frame 12, as a video of mixed sizes does
    lines = (tmp_path / "detections.jsonl").read_text().splitlines()
    sizes = {(json.loads(line)["width"], json.loads(line)["height"]) for line in lines}
    assert len(lines) >= 20 and len(sizes) == 2
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert any("starts afresh at the new size" in w for w in summary["warnings"])
    video = cv2.VideoCapture(str(tmp_path / "annotated.mp4"))
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == len(lines)  # every frame, at the first size


def test_a_stream_run_too_short_for_motion_keeps_the_last_results(tmp_path: Path, difference_profile):
    from motionscope.cli.main import main

    (tmp_path / "detections.jsonl").write_text("{}\n" * 20)  # an earlier run's
    with MjpegServer(fps=50, max_frames=30, max_seconds=8) as server:
        code = main(["detect", server.url, "--out", str(tmp_path), "--quiet", "--end", "1"])
    assert code == 2  # refused before anything was cleared: the range alone tells
    assert (tmp_path / "detections.jsonl").read_text() == "{}\n" * 20


def test_a_script_that_ends_without_closing_its_stream_exits_cleanly():
    import subprocess
    import sys

    with MjpegServer(fps=25, max_frames=400, max_seconds=20) as server:
        code = (
            "import sys, motionscope as ms\n"
            f"stream = ms.detect({server.url!r}, recognise=False)\n"
            "for k, r in enumerate(stream):\n"
            "    if k == 3: break\n"
            "sys.exit(0)\n"
        )
        done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    # the reader thread, still inside an FFmpeg read at exit, aborted the interpreter (exit 134)
    assert done.returncode == 0, done.stderr[-400:]


def test_a_streams_annotated_video_plays_at_the_rate_its_frames_came(tmp_path: Path, difference_profile):
    from motionscope.cli.main import main

    # MJPEG over HTTP tells no frame rate (FFmpeg says 25): a 10 fps stream's video played 2.5x fast
    with MjpegServer(fps=10, max_frames=40, max_seconds=10) as server:
        code = main(["detect", server.url, "--out", str(tmp_path), "--quiet", "--video", "--end", "20"])
    assert code == 0
    video = cv2.VideoCapture(str(tmp_path / "annotated.mp4"))
    assert video.get(cv2.CAP_PROP_FPS) == pytest.approx(10.0, rel=0.25)
    assert int(video.get(cv2.CAP_PROP_FRAME_COUNT)) == 20
