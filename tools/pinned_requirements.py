"""Print the pins of one supported Blender line, one per line, for the Makefile.

Why a script: pip cannot install a project's dependency list without building the project,
and this repository is a Blender extension, not an installable package. The pins live in
pyproject.toml (the development line) and in one lock file per Python
(`[tool.motionnet.blender]`); a line on another Python takes that Python's lock versions.

    python tools/pinned_requirements.py [--blender LINE] requirements   # pins, dev tools too
    python tools/pinned_requirements.py [--blender LINE] constraints    # its lock, less bpy
    python tools/pinned_requirements.py [--blender LINE] python         # its Python, e.g. 3.13
    python tools/pinned_requirements.py lines                           # the lines, newest first
    python tools/pinned_requirements.py models                          # model-only packages
"""

from __future__ import annotations

import argparse
import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def project() -> dict:
    """pyproject.toml, parsed."""
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def lines() -> list[dict]:
    """The supported Blender lines, newest (the development target) first."""
    return list(project()["tool"]["motionnet"]["blender"]["lines"])


def line(blender: str | None) -> dict:
    """One line by its Blender version ("5.0"); None is the development line."""
    known = lines()
    if blender is None:
        return known[0]
    for entry in known:
        if entry["blender"] == blender:
            return entry
    names = ", ".join(entry["blender"] for entry in known)
    raise SystemExit(f"pinned_requirements: no Blender line {blender!r} (known: {names})")


def _name(requirement: str) -> str:
    """The canonical name of a `name==version` line."""
    return re.sub(r"[-_.]+", "-", requirement.split("==", 1)[0].strip()).lower()


def lock(python: str) -> list[str]:
    """The `name==version` lines of that Python's lock file."""
    path = ROOT / project()["tool"]["motionnet"]["blender"]["locks"][python]
    return [text.strip() for text in path.read_text().splitlines()
            if text.strip() and not text.startswith("#")]


def requirements(entry: dict) -> list[str]:
    """The direct pins (run time and dev) for a line: its bpy, its Python's lock versions."""
    meta = project()["project"]
    pins = list(meta["dependencies"]) + list(meta["optional-dependencies"]["dev"])
    locked = {_name(text): text for text in lock(entry["python"])}
    chosen = []
    for text in pins:
        name = _name(text)
        if name == "bpy":
            chosen.append(f"bpy=={entry['bpy']}")
        else:
            chosen.append(locked.get(name, text))
    return chosen


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--blender", help="a line of [tool.motionnet.blender], e.g. 5.0")
    parser.add_argument("what", choices=("requirements", "constraints", "python", "lines",
                                         "models"))
    args = parser.parse_args()
    entry = line(args.blender)
    if args.what == "requirements":
        out = requirements(entry)
    elif args.what == "constraints":
        out = [text for text in lock(entry["python"]) if _name(text) != "bpy"]
    elif args.what == "python":
        out = [entry["python"]]
    elif args.what == "lines":
        out = [" ".join(item["blender"] for item in lines())]
    else:
        out = list(project()["tool"]["motionnet"]["model-packages"])
    sys.stdout.write("\n".join(out) + "\n")


if __name__ == "__main__":
    main()
