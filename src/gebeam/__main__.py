"""``python -m gebeam``: the ``gebeam`` command (see :mod:`gebeam.cli`)."""

import sys

from .cli import main

sys.exit(main())
