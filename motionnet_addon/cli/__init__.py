"""The headless command line, `python -m motionnet demo | take | export | search | play`."""

MODULES = ()
