"""Write the shipped model files from the Python builders: ``python -m gebeam.examples.generate``.

Each file is the builder's model written by :func:`gebeam.io.model_file.dumps_model`, headed by the
example's notes (its data, their sources and the project's choices) as TOML comments.
"""

from __future__ import annotations

import sys
from pathlib import Path

from .builders import BUILDERS, NOTES

__all__ = ["model_text", "main"]


def model_text(stem: str) -> str:
    """The model file text of the builder ``stem`` with its notes as a comment header."""
    from ..io.model_file import dumps_model

    model, analysis = BUILDERS[stem]()
    head = "".join(f"# {line}".rstrip() + "\n" for line in NOTES[stem].splitlines())
    return head + "#\n" + dumps_model(model, analysis)


def main(argv=None) -> int:
    out = Path(argv[0]) if argv else Path(__file__).resolve().parent
    for stem in BUILDERS:
        path = out / f"{stem}.toml"
        path.write_text(model_text(stem), encoding="utf-8")
        print(path)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main(sys.argv[1:]))
