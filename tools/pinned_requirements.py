"""Print the pinned requirements of pyproject.toml, one per line, for `make setup`.

Why a script: pip cannot install a project's dependency list without building the project,
and this repository is a Blender extension, not an installable package.
"""

import sys
import tomllib
from pathlib import Path


def main() -> None:
    project = tomllib.loads((Path(__file__).parent.parent / "pyproject.toml").read_text())
    which = sys.argv[1] if len(sys.argv) > 1 else "all"
    if which == "models":
        lines = project["tool"]["motionnet"]["model-packages"]
    else:
        lines = list(project["project"]["dependencies"])
        lines += project["project"]["optional-dependencies"]["dev"]
    print("\n".join(lines))


if __name__ == "__main__":
    main()
