"""Headless search: `python -m physics.search SPEC [--resume] [--workers N] [--address A]`.

Prints a progress line per batch; Ctrl-C stops after whole rollouts, so `--resume` continues.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from node_tree.errors import FormatError

from .archive import ArchiveInUseError
from .sampler import Progress, run_search
from .spec import load_spec


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m physics.search", description=__doc__)
    parser.add_argument("spec", type=Path)
    parser.add_argument("--archive", type=Path, help="default: SPEC with .archive.jsonl")
    parser.add_argument("--export", type=Path, help="default: SPEC with .parameterised.json")
    parser.add_argument("--resume", action="store_true", help="continue an existing archive")
    parser.add_argument("--workers", type=int, help="local worker processes (default: CPUs)")
    parser.add_argument("--address", help="Dask scheduler address, e.g. tcp://host:8786")
    parser.add_argument("--budget", type=int, help="override the spec's rollout budget")
    args = parser.parse_args(argv)
    try:
        spec = load_spec(args.spec)
    except FormatError as error:
        print(f"{args.spec}: {error}", file=sys.stderr)
        return 2
    archive = args.archive or args.spec.with_suffix(".archive.jsonl")
    export = args.export or args.spec.with_suffix(".parameterised.json")

    def show(progress: Progress) -> None:
        print(progress.line(), flush=True)

    try:
        result = run_search(spec, archive, resume=args.resume, workers=args.workers,
                            address=args.address, budget=args.budget, progress=show)
    except FormatError as error:
        print(f"{archive}: {error}", file=sys.stderr)
        return 2
    except ArchiveInUseError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"interrupted; {archive} keeps every finished rollout (use --resume)",
              file=sys.stderr)
        return 130
    if result.successes():
        result.parameterised().save(export)
        print(f"archive {archive}; parameterised controller {export}")
    else:
        print(f"archive {archive}; no successes yet, nothing exported")
    return 0


if __name__ == "__main__":
    sys.exit(main())
