"""MkDocs hook: one reference page per step module of each method package, and the navigation.

The pages are generated at build time from ``src/motionscope/<method>/*.py`` for the three method
packages (``motion``, ``thesis``, ``recognition``); their content is the module's docstrings, rendered by
mkdocstrings, so a new step gets its page without editing ``mkdocs.yml``. The guide pages written by
hand (``docs/*.md``) are put in the navigation when they exist, in :data:`GUIDES` order first.
"""

from __future__ import annotations

import ast
from pathlib import Path

from mkdocs.config.defaults import MkDocsConfig
from mkdocs.structure.files import File, Files

#: Method package -> (navigation title, modules in the order the method runs them; others follow by name).
METHODS: dict[str, tuple[str, tuple[str, ...]]] = {
    "motion": (
        "Default method (motion)",
        (
            "flow",
            "camera",
            "evidence",
            "regions",
            "refine",
            "tracking",
            "detector",
        ),
    ),
    "thesis": (
        "Thesis method (thesis)",
        ("edges", "surf", "keypoints", "camera", "flow", "outliers", "clustering", "detector", "figures"),
    ),
    "recognition": ("Recognition", ("colour", "scene", "cases", "learned", "recogniser", "figures")),
}

#: Ground-floor modules shared by the methods that get a page of their own.
GROUND_FLOOR = ("contrast", "detector", "geometry")  # results: on the API page

#: Hand-written guides, in navigation order, when present.
GUIDES = ("architecture.md", "default_profile.md", "thesis.md", "recognition.md", "evaluation.md")

#: Pages the navigation lists explicitly (everything else in docs/ goes under "Guides").
FIXED_PAGES = ("index.md", "api.md")


def _package_dir(config: MkDocsConfig) -> Path:
    return Path(config.config_file_path).parent / "src" / "motionscope"


def method_modules(config: MkDocsConfig, method: str) -> list[str]:
    """Names of the modules of one method package, in :data:`METHODS` order then by name."""
    found = {p.stem for p in (_package_dir(config) / method).glob("*.py") if not p.stem.startswith("_")}
    ordered = [name for name in METHODS[method][1] if name in found]
    return ordered + sorted(found - set(ordered))


def ground_modules(config: MkDocsConfig) -> list[str]:
    return [name for name in GROUND_FLOOR if (_package_dir(config) / f"{name}.py").is_file()]


def module_page(dotted: str) -> str:
    return f"# `{dotted}`\n\n::: {dotted}\n"


def summary_line(path: Path) -> str:
    """First paragraph of a module's docstring on one line ("" when none or it does not parse yet)."""
    try:
        doc = ast.get_docstring(ast.parse(path.read_text(encoding="utf-8")))
    except (OSError, SyntaxError, ValueError):
        return ""
    return " ".join(doc.strip().split("\n\n")[0].split()) if doc and doc.strip() else ""


def index_page(title: str, package: Path, dotted: str, names: list[str]) -> str:
    lines = [f"# {title}", "", summary_line(package / "__init__.py"), "", "One page per module:", ""]
    for name in names:
        summary = summary_line(package / f"{name}.py")
        lines.append(f"- [`{dotted}.{name}`]({name}.md)" + (f": {summary}" if summary else ""))
    return "\n".join(lines) + "\n"


def _sections(config: MkDocsConfig) -> list[tuple[str, str, list[str]]]:
    """(folder in the site, navigation title, module names) per section."""
    sections = [(method, METHODS[method][0], method_modules(config, method)) for method in METHODS]
    sections.append(("ground", "Ground floor", ground_modules(config)))
    return sections


def _dotted(folder: str, name: str) -> str:
    return f"motionscope.{name}" if folder == "ground" else f"motionscope.{folder}.{name}"


def on_config(config: MkDocsConfig) -> MkDocsConfig:
    docs = Path(config.docs_dir)
    present = sorted(p.relative_to(docs).as_posix() for p in docs.glob("*.md"))
    guides = [g for g in GUIDES if g in present]
    guides += [p for p in present if p not in guides and p not in FIXED_PAGES]
    nav: list = [{"Home": "index.md"}, {"Python API": "api.md"}]
    for folder, title, names in _sections(config):
        nav.append({title: [f"{folder}/index.md", *(f"{folder}/{n}.md" for n in names)]})
    if guides:
        nav.append({"Guides": guides})
    config.nav = nav
    return config


def on_files(files: Files, config: MkDocsConfig) -> Files:
    root = _package_dir(config)
    for folder, title, names in _sections(config):
        if folder == "ground":
            index = "# Ground floor\n\nSmall shared modules that every layer may import:\n\n" + "".join(
                f"- [`motionscope.{n}`]({n}.md): {summary_line(root / f'{n}.py')}\n" for n in names
            )
        else:
            index = index_page(title, root / folder, f"motionscope.{folder}", names)
        files.append(File.generated(config, f"{folder}/index.md", content=index))
        for name in names:
            files.append(
                File.generated(config, f"{folder}/{name}.md", content=module_page(_dotted(folder, name)))
            )
    return files
