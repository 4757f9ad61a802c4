"""Drawing results on frames (the annotated video and the report's key frames)."""

from __future__ import annotations

import numpy as np

from motionscope.outputs.annotate import annotate_frame
from motionscope.results import CameraMotion, Detection, FrameResult


def _draw(box) -> np.ndarray:
    result = FrameResult(
        frame_index=0,
        frame_name="00000",
        width=640,
        height=360,
        camera=CameraMotion(shift=3.0, direction="left"),
        detections=[Detection(box=box, score=0.87, label="person", track_id=4)],
    )
    return annotate_frame(np.full((360, 640, 3), 90, np.uint8), result)


def test_a_label_at_the_top_of_the_frame_keeps_clear_of_the_header():
    # The header (white on black: grey pixels only) fills the top rows; a box touching y = 0 must put its
    # coloured label below them, not over them.
    thick = 2
    top = _draw((0.0, 0.0, 300.0, 300.0))
    band = top[thick + 2 : 18, thick + 2 : 300 - thick - 2].astype(int)
    coloured = np.abs(band[..., 0] - band[..., 2]) > 40  # label colour (60, 200, 255) vs white/black/grey
    assert not coloured.any(), np.argwhere(coloured)[:5]
    # ...and the label is still drawn: inside the box, just below the header.
    inside = top[18:45, thick + 2 : 300].astype(int)
    assert (np.abs(inside[..., 0] - inside[..., 2]) > 40).sum() > 50
    # A box lower down keeps its label above it.
    low = _draw((0.0, 200.0, 300.0, 300.0)).astype(int)
    assert (np.abs(low[180:198, 2:300, 0] - low[180:198, 2:300, 2]) > 40).sum() > 50
