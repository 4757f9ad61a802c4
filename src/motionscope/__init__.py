"""motionscope: find and name moving objects in video shot by a moving camera.

``import motionscope as ms`` is cheap: every name below is imported on first use (PEP 562
``__getattr__``), so the package imports without OpenCV work and without loading every stage.

Main entry points
-----------------
- :func:`detect` (``ms.detect(source, profile="default", **options)``) yields
  :class:`FrameResult` objects lazily; :func:`read_results` reads a ``detections.jsonl``.
- :class:`Pipeline` / :class:`PipelineSettings` run a profile over frame sources;
  :func:`open_source` opens videos, folders, globs, cameras and streams.
- :mod:`motionscope.convert` turns results into supervision detections or pandas tables;
  :mod:`motionscope.outputs.export` writes MOTChallenge, COCO and CSV files.
- Each stage is a module of :mod:`motionscope.stages` usable on its own; its main functions are also
  available here (``ms.estimate_camera_shift``, ``ms.cluster_points``, ...).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

#: Public name -> module that defines it (imported on first access).
_LAZY: dict[str, str] = {
    # API
    "detect": "motionscope.api",
    "detect_with": "motionscope.api",
    "read_results": "motionscope.api",
    "ResultStream": "motionscope.api",
    "Pipeline": "motionscope.pipeline",
    "PipelineSettings": "motionscope.pipeline",
    "OutputOptions": "motionscope.pipeline",
    "detect_to_folder": "motionscope.pipeline",
    "open_source": "motionscope.sources",
    # results and errors
    "FrameResult": "motionscope.results",
    "Detection": "motionscope.results",
    "CameraMotion": "motionscope.results",
    "read_jsonl": "motionscope.results",
    "MotionscopeError": "motionscope.errors",
    "InputError": "motionscope.errors",
    "OptionError": "motionscope.errors",
    "OutputError": "motionscope.errors",
    # interop
    "to_supervision": "motionscope.convert",
    "from_supervision": "motionscope.convert",
    "to_dataframe": "motionscope.convert",
    "from_dataframe": "motionscope.convert",
    "export_results": "motionscope.outputs.export",
}

#: Main function(s) of each stage module, re-exported lazily. Kept out of ``__all__`` because a stage
#: still being written must not break ``from motionscope import *``.
_STAGE_EXPORTS: dict[str, str] = {
    "auto_contrast": "motionscope.stages.contrast",
    "edge_filter": "motionscope.stages.edges",
    "detect_surf": "motionscope.stages.surf",
    "describe_surf": "motionscope.stages.surf",
    "detect_keypoints": "motionscope.stages.keypoints",
    "describe_keypoints": "motionscope.stages.keypoints",
    "match_descriptors": "motionscope.stages.keypoints",
    "estimate_camera_shift": "motionscope.stages.camera",
    "keypoint_flow": "motionscope.stages.flow",
    "block_flow": "motionscope.stages.flow",
    "eliminate_outliers": "motionscope.stages.outliers",
    "cluster_points": "motionscope.stages.clustering",
    "load_colour_thresholds": "motionscope.stages.colour",
    "colour_masks": "motionscope.stages.colour",
    "recognise_scene": "motionscope.stages.scene",
    "load_case_base": "motionscope.stages.cases",
    "evaluate_cases": "motionscope.stages.cases",
    "Recogniser": "motionscope.stages.recognition",
    "fit_camera_homography": "motionscope.stages.ego_motion",
    "residual_flow": "motionscope.stages.ego_motion",
    "motion_probability": "motionscope.stages.motion_segmentation",
    "extract_regions": "motionscope.stages.motion_segmentation",
    "BoxTracker": "motionscope.stages.tracking",
}

#: Sub-packages reachable as attributes without an explicit import (``ms.stages.flow``).
_SUBMODULES = ("api", "convert", "stages", "results", "errors", "pipeline", "sources", "outputs")

__all__ = ["__version__", *_LAZY, *_SUBMODULES]


def __getattr__(name: str) -> Any:
    """Import public names on first use (PEP 562), so ``import motionscope`` stays cheap."""
    if name in _SUBMODULES:
        return importlib.import_module(f"{__name__}.{name}")
    module_name = _LAZY.get(name) or _STAGE_EXPORTS.get(name)
    if module_name is None:
        raise AttributeError(f"module 'motionscope' has no attribute {name!r}")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        # AttributeError keeps hasattr()/dir() tools working; the cause says what is missing.
        raise AttributeError(
            f"motionscope.{name} is unavailable: cannot import {module_name} ({exc})"
        ) from exc
    try:
        value = getattr(module, name)
    except AttributeError:
        raise AttributeError(f"motionscope.{name} is unavailable: {module_name} does not define it") from None
    globals()[name] = value  # cache: later look-ups skip __getattr__
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__) | set(_STAGE_EXPORTS))
