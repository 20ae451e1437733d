"""``python -m onis.cli``: the ``onis`` command."""
import sys

from onis.cli import main

sys.exit(main())
