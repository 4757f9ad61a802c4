"""Griffe extension: render the Sphinx roles used in our numpydoc docstrings as code and links.

The docstrings cross-reference with Sphinx roles (``:class:`~motionscope.results.FrameResult```,
``:func:`open_source```). mkdocstrings renders docstrings as Markdown, where such a role would show as
literal text; this extension rewrites each role, before parsing, into inline code wrapped in an
*optional* autorefs link: a link where the target is documented on the site, plain code otherwise
(so a reference to an undocumented object never fails a strict build).
"""

from __future__ import annotations

import html
import re
from typing import Any

import griffe

#: ``:role:`target``` or ``:role:`~target```, with an optional ``py:`` domain.
ROLE = re.compile(r":(?:py:)?(?:class|func|meth|mod|data|attr|exc|obj|const|type):`(~?)([^`]+)`")


def _qualify(target: str, obj: griffe.Object) -> str:
    """Full dotted path of ``target`` as seen from ``obj`` (unqualified names: ``obj``'s module)."""
    target = target.lstrip(".")
    if target.startswith("motionscope"):
        return target
    module = obj.module
    head = target.split(".", 1)[0]
    if head in module.members:
        return f"{module.path}.{target}"
    parent = obj if obj.is_class else obj.parent
    if parent is not None and parent.is_class and head in parent.members:
        return f"{parent.path}.{target}"
    return target


def rewrite_roles(text: str, obj: griffe.Object) -> str:
    """Replace every Sphinx role in ``text`` by ``<autoref optional><code>...</code></autoref>``."""

    def replace(match: re.Match[str]) -> str:
        short, target = match.group(1) == "~", match.group(2).strip()
        shown = target.rsplit(".", 1)[-1] if short else target
        identifier = html.escape(_qualify(target, obj), quote=True)
        return f'<autoref identifier="{identifier}" optional><code>{html.escape(shown)}</code></autoref>'

    return ROLE.sub(replace, text)


class SphinxRoles(griffe.Extension):
    """Rewrite Sphinx roles in every docstring as soon as its object is loaded."""

    def on_instance(self, *, node: Any, obj: griffe.Object, agent: Any, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = rewrite_roles(obj.docstring.value, obj)
