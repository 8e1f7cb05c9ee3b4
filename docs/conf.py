"""Sphinx configuration of qpik's reference: the README's sections as guide pages, the
public API from the docstrings (Google-style sections through napoleon, math in reST).

Built offline by ``make docs`` with ``-W``: no intersphinx, MathJax served from the
build itself.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import qpik

DOCS = Path(__file__).resolve().parent
README = DOCS.parent / "README.md"
GUIDE = DOCS / "guide"  # generated from the README at every build (git-ignored)


def _slug(title: str) -> str:
    return re.sub(r"[^a-z0-9]+", "-", title.lower()).strip("-")


def write_guide() -> None:
    """One page per ``## `` section of the README, each an include of that section's
    lines, so the README stays the only source of the text and a new or renamed section
    needs no change here."""
    lines = README.read_text(encoding="utf-8").splitlines()
    fence = False
    starts = []
    for i, line in enumerate(lines):
        if line.startswith("```"):
            fence = not fence
        elif not fence and line.startswith("## "):
            starts.append(i)
    shutil.rmtree(GUIDE, ignore_errors=True)
    GUIDE.mkdir()
    pages = []
    for start, end in zip(starts, [*starts[1:], len(lines)], strict=True):
        pages.append(_slug(lines[start][3:]))
        (GUIDE / f"{pages[-1]}.md").write_text(
            "```{include} ../../README.md\n"
            f":start-line: {start}\n:end-line: {end}\n:relative-images:\n```\n",
            encoding="utf-8",
        )
    # the pages in the README's order, for the index's toctree to include
    (GUIDE / "toctree.md").write_text(
        "```{toctree}\n:caption: Guide\n:maxdepth: 1\n\n" + "".join(f"guide/{p}\n" for p in pages) + "```\n",
        encoding="utf-8",
    )


write_guide()

project = "qpik"
author = "the qpik authors"
release = version = qpik.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "gallery", "guide/toctree.md"]

autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_typehints_description_target = "documented_params"
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_use_rtype = True  # a Returns type as "Return type", which autodoc then does not repeat
napoleon_attr_annotations = True
napoleon_use_ivar = True  # a class's attributes as one field list, not one entry each

myst_heading_anchors = 3
# a guide page is one of the README's "## " sections, so its title is an H2; and the README
# may link to files of the repository (examples/, benchmarks/) that the HTML does not hold
suppress_warnings = ["myst.header", "myst.xref_missing"]

html_theme = "furo"
html_title = f"qpik {release}"


def _skip_tuple_fields(app, what, name, obj, skip, options):
    """A named tuple's fields are in its Attributes list, not one "Alias for field" entry each."""
    doc = getattr(obj, "__doc__", None) or ""
    return True if doc.startswith("Alias for field number") else skip


def setup(app):
    app.connect("autodoc-skip-member", _skip_tuple_fields)
