"""Old module paths (before 0.2) kept working for one release.

0.2 moved the flat ``stages/`` and ``detectors/`` packages into one package per method (``motion/``,
``thesis/``, ``recognition/``). Each old module is a two-line file that calls :func:`alias_module`, which
puts the new module object itself under the old name in ``sys.modules``: the old and new paths are
one module, so ``monkeypatch.setattr`` and ``isinstance`` behave the same through either. The two
modules that were split in several (``stages.ego_motion``, ``stages.motion_segmentation``) are
re-export modules of their own instead.
"""

from __future__ import annotations

import importlib
import sys
import warnings

#: Old dotted path -> new dotted path.
MOVED: dict[str, str] = {
    "motionscope.stages.tracking": "motionscope.motion.tracking",
    "motionscope.stages.surf": "motionscope.thesis.surf",
    "motionscope.stages.keypoints": "motionscope.thesis.keypoints",
    "motionscope.stages.camera": "motionscope.thesis.camera",
    "motionscope.stages.flow": "motionscope.thesis.flow",
    "motionscope.stages.outliers": "motionscope.thesis.outliers",
    "motionscope.stages.clustering": "motionscope.thesis.clustering",
    "motionscope.stages.edges": "motionscope.thesis.edges",
    "motionscope.stages.contrast": "motionscope.contrast",
    "motionscope.stages.colour": "motionscope.recognition.colour",
    "motionscope.stages.scene": "motionscope.recognition.scene",
    "motionscope.stages.cases": "motionscope.recognition.cases",
    "motionscope.stages.learned": "motionscope.recognition.learned",
    "motionscope.stages.recognition": "motionscope.recognition.recogniser",
    "motionscope.detectors.base": "motionscope.detector",
    "motionscope.detectors.default": "motionscope.motion.detector",
    "motionscope.detectors.thesis": "motionscope.thesis.detector",
    "motionscope.outputs.figures": "motionscope.thesis.figures",
    "motionscope.outputs.recognition_figures": "motionscope.recognition.figures",
}


def alias_module(old: str) -> None:
    """Make the old module name ``old`` refer to the module it moved to, with a DeprecationWarning."""
    new = MOVED[old]
    warnings.warn(f"{old} moved to {new} in motionscope 0.2; the old path goes in 0.3", DeprecationWarning, 3)
    sys.modules[old] = importlib.import_module(new)
