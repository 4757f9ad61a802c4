"""motionscope: find and name moving objects in video shot by a moving camera.

``import motionscope as ms`` is cheap: every name below is imported on first use (PEP 562
``__getattr__``), so the package imports without OpenCV work and without loading every stage.

Main entry points
-----------------
- :func:`detect` (``ms.detect(source, profile="default", **options)``) yields
  :class:`FrameResult` objects lazily; :func:`read_results` reads a ``detections.jsonl``.
- :class:`Engine` / :class:`EngineSettings` run a profile over frame sources and yield results;
  writers are sinks attached to it (:mod:`motionscope.outputs.sinks`); :func:`open_source` opens
  videos, folders, globs, cameras and streams. ``Pipeline``/``PipelineSettings`` are the pre-0.2 names.
- :mod:`motionscope.convert` turns results into supervision detections or pandas tables;
  :mod:`motionscope.outputs.export` writes MOTChallenge, COCO and CSV files.
- One package per method: :mod:`motionscope.motion` (the ``default`` profile's dense-motion method),
  :mod:`motionscope.thesis` (the thesis's keypoint method) and :mod:`motionscope.recognition` (what and
  where). Each step is usable on its own; the main functions are also available here
  (``ms.estimate_camera_shift``, ``ms.cluster_points``, ...).
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.2.0"

#: Public name -> module that defines it (imported on first access).
_LAZY: dict[str, str] = {
    # API
    "detect": "motionscope.api",
    "detect_with": "motionscope.api",
    "read_results": "motionscope.api",
    "ResultStream": "motionscope.api",
    "Engine": "motionscope.engine",
    "EngineSettings": "motionscope.engine",
    "Pipeline": "motionscope.pipeline",
    "PipelineSettings": "motionscope.pipeline",
    "OutputOptions": "motionscope.pipeline",
    "detect_to_folder": "motionscope.pipeline",
    "open_source": "motionscope.sources",
    # results and errors
    "FrameResult": "motionscope.results",
    "Detection": "motionscope.results",
    "Scene": "motionscope.results",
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
    "auto_contrast": "motionscope.contrast",
    "edge_filter": "motionscope.thesis.edges",
    "detect_surf": "motionscope.thesis.surf",
    "describe_surf": "motionscope.thesis.surf",
    "detect_keypoints": "motionscope.thesis.keypoints",
    "describe_keypoints": "motionscope.thesis.keypoints",
    "match_descriptors": "motionscope.thesis.keypoints",
    "estimate_camera_shift": "motionscope.thesis.camera",
    "keypoint_flow": "motionscope.thesis.flow",
    "block_flow": "motionscope.thesis.flow",
    "eliminate_outliers": "motionscope.thesis.outliers",
    "cluster_points": "motionscope.thesis.clustering",
    "load_colour_thresholds": "motionscope.recognition.colour",
    "colour_masks": "motionscope.recognition.colour",
    "recognise_scene": "motionscope.recognition.scene",
    "load_case_base": "motionscope.recognition.cases",
    "evaluate_cases": "motionscope.recognition.cases",
    "Recogniser": "motionscope.recognition.recogniser",
    "fit_camera_homography": "motionscope.motion.camera",
    "residual_flow": "motionscope.motion.camera",
    "motion_probability": "motionscope.motion.evidence",
    "extract_regions": "motionscope.motion.regions",
    "BoxTracker": "motionscope.motion.tracking",
}

#: Sub-packages reachable as attributes without an explicit import (``ms.thesis``; ``stages`` is the
#: pre-0.2 alias package).
_SUBMODULES = (
    "api",
    "convert",
    "motion",
    "thesis",
    "recognition",
    "stages",
    "results",
    "errors",
    "engine",
    "pipeline",
    "sources",
    "outputs",
)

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
