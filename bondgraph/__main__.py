"""``python -m bondgraph``: the ``bg`` command (``bg`` is also a shell builtin)."""
import sys

from .cli import main

sys.exit(main())
