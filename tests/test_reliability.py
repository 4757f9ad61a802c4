"""Reliability: memory stays flat over a 20-minute stream; corrupt frames mid-video are skipped and reported."""

from __future__ import annotations

import importlib.util
import json
import time
from collections.abc import Iterator
from pathlib import Path

import cv2
import numpy as np
import pytest

from motionscope.outputs.writers import JsonlWriter
from motionscope.pipeline import OutputOptions, Pipeline, PipelineSettings, detect_to_folder
from motionscope.sources import FrameSource, SourceFrame, VideoFileSource, open_source
from motionscope.synthetic import make_sequence, write_video

STATUS = Path("/proc/self/status")
MIB = 1024 * 1024


def status_kib(field: str) -> int | None:
    """A ``VmRSS``/``VmHWM`` figure of this process in KiB, or None off Linux."""
    try:
        for line in STATUS.read_text().splitlines():
            if line.startswith(field + ":"):
                return int(line.split()[1])
    except OSError:
        return None
    return None


def reset_peak_rss() -> bool:
    """Reset VmHWM to the current RSS (Linux >= 4.0); False when the kernel does not allow it."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


class EndlessPan(FrameSource):
    """A long synthetic stream made on the fly: a textured background panning, one square moving.

    Nothing is stored per frame, so the source itself uses constant memory however long it runs. It
    samples this process's RSS every ``sample_every`` frames (``rss_kib``) and resets the peak once
    ``warmup`` frames have gone by (allocator pools, caches and JIT-style warm-up settle by then).
    """

    kind = "synthetic"

    def __init__(self, n_frames: int, size=(160, 120), fps=25.0, warmup=1000, sample_every=500):
        super().__init__()
        self.n_frames, self.size, self.fps = n_frames, size, fps
        self.warmup, self.sample_every = warmup, sample_every
        rng = np.random.default_rng(7)
        w, h = size
        noise = rng.integers(0, 256, (h + 64, 2 * w + 64), np.uint8)
        self.background = cv2.cvtColor(cv2.GaussianBlur(noise, (0, 0), 2.0), cv2.COLOR_GRAY2BGR)
        self.rss_kib: list[tuple[int, int]] = []  # (frame index, VmRSS)
        self.peak_reset = False
        self.rss_at_warmup: int | None = None
        self.on_sample = None  # called at each sample, before RSS is read

    def total_frames(self) -> int:
        return self.n_frames

    def _frames(self) -> Iterator[SourceFrame]:
        w, h = self.size
        for i in range(self.n_frames):
            x = i % (self.background.shape[1] - w)  # the camera pans 1 px/frame, wrapping around
            image = self.background[16 : 16 + h, x : x + w].copy()
            sx = 20 + (3 * i) % (w - 40)
            image[50:70, sx : sx + 20] = 250
            if i == self.warmup:
                if self.on_sample is not None:
                    self.on_sample()
                self.peak_reset = reset_peak_rss()
                self.rss_at_warmup = status_kib("VmRSS")
            if i % self.sample_every == 0:
                if self.on_sample is not None:
                    self.on_sample()
                self.rss_kib.append((i, status_kib("VmRSS") or 0))
            yield SourceFrame(index=i, name=f"{i:06d}", image=image)


def forget_calls(detectors: list) -> None:
    """The stand-in detector records every call for other tests; that list is not the pipeline's memory."""
    for det in detectors:
        det.calls.clear()


def assert_flat_memory(stream: EndlessPan, bound_mib: float) -> dict[str, float]:
    if stream.rss_at_warmup is None:
        pytest.skip("/proc/self/status not readable: RSS cannot be measured on this system")
    after = [rss for i, rss in stream.rss_kib if i > stream.warmup]
    growth = {"samples_mib": (max(after) - stream.rss_at_warmup) / 1024}
    if stream.peak_reset:
        growth["peak_mib"] = (status_kib("VmHWM") - stream.rss_at_warmup) / 1024
    for what, mib in growth.items():
        assert mib < bound_mib, (
            f"RSS grew by {mib:.2f} MiB ({what}) over the stream; samples {stream.rss_kib}"
        )
    return growth


def run_pipeline_and_writer(tmp_path: Path, stream: EndlessPan, settings: PipelineSettings) -> int:
    """Frames through Pipeline.run and the JSONL writer, as detect does, without detect's summary figures."""
    pipeline = Pipeline(settings)
    stream.on_sample = lambda: (
        forget_calls([pipeline.detector]) if hasattr(pipeline.detector, "calls") else None
    )
    writer = JsonlWriter(tmp_path / "detections.jsonl")
    frames = 0
    try:
        for step in pipeline.run(stream):
            writer.write(step.result)
            frames += 1
    finally:
        writer.close()
    return frames


def test_memory_stays_flat_over_a_20_minute_stream(tmp_path, difference_profile):
    # 20 minutes at 25 fps, 160x120, through the pipeline and the JSONL writer (stand-in detector).
    stream = EndlessPan(30_000)
    t0 = time.perf_counter()
    assert run_pipeline_and_writer(tmp_path, stream, PipelineSettings()) == 30_000
    growth = assert_flat_memory(stream, bound_mib=2)
    print(f"30000 frames in {time.perf_counter() - t0:.1f} s; RSS growth {growth}")


def test_detect_to_folder_memory_stays_flat(tmp_path, monkeypatch, difference_profile):
    # A short run first: the end-of-run path (summary, platform probe) allocates once, not per frame.
    warm = EndlessPan(50)
    monkeypatch.setattr("motionscope.pipeline.open_source", lambda spec, **kw: warm)
    detect_to_folder("synthetic:warm", tmp_path / "warm", PipelineSettings(), OutputOptions(progress="quiet"))
    stream = EndlessPan(8_000)
    stream.on_sample = lambda: forget_calls(difference_profile)
    monkeypatch.setattr("motionscope.pipeline.open_source", lambda spec, **kw: stream)
    summary = detect_to_folder(
        "synthetic:endless-pan", tmp_path, PipelineSettings(), OutputOptions(progress="quiet")
    )
    assert summary["frames"] == 8_000
    # 7000 frames after warm-up: unbounded timing lists would come to ~1.6 MiB; the bounded summary stays under.
    assert_flat_memory(stream, bound_mib=0.75)


@pytest.mark.slow
def test_memory_stays_flat_with_a_real_profile(tmp_path):
    from motionscope.profiles import PROFILES

    profile = next((p for p in ("default", "thesis") if importlib.util.find_spec(PROFILES[p])), None)
    if profile is None:
        pytest.skip("no real profile module is installed yet")
    stream = EndlessPan(30_000)
    t0 = time.perf_counter()
    assert (
        run_pipeline_and_writer(tmp_path, stream, PipelineSettings(profile=profile, recognise=False))
        == 30_000
    )
    growth = assert_flat_memory(stream, bound_mib=8)
    print(f"profile {profile}: 30000 frames in {time.perf_counter() - t0:.1f} s; RSS growth {growth}")


def corrupt_mjpeg_frames(path: Path, frames: list[int]) -> None:
    """Overwrite the JPEG bytes of ``frames`` in an MJPG AVI in place (same size: the index stays valid)."""
    data = bytearray(path.read_bytes())
    starts = [i for i in range(len(data) - 2) if data[i : i + 3] == b"\xff\xd8\xff"]
    rng = np.random.default_rng(0)
    for k in frames:
        begin, end = starts[k], starts[k + 1] - 16  # leave the next chunk's header alone
        data[begin:end] = rng.integers(0, 256, end - begin, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))


def test_a_frame_the_decoder_drops_without_a_word_is_said(tmp_path):
    # Bytes of one MJPG chunk's header damaged: FFmpeg drops that frame and every later one comes one
    # index early. Only the header's count tells; one frame short was let pass.
    path = tmp_path / "clip.avi"
    write_video(str(path), make_sequence(20, size=(160, 120), seed=1).frames)
    data = bytearray(path.read_bytes())
    third = len(data) // 3
    data[third : third + 3000] = np.random.default_rng(0).integers(0, 256, 3000, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))
    source = open_source(path)
    frames = [f.index for f in source]
    assert len(frames) == 19
    assert any("header says 20 frames" in w and "indices are off" in w for w in source.warnings)


@pytest.fixture
def corrupt_video(tmp_path) -> Path:
    path = tmp_path / "corrupt.avi"
    write_video(str(path), make_sequence(30, size=(160, 120), motion="pan", seed=4).frames)
    corrupt_mjpeg_frames(path, [10, 11, 12])
    return path


def test_corrupt_frames_at_the_start_of_a_range_are_not_the_videos_first(corrupt_video):
    # Frames 10-12 are damaged; with --start 10 the frames before were read fine: it said "could
    # not decode the first 3 frame(s)".
    source = open_source(corrupt_video, start=10)
    assert [f.index for f in source][:2] == [13, 14]
    assert any("skipped 3 undecodable frame(s) before frame 13" in w for w in source.warnings)
    assert not any("the first" in w for w in source.warnings)


def test_corrupt_frames_mid_video_are_skipped_and_reported(corrupt_video):
    source = open_source(corrupt_video)
    assert isinstance(source, VideoFileSource)
    indices = [f.index for f in source]
    assert indices == [i for i in range(30) if i not in (10, 11, 12)]
    assert source.skipped_frames == [10, 11, 12]
    assert any("skipped 3 undecodable frame(s) before frame 13" in w for w in source.warnings)


def test_a_run_over_a_video_with_corrupt_frames_completes(tmp_path, corrupt_video, difference_profile):
    out = tmp_path / "out"
    summary = detect_to_folder(str(corrupt_video), out, PipelineSettings(), OutputOptions(progress="quiet"))
    assert summary["status"] == "done" and summary["frames"] == 27
    assert summary["skipped_frames"] == [10, 11, 12]
    assert json.loads((out / "summary.json").read_text())["skipped_frames"] == [10, 11, 12]
    # The frame after the gap is paired with the last good one before it.
    assert difference_profile[0].calls[10] == (13, 9)
