"""Headless search: `python -m motionnet.physics.search SPEC [--archive DIR] [--workers N] ...`.

The command line itself is physics/search/cli.py, shared with `python -m motionnet
search`; this entry point keeps the archive beside the spec by default and draws no plot.
"""

from __future__ import annotations

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
