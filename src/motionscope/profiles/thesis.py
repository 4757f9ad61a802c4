"""The ``thesis`` profile: the thesis's Chapter 3 detection method (SURF keypoints, camera shift,
NCC flow at keypoints, rule-based outlier elimination, adaptive clustering)."""

from __future__ import annotations

from ..thesis.detector import ThesisDetector, ThesisSettings
from ._overrides import apply_overrides

DESCRIPTION = (
    "Thesis method (Ch. 3): auto contrast, SURF keypoints, camera shift from matched keypoints (RANSAC "
    "similarity), NCC flow at keypoints in a window around the camera prediction (flow_search=full for the "
    "thesis's whole-frame search), the thesis's elimination rules, adaptive radius clustering."
)


#: The settings dataclass: its fields are the keys ``--set`` accepts.
Settings = ThesisSettings


def build(overrides: dict[str, str]) -> ThesisDetector:
    """Build the thesis detector with ``--set key=value`` overrides applied (unknown keys are errors)."""
    return ThesisDetector(apply_overrides(ThesisSettings(), overrides))
