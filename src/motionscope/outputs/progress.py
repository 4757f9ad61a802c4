"""Progress reporting on stderr: a bar on a terminal, JSON lines for machines, or nothing."""

from __future__ import annotations

import json
import sys
import time

from ..errors import write_stderr


class Progress:
    """``mode`` is ``bar`` (only drawn when stderr is a terminal), ``json`` or ``quiet``.

    The bar's rate is frames done per second of wall-clock time since the start: decoding, the first
    frame's warm-up and writing files included. It is lower than the ``fps`` of ``summary.json``, which
    is 1000 / the median processing time of one frame (decoding and writing excluded).
    """

    def __init__(self, mode: str = "bar", total: int | None = None, label: str = "frames"):
        self.mode = mode if mode != "bar" or sys.stderr.isatty() else "quiet"
        self.total = total
        self.label = label
        self.count = 0
        self._t0 = time.perf_counter()
        self._last_draw = 0.0

    def update(self, frame_index: int, detections: int, ms: float) -> None:
        self.count += 1
        now = time.perf_counter()
        if self.mode == "json":
            event = {
                "event": "frame",
                "frame_index": frame_index,
                "done": self.count,
                "total": self.total,
                "detections": detections,
                "ms": round(ms, 2),
            }
            write_stderr(json.dumps(event) + "\n")
        elif self.mode == "bar" and (now - self._last_draw > 0.1 or self.count == self.total):
            self._last_draw = now
            rate = self.count / max(now - self._t0, 1e-9)
            if self.total:
                frac = min(1.0, self.count / self.total)
                bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
                text = f"\r[{bar}] {self.count}/{self.total} {self.label} {rate:5.1f}/s wall clock"
            else:
                text = f"\r{self.count} {self.label} {rate:5.1f}/s wall clock"
            write_stderr(text)

    def close(self, status: str = "done", error: str | None = None) -> None:
        if self.mode == "bar":
            write_stderr("\n")
        elif self.mode == "json":
            write_stderr(
                json.dumps({"event": "end", "status": status, "done": self.count, "error": error}) + "\n"
            )
