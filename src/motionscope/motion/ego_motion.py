"""Split in two in 0.2: :mod:`motionscope.motion.flow` (dense flow) and :mod:`motionscope.motion.camera`.

This module re-exports their names so ``motionscope.motion.ego_motion`` (and its old alias
``motionscope.stages.ego_motion``) keeps working; new code imports from the two modules.
"""

from __future__ import annotations

from .camera import (  # noqa: F401  (private helpers kept reachable under the old path)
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
from .flow import DIS_PRESETS, DenseFlow, FlowEngine, flow_consistency, pixel_grid, warp_by_flow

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
