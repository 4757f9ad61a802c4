"""The package's import boundaries (written once, in pyproject.toml's [tool.importlinter]) hold.

Each method folder (motion, thesis, recognition) may import only the ground floor, and no lower layer may
import a higher one. The second and third tests plant a forbidden import in a copy of the package and
check that the contract catches it, so the first one can fail.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

pytest.importorskip("importlinter", reason="import-linter is not installed (pip install -e '.[dev]')")


def _lint(src_root: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(src_root)}
    code = (
        "import sys; from importlinter.cli import lint_imports; "
        f"sys.exit(lint_imports(config_filename={str(REPO / 'pyproject.toml')!r}, no_cache=True))"
    )
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120)


def _copy_with(tmp_path: Path, module: str, line: str) -> Path:
    root = tmp_path / "src"
    shutil.copytree(
        REPO / "src" / "motionscope", root / "motionscope", ignore=shutil.ignore_patterns("__pycache__")
    )
    target = root / "motionscope" / module
    target.write_text(target.read_text(encoding="utf-8") + f"\n{line}\n", encoding="utf-8")
    return root


def test_the_package_keeps_its_import_boundaries():
    proc = _lint(REPO / "src")
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-2000:]
    assert "BROKEN" not in proc.stdout


def test_a_method_importing_another_method_is_caught(tmp_path):
    root = _copy_with(tmp_path, "motion/tracking.py", "from ..thesis import clustering  # noqa")
    proc = _lint(root)
    assert proc.returncode != 0
    assert "motionscope.motion.tracking -> motionscope.thesis.clustering" in proc.stdout


def test_a_lower_layer_importing_a_higher_one_is_caught(tmp_path):
    root = _copy_with(tmp_path, "results.py", "from . import pipeline  # noqa")
    proc = _lint(root)
    assert proc.returncode != 0
    assert "motionscope.results -> motionscope.pipeline" in proc.stdout


@pytest.mark.parametrize("old", ["motionscope.stages.tracking", "motionscope.detectors.default"])
def test_old_module_paths_are_the_moved_modules(old):
    import importlib

    from motionscope._aliases import MOVED

    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match="moved to"):
        alias = importlib.import_module(old)
    assert alias is importlib.import_module(MOVED[old])


@pytest.mark.parametrize("old", ["motionscope.stages.motion_segmentation", "motionscope.stages.ego_motion"])
def test_split_old_modules_still_give_every_name_they_list(old):
    # These 0.1 paths re-export names from the modules they were split into: a name moved again (the
    # guided filter to motionscope.mask_edges) must still be reachable under the old path.
    import importlib

    sys.modules.pop(old, None)
    with pytest.warns(DeprecationWarning, match="0.3"):
        module = importlib.import_module(old)
    assert module.__all__ and all(hasattr(module, name) for name in module.__all__)
