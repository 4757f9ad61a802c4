"""Split in three in 0.2: :mod:`motionscope.motion.evidence`, :mod:`motionscope.motion.regions` and
:mod:`motionscope.motion.refine`.

This module (the 0.1 path) re-exports their names for one release, with a DeprecationWarning;
new code imports from the three modules.
"""

from __future__ import annotations

import warnings

from ..mask_edges import guided_filter
from ..motion.evidence import (
    EvidenceAccumulator,
    long_baseline_gate,
    motion_probability,
    photometric_support,
    residual_length,
    texture_confidence,
)
from ..motion.refine import (  # noqa: F401  (private helpers kept reachable under the old path)
    _colour_codes,
    _object_posterior,
    _soft_posterior,
    box_relative_levels,
    colour_blend,
    colour_refine,
    drop_weak_components,
    fill_holes,
    hug_score,
    upsample_threshold,
)
from ..motion.regions import Region, core_region, extract_regions, tighten_region

__all__ = [
    "EvidenceAccumulator",
    "Region",
    "box_relative_levels",
    "colour_blend",
    "colour_refine",
    "core_region",
    "drop_weak_components",
    "extract_regions",
    "fill_holes",
    "guided_filter",
    "hug_score",
    "long_baseline_gate",
    "motion_probability",
    "photometric_support",
    "residual_length",
    "texture_confidence",
    "tighten_region",
    "upsample_threshold",
]

warnings.warn(
    "motionscope.stages.motion_segmentation was split into motionscope.motion.evidence / regions / refine "
    "in 0.2; the old path goes in 0.3",
    DeprecationWarning,
    2,
)
