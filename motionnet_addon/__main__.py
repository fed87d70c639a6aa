"""`python -m motionnet_addon demo | take | export` (see cli.py)."""

from .cli import main

raise SystemExit(main())
