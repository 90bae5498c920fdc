"""Sphinx configuration: the API reference from the docstrings (autodoc + napoleon), the Markdown
docs (MyST) and a gallery that runs short variants of the seed's examples (sphinx-gallery).

Build: ``pip install 'gebeam[docs]' && python -m sphinx -W -b html docs docs/_build/html``
(``.ci/run`` does this, warnings as errors).

The API pages are written here at each build, one per public module that ``pkgutil`` finds in the
package: a new module (a sweep, a stability or a modal driver) gets its page without an edit.
``API_SKIP`` is the one place that leaves a module out.
"""

from __future__ import annotations

import pkgutil
import shutil
import sys
from pathlib import Path

import gebeam

HERE = Path(__file__).resolve().parent

project = "gebeam"
author = "the gebeam developers"
copyright = "gebeam developers, MIT licence"
version = release = gebeam.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "**.ipynb_checkpoints"]
root_doc = "index"
html_theme = "alabaster"
html_static_path: list[str] = []

# ----------------------------------------------------------------------------------------------
# API reference: one page per public module
# ----------------------------------------------------------------------------------------------
API_SKIP = {
    "gebeam.__main__",  # `python -m gebeam`: the command (gebeam.cli)
}
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
napoleon_numpy_docstring = True
napoleon_google_docstring = True


def api_modules() -> list[str]:
    """The package and its public modules (no part of the name starts with an underscore)."""
    names = ["gebeam"] + [m.name for m in pkgutil.walk_packages(gebeam.__path__, "gebeam.")]
    return [n for n in names if n not in API_SKIP and not any(p.startswith("_") for p in n.split("."))]


def write_api_pages(directory: Path = HERE / "api") -> list[str]:
    if directory.exists():
        shutil.rmtree(directory)
    directory.mkdir()
    modules = api_modules()
    for name in modules:
        title = f"``{name}``"
        # the package's page: its docstring; what it re-exports is documented where it is defined
        options = "   :no-members:\n" if name == "gebeam" else ""
        (directory / f"{name}.rst").write_text(f"{title}\n{'=' * len(title)}\n\n.. automodule:: {name}\n{options}")
    toc = "\n".join(f"   {name}" for name in modules)
    (directory / "index.rst").write_text(
        "API reference\n=============\n\n"
        "Every public module of the package, from its docstrings. The top-level ``gebeam`` namespace "
        "re-exports the model, analysis and result classes documented in their modules "
        "(``gebeam.model``, ``gebeam.analysis``, ``gebeam.results``, ...).\n\n"
        f".. toctree::\n   :maxdepth: 1\n\n{toc}\n")
    return modules


def setup(app):
    app.connect("builder-inited", lambda app: write_api_pages())

# ----------------------------------------------------------------------------------------------
# MyST: the Markdown docs as they are on GitHub
# ----------------------------------------------------------------------------------------------
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]

# ----------------------------------------------------------------------------------------------
# the gallery: docs/gallery/plot_*.py run at build time; their figures are gebeam's own PNG and
# GIF files (drawn on matplotlib's Agg canvas, not pyplot), shown by gallery_scraper.py
# ----------------------------------------------------------------------------------------------
sys.path.insert(0, str(HERE))

sphinx_gallery_conf = {
    "examples_dirs": "gallery",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "image_scrapers": ("gallery_scraper.scrape",),
    "download_all_examples": False,
    "abort_on_example_error": True,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
}
