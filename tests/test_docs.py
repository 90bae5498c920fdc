"""The Sphinx documentation's set-up (the build itself runs in .ci/run, warnings as errors): the API
pages cover every public module, found in the package, and the gallery runs existing examples."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import gebeam
from gebeam.examples import EXAMPLES

DOCS = Path(__file__).resolve().parents[1] / "docs"


def _conf():
    spec = importlib.util.spec_from_file_location("gebeam_docs_conf", DOCS / "conf.py")
    conf = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(conf)
    return conf


def test_api_pages_cover_every_public_module(tmp_path):
    conf = _conf()
    src = Path(gebeam.__file__).parent
    on_disk = set()
    for f in src.rglob("*.py"):
        rel = f.relative_to(src.parent).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
        if not any(p.startswith("_") for p in parts):
            on_disk.add(".".join(parts))
    on_disk -= conf.API_SKIP
    assert set(conf.api_modules()) == on_disk  # a new module gets its page without an edit
    written = conf.write_api_pages(tmp_path / "api")
    for name in written:
        assert f".. automodule:: {name}" in (tmp_path / "api" / f"{name}.rst").read_text()
    index = (tmp_path / "api" / "index.rst").read_text()
    assert all(f"   {name}\n" in index for name in written)


def test_gallery_runs_built_in_examples_shortened():
    scripts = sorted((DOCS / "gallery").glob("plot_*.py"))
    assert len(scripts) >= 4  # the seed's four problems at least
    for script in scripts:
        text = script.read_text()
        names = re.findall(r'run_cases\("(\w+)", \["analysis.t_end=([\d.]+)"\]\)', text)
        assert names, script.name  # a short variant (t_end given), so the build stays quick
        for name, _ in names:
            assert name in EXAMPLES
        assert "figures = " in text  # what the gallery's scraper shows
