"""Split in two in 0.2: :mod:`motionscope.motion.flow` (dense flow) and :mod:`motionscope.motion.camera`.

This module (the 0.1 path) re-exports their names for one release, with a DeprecationWarning;
new code imports from the two modules.
"""

from __future__ import annotations

import warnings

from ..motion.camera import (  # noqa: F401  (private helpers kept reachable under the old path)
    HOMOGRAPHY_METHODS,
    CameraFit,
    _is_sane,
    _project,
    _sample_grid,
    fit_camera_homography,
    fit_second_plane,
    grid_samples,
    is_identity,
    residual_flow,
    residual_flow_planes,
    scale_transform,
    summarise_transform,
)
from ..motion.flow import DIS_PRESETS, DenseFlow, FlowEngine, flow_consistency, pixel_grid, warp_by_flow

__all__ = [
    "DIS_PRESETS",
    "HOMOGRAPHY_METHODS",
    "CameraFit",
    "DenseFlow",
    "FlowEngine",
    "fit_camera_homography",
    "fit_second_plane",
    "flow_consistency",
    "grid_samples",
    "is_identity",
    "pixel_grid",
    "residual_flow",
    "residual_flow_planes",
    "scale_transform",
    "summarise_transform",
    "warp_by_flow",
]

warnings.warn(
    "motionscope.stages.ego_motion was split into motionscope.motion.flow / camera in 0.2; "
    "the old path goes in 0.3",
    DeprecationWarning,
    2,
)
