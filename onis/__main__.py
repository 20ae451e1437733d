"""``python -m onis ...`` == the ``onis`` command."""
import sys

from onis.cli import main

sys.exit(main())
