"""The gallery's image scraper: a code block lists the files it wants shown (gebeam's PNG figures
and GIF animations, drawn on matplotlib's Agg canvas rather than through pyplot) in its variable
``figures``; they are copied next to the page and shown, then forgotten."""

import shutil
from pathlib import Path


def scrape(block, block_vars, gallery_conf):
    from sphinx_gallery.scrapers import figure_rst

    files = block_vars["example_globals"].pop("figures", None) or []
    names = []
    for src, dest in zip(files, block_vars["image_path_iterator"]):
        dest = Path(dest).with_suffix(Path(src).suffix)
        shutil.copyfile(src, dest)
        names.append(str(dest))
    return figure_rst(names, gallery_conf["src_dir"])
