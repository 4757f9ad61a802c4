"""MkDocs hook: one reference page per stage module and a navigation built from the files present.

The stage pages are generated at build time from ``src/motionscope/stages/*.py`` (their content is the
module's docstrings, rendered by mkdocstrings), so a new stage gets its page without editing
``mkdocs.yml`` and a stage not written yet does not break the build. The guide pages written by hand
(``docs/*.md``) are put in the navigation when they exist, in :data:`GUIDES` order first.
"""

from __future__ import annotations

import ast
from pathlib import Path

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.structure.files import File, Files

#: Stages in pipeline order (thesis chapter 3, then the default profile's); others follow by name.
STAGE_ORDER = (
    "contrast",
    "edges",
    "surf",
    "keypoints",
    "camera",
    "flow",
    "outliers",
    "clustering",
    "colour",
    "scene",
    "cases",
    "recognition",
    "ego_motion",
    "motion_segmentation",
    "tracking",
)

#: Hand-written guides, in navigation order, when present.
GUIDES = ("default_profile.md", "thesis.md", "recognition.md", "evaluation.md")

#: Pages the navigation lists explicitly (everything else in docs/ goes under "Guides").
FIXED_PAGES = ("index.md", "api.md")


def _stages_dir(config: MkDocsConfig) -> Path:
    return Path(config.config_file_path).parent / "src" / "motionscope" / "stages"


def stage_modules(config: MkDocsConfig) -> list[str]:
    """Names of the stage modules found in the source tree, in :data:`STAGE_ORDER` then by name."""
    found = {p.stem for p in _stages_dir(config).glob("*.py") if not p.stem.startswith("_")}
    ordered = [name for name in STAGE_ORDER if name in found]
    return ordered + sorted(found - set(ordered))


def stage_page(name: str) -> str:
    return f"# `motionscope.stages.{name}`\n\n::: motionscope.stages.{name}\n"


def summary_line(path: Path) -> str:
    """First paragraph of a module's docstring on one line ("" when none or it does not parse yet)."""
    try:
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
    except (OSError, SyntaxError, ValueError):
        return ""
    return " ".join(doc.strip().split("\n\n")[0].split()) if doc and doc.strip() else ""


def stages_index(names: list[str], stages_dir: Path) -> str:
    lines = [
        "# Stages",
        "",
        "Each stage is a module of `motionscope.stages` that works on arrays and can be used on its own;",
        "the profiles chain them. One page per module, generated from its docstrings:",
        "",
    ]
    for name in names:
        summary = summary_line(stages_dir / f"{name}.py")
        lines.append(f"- [`{name}`]({name}.md)" + (f": {summary}" if summary else ""))
    return "\n".join(lines) + "\n"


def on_config(config: MkDocsConfig) -> MkDocsConfig:
    docs = Path(config.docs_dir)
    names = stage_modules(config)
    present = sorted(p.relative_to(docs).as_posix() for p in docs.glob("*.md"))
    guides = [g for g in GUIDES if g in present]
    guides += [p for p in present if p not in guides and p not in FIXED_PAGES]
    nav: list = [{"Home": "index.md"}, {"Python API": "api.md"}]
    nav.append({"Stages": ["stages/index.md", *(f"stages/{n}.md" for n in names)]})
    if guides:
        nav.append({"Guides": guides})
    config.nav = nav
    return config


def on_files(files: Files, config: MkDocsConfig) -> Files:
    names = stage_modules(config)
    files.append(File.generated(config, "stages/index.md", content=stages_index(names, _stages_dir(config))))
    for name in names:
        files.append(File.generated(config, f"stages/{name}.md", content=stage_page(name)))
    return files
