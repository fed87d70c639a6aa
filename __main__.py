"""`python -m motionnet demo | take | export | search | play`: the headless command line
(motionnet_addon/cli/main.py), with Blender as a Python module."""

from .motionnet_addon.cli.main import main

raise SystemExit(main())
