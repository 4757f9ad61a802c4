"""Fault injection, sources side: what a broken input does to a run (issue 12's fault matrix).

Each test injects one fault into an otherwise good input and checks the same guarantee: every result
for a frame before the fault is kept and identical to a run without the fault, no result belongs to a
frame other than the one it names, and the run ends with ``summary.json`` saying what was lost.

| fault | test | guarantee |
| --- | --- | --- |
| unreadable images among good ones | test_corrupt_images_among_good_ones | skipped and named; other frames' results as without them |
| an undecodable video frame | test_a_corrupt_video_frame | skipped and named; other frames' results as without it |
| a network stream that stalls | test_a_stream_that_stalls | read timeout, then reconnect; every frame before the stall kept |
| a network stream that drops mid-frame | test_a_stream_that_drops_mid_frame | reconnects; the torn frame never reaches the results |

The streams are served by this file on 127.0.0.1 only, bounded in frames and seconds.
"""

from __future__ import annotations

import http.server
import json
import shutil
import threading
import time
from pathlib import Path

import cv2
import pytest

from motionscope.pipeline import OutputOptions, PipelineSettings, detect_to_folder
from motionscope.sources import LiveSource
from motionscope.synthetic import make_sequence, write_video

from .test_live import read_stamp, stamp
from .test_reliability import corrupt_mjpeg_frames


def run(source: Path | str, out: Path) -> tuple[dict, list[dict]]:
    """detect_to_folder with the fast stand-in detector's profile; (summary, result lines)."""
    summary = detect_to_folder(str(source), out, PipelineSettings(), OutputOptions(progress="quiet"))
    lines = [json.loads(line) for line in (out / "detections.jsonl").read_text().splitlines()]
    return summary, lines


def without_timings(result: dict) -> dict:
    return {k: v for k, v in result.items() if k != "timings_ms"}


# ------------------------------------------------------------------------------------ files


def test_corrupt_images_among_good_ones(difference_profile, tmp_path):
    clean = tmp_path / "clean"
    clean.mkdir()
    for i, frame in enumerate(make_sequence(16, size=(160, 120), motion="pan", seed=8).frames):
        cv2.imwrite(str(clean / f"{i:02d}.jpg"), frame)
    faulty = tmp_path / "faulty"
    shutil.copytree(clean, faulty)
    data = (faulty / "04.jpg").read_bytes()
    (faulty / "04.jpg").write_bytes(data[: len(data) // 3])  # cut short
    (faulty / "11.jpg").write_bytes(b"\x00" * 500)  # not an image

    _, reference = run(clean, tmp_path / "ref")
    summary, got = run(faulty, tmp_path / "got")
    assert summary["status"] == "done" and summary["skipped_frames"] == [4, 11]
    assert any("04.jpg, 11.jpg" in w for w in summary["warnings"])
    assert [r["frame_index"] for r in got] == [i for i in range(16) if i not in (4, 11)]
    assert all(r["frame_name"] == f"{r['frame_index']:02d}" for r in got)
    # Before the first fault: exactly the clean run's results.
    assert [without_timings(r) for r in got[:4]] == [without_timings(r) for r in reference[:4]]
    # Between and after the faults: a frame whose reference frame was good is as in the clean run.
    by_index = {r["frame_index"]: without_timings(r) for r in reference}
    for r in got:
        if r["frame_index"] - 1 not in (4, 11):
            assert without_timings(r) == by_index[r["frame_index"]], r["frame_index"]


def test_one_corrupt_image_is_one_warning(difference_profile, tmp_path):
    folder = tmp_path / "frames"
    folder.mkdir()
    for i, frame in enumerate(make_sequence(6, size=(160, 120), motion="pan", seed=8).frames):
        cv2.imwrite(str(folder / f"{i:02d}.jpg"), frame)
    (folder / "03.jpg").write_bytes(b"garbage")
    summary, got = run(folder, tmp_path / "run")
    assert summary["skipped_frames"] == [3] and len(got) == 5
    assert [w for w in summary["warnings"] if "03.jpg" in w] == [
        f"skipped {folder / '03.jpg'} (corrupt or not an image)"
    ]


def test_a_corrupt_video_frame(difference_profile, tmp_path):
    frames = make_sequence(20, size=(160, 120), motion="pan", seed=9).frames
    clean = tmp_path / "clean.avi"
    write_video(str(clean), frames)
    faulty = tmp_path / "faulty.avi"
    shutil.copy(clean, faulty)
    corrupt_mjpeg_frames(faulty, [7])

    _, reference = run(clean, tmp_path / "ref")
    summary, got = run(faulty, tmp_path / "got")
    assert summary["status"] == "done" and summary["skipped_frames"] == [7]
    assert any("skipped 1 undecodable frame(s) before frame 8" in w for w in summary["warnings"])
    assert [r["frame_index"] for r in got] == [i for i in range(20) if i != 7]
    assert [without_timings(r) for r in got[:7]] == [without_timings(r) for r in reference[:7]]
    assert [without_timings(r) for r in got[8:]] == [without_timings(r) for r in reference[9:]]


# ---------------------------------------------------------------------------------- streams


class FaultyMjpegServer:
    """An MJPEG stream on 127.0.0.1 whose first connection serves ``frames`` frames, then a fault.

    ``fault="stall"``: the connection stays open and silent. ``fault="drop"``: half of the next frame is
    sent, then the connection is closed. A second connection (a reconnect) gets ``frames`` frames
    numbered from 1000 and a clean end; later ones get 404. Everything stops after ``max_seconds``.
    """

    def __init__(self, fault: str, frames: int = 12, fps: float = 50.0, max_seconds: float = 10.0):
        self.fault, self.frames, self.fps = fault, frames, fps
        self.connections = 0
        self.stopping = threading.Event()
        server = self

        class Handler(http.server.BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def part(self, index: int) -> bytes:
                data = cv2.imencode(".jpg", stamp(index))[1].tobytes()
                head = b"--frame\r\nContent-Type: image/jpeg\r\nContent-Length: %d\r\n\r\n" % len(data)
                return head + data + b"\r\n"

            def do_GET(self):
                server.connections += 1
                connection = server.connections
                if connection > 2:
                    self.send_error(404)
                    return
                self.send_response(200)
                self.send_header("Content-Type", "multipart/x-mixed-replace; boundary=frame")
                self.end_headers()
                first = 0 if connection == 1 else 1000
                try:
                    for k in range(server.frames):
                        if server.stopping.is_set():
                            return
                        self.wfile.write(self.part(first + k))
                        self.wfile.flush()
                        time.sleep(1 / server.fps)
                    if connection == 2:
                        return
                    if server.fault == "stall":
                        server.stopping.wait()
                    else:
                        torn = self.part(first + server.frames)
                        self.wfile.write(torn[: len(torn) // 2])
                        self.wfile.flush()
                        self.connection.shutdown(2)  # the link drops, mid-frame
                except OSError:
                    return

        http.server.ThreadingHTTPServer.allow_reuse_address = True
        self.httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.daemon_threads = True
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/stream.mjpg"
        self._thread = threading.Thread(target=self.httpd.serve_forever, kwargs={"poll_interval": 0.05})
        self._thread.daemon = True
        self._timer = threading.Timer(max_seconds, self.stop)
        self._timer.daemon = True

    def __enter__(self):
        self._thread.start()
        self._timer.start()
        return self

    def stop(self) -> None:
        if not self.stopping.is_set():
            self.stopping.set()
            self._timer.cancel()
            self.httpd.shutdown()
            self.httpd.server_close()

    def __exit__(self, *exc):
        self.stop()


@pytest.fixture
def quick_stream_timeouts(monkeypatch):
    """A 1.5 s read timeout and one quick reconnect, so a faulty stream ends within seconds."""
    monkeypatch.setattr("motionscope.sources.live.READ_TIMEOUT_MS", 1500)
    monkeypatch.setattr("motionscope.sources.live.OPEN_TIMEOUT_MS", 1500)
    monkeypatch.setattr("motionscope.sources.live.DEFAULT_RECONNECT", 1)
    monkeypatch.setattr("motionscope.sources.live.DEFAULT_BACKOFF_S", 0.05)


def read_all(url: str) -> tuple[LiveSource, list[tuple[int, int]]]:
    """(source, [(frame index, stamp in the image)]) for a whole stream, every frame queued."""
    source = LiveSource(url, drop_frames=False)
    got = [(f.index, read_stamp(f.image)) for f in source]
    source.close()
    return source, got


def test_a_stream_that_stalls(difference_profile, quick_stream_timeouts, tmp_path):
    with FaultyMjpegServer("stall", frames=12) as server:
        t0 = time.perf_counter()
        source, got = read_all(server.url)
        elapsed = time.perf_counter() - t0
    # Every frame sent before the stall arrives, each with its own image; after the read timeout the
    # reader reconnects and goes on with the new connection's frames.
    assert got[:12] == [(i, i) for i in range(12)]
    assert [s for _, s in got[12:]] == list(range(1000, 1012))
    assert source.reconnects == 1 and elapsed < 9

    with FaultyMjpegServer("stall", frames=12) as server:
        summary, lines = run(server.url, tmp_path / "run")
    assert summary["status"] == "done"
    indices = [r["frame_index"] for r in lines]
    assert indices == sorted(set(indices)) and 11 in indices  # the last frame before the stall is kept
    assert summary["frames"] == len(lines) == 24 - summary["dropped_frames"]


def test_a_stream_that_drops_mid_frame(difference_profile, quick_stream_timeouts, tmp_path):
    with FaultyMjpegServer("drop", frames=12) as server:
        source, got = read_all(server.url)
    before = [g for g in got if g[1] < 1000]
    after = [g for g in got if g[1] >= 1000]
    # All 12 whole frames before the drop, in order and each with its own image; the torn 13th is not
    # among the results (its stamp, 12, is missing); after the reconnect the new connection's frames.
    assert before == [(i, i) for i in range(12)]
    assert [s for _, s in after] == list(range(1000, 1012))
    assert [i for i, _ in after] == sorted(i for i, _ in after) and after[0][0] == 13
    assert source.skipped_frames == [12] and any("skipped frame 12" in w for w in source.warnings)
    assert source.reconnects == 1 and any("reconnecting" in w for w in source.warnings)

    with FaultyMjpegServer("drop", frames=12) as server:
        summary, lines = run(server.url, tmp_path / "run")
    assert summary["status"] == "done"
    indices = [r["frame_index"] for r in lines]
    assert indices == sorted(set(indices)) and 11 in indices and 12 not in indices
    assert summary["skipped_frames"] == [12]
