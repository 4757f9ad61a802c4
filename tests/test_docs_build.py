"""The documentation site builds with warnings as errors, with one page per stage module."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.skipif(
    any(
        importlib.util.find_spec(m) is None
        for m in ("mkdocs", "mkdocstrings", "mkdocstrings_handlers.python")
    ),
    reason='docs tools not installed (pip install -e ".[docs]": mkdocs, mkdocstrings[python])',
)


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> tuple[Path, subprocess.CompletedProcess]:
    out = tmp_path_factory.mktemp("site")
    proc = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(REPO / "mkdocs.yml"), "-d", str(out)],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=REPO,
    )
    return out, proc


def test_strict_build_has_no_warnings(site):
    _, proc = site
    warnings = [line for line in proc.stderr.splitlines() if line.startswith(("WARNING", "ERROR"))]
    assert proc.returncode == 0, "mkdocs build --strict failed:\n" + "\n".join(
        warnings or [proc.stderr[-3000:]]
    )


def test_every_stage_module_has_a_page(site):
    out, _ = site  # mkdocs writes the pages before a strict abort: their content is checked regardless
    for method in ("motion", "thesis", "recognition"):
        stages = sorted(
            p.stem for p in (REPO / "src/motionscope" / method).glob("*.py") if not p.stem.startswith("_")
        )
        assert stages, f"no step modules found in {method}/"
        for name in stages:
            page = out / method / name / "index.html"
            assert page.is_file(), f"no page for motionscope.{method}.{name}"
            assert f"motionscope.{method}.{name}" in page.read_text(encoding="utf-8")
    camera = (out / "thesis" / "camera" / "index.html").read_text(encoding="utf-8")
    assert "estimate_camera_shift" in camera  # rendered from the docstrings, not just a title


def test_api_and_guides_are_in_the_site(site):
    out, _ = site  # mkdocs writes the pages before a strict abort: their content is checked regardless
    api = (out / "api" / "index.html").read_text(encoding="utf-8")
    for name in ("detect", "read_results", "to_supervision", "from_dataframe", "mot_rows", "FrameResult"):
        assert name in api, f"{name} missing from the API page"
    for guide in ("evaluation", "thesis", "default_profile", "recognition"):
        if (REPO / "docs" / f"{guide}.md").is_file():
            assert (out / guide / "index.html").is_file(), f"docs/{guide}.md not built"
