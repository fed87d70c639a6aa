"""The search command line, written once for `python -m motionnet.physics.search` and
`python -m motionnet search`, so the two cannot drift.

Both take the arguments of `add_arguments`, check every one before any rollout (output folders
included), print the same start line, progress line and summary, and end each error in one line
on stderr, `error: ...` naming the argument or file (`report_errors`): exit status 2 for an
argument that cannot be used, 1 for a run that failed, 130 when interrupted. An archive found
where the search writes is resumed (`--fresh` starts over). What the entry points may differ in
is passed in: where the archive goes by default, whether `--plot` can draw, and the folder the
workers add to their path. The other helpers here (file checks, `describe`, `ProgressLine`,
`OneLineParser`) are the add-on's command line's too.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, NoReturn, TextIO, cast

from ...node_tree.text import excerpt
from .job import SearchJob, SearchPaths

if TYPE_CHECKING:
    from .archive import RolloutRecord
    from .spec import SearchSpec

    Plotter = Callable[[Sequence[RolloutRecord], SearchSpec, Path], Path]

MAX_WORKERS = 256  # as the Search panel's Workers field
MAX_BUDGET = 1_000_000
INTERNAL = " (an internal error: --debug shows its traceback)"


class CommandLineError(Exception):
    """An error a command line reports on one line by itself."""


class UsageError(CommandLineError):
    """A command-line argument that cannot be used (exit status 2): names the argument."""


class CommandError(CommandLineError):
    """A command-line run that failed (exit status 1): names the file it was working on."""


def quoted_path(path: object) -> str:
    """A path as messages quote it: whole up to a few hundred characters (it says where)."""
    return excerpt(str(path), 300)


def whole(low: int, high: int, what: str) -> Callable[[str], int]:
    """An argparse type: a whole count from `low` to `high`, else the argument's error (a
    negative count of workers or budget was once taken as it was)."""

    def parse(text: str) -> int:
        try:
            value: int | None = int(text)
        except ValueError:
            value = None
        if value is None or not low <= value <= high:
            raise argparse.ArgumentTypeError(f"the number of {what} must be a whole number "
                                             f"from {low} to {high}, got {excerpt(text)}")
        return value

    parse.__name__ = what  # argparse names the type in its own messages
    return parse


class OneLineParser(argparse.ArgumentParser):
    """argparse whose usage errors are one line, `error: ...` (exit status 2), as the
    command's other errors are; --help still shows the usage."""

    def error(self, message: str) -> NoReturn:
        text = " ".join(message.split())
        self.exit(2, f"error: {text} (see {self.prog} --help)\n")


# -- checks before anything runs ---------------------------------------------------------------
def _absolute(path: Path) -> Path:
    return Path(os.path.abspath(path))


def _probe_folder(folder: Path, argument: str) -> None:
    """Make and remove a folder in `folder`: what a run will do there, tried before it runs
    (os.access says yes to root, also in /proc)."""
    try:
        os.rmdir(tempfile.mkdtemp(prefix=".motionnet-check-", dir=folder))
    except OSError as error:
        raise UsageError(f"argument {argument}: cannot write into {quoted_path(folder)}: "
                         f"{error.strerror or error}") from None


def check_output_folder(path: Path, argument: str) -> Path:
    """`path` made absolute, once it is sure a run can write there: an existing folder that
    takes files, or a new one whose nearest existing parent does. UsageError naming the
    argument otherwise; the check leaves nothing behind."""
    path = _absolute(path)
    try:
        base = path
        while not base.exists():
            base = base.parent
        if base == path and not path.is_dir():
            raise UsageError(f"argument {argument}: {quoted_path(path)} exists and is not a "
                             f"folder")
        if not base.is_dir():
            raise UsageError(f"argument {argument}: {quoted_path(base)} is not a folder")
    except OSError as error:
        raise UsageError(f"argument {argument}: {quoted_path(path)}: "
                         f"{error.strerror or error}") from None
    _probe_folder(base, argument)
    return path


def check_output_file(path: Path, argument: str, suffix: str = "",
                      make_folder: bool = False) -> Path:
    """`path` made absolute, once it is sure a file can be written there: not a folder (a
    save would put its temporary file beside it, in the parent), ending in `suffix` if one
    is given, in a folder that exists (or, with `make_folder`, can be made) and takes files."""
    path = _absolute(path)
    if path.is_dir():
        raise UsageError(f"argument {argument}: {quoted_path(path)} is a folder; give the "
                         f"file to write")
    if suffix and path.suffix.lower() != suffix:
        raise UsageError(f"argument {argument}: {excerpt(path.name)} must end in {suffix}")
    if make_folder:
        check_output_folder(path.parent, argument)
    elif not path.parent.is_dir():
        raise UsageError(f"argument {argument}: no folder {quoted_path(path.parent)} to "
                         f"write {excerpt(path.name)} into")
    else:
        _probe_folder(path.parent, argument)
    return path


def check_input_file(path: Path, argument: str, magic: tuple[bytes, ...] = (),
                     kind: str = "") -> Path:
    """`path`, once it is a file (given `magic`, one that starts with one of those bytes, a
    `kind` file): UsageError naming the argument otherwise."""
    try:
        if path.is_dir():
            raise UsageError(f"argument {argument}: {quoted_path(path)} is a folder, not a "
                             f"file")
        if not path.is_file():
            raise UsageError(f"argument {argument}: no file {quoted_path(path)}")
        if magic:
            with open(path, "rb") as stream:
                head = stream.read(max(len(m) for m in magic))
            if not head.startswith(magic):
                raise UsageError(f"argument {argument}: {quoted_path(path)} is not a "
                                 f"{kind} file")
    except OSError as error:
        raise UsageError(f"argument {argument}: {quoted_path(path)}: "
                         f"{error.strerror or error}") from None
    return path


# -- errors and progress -----------------------------------------------------------------------
def describe(error: BaseException) -> str:
    """An error's message on one line: an OSError's file and reason, others' own text."""
    if isinstance(error, OSError) and error.strerror:
        text = f"{error.filename}: {error.strerror}" if error.filename else error.strerror
    else:
        text = str(error) or type(error).__name__
    text = "; ".join(line.strip() for line in text.splitlines() if line.strip())
    return text if len(text) <= 2000 else text[:2000] + "..."


_ErrorTypes = tuple[type[BaseException], ...]


def known_errors() -> tuple[type[BaseException], ...]:
    """The errors that say what is wrong themselves: the pure packages' own, and OSError."""
    from ...node_tree.errors import NodeTreeError
    from ..errors import PhysicsError

    return (NodeTreeError, PhysicsError, CommandLineError, OSError)


def report_errors(run: Callable[[], int], *, debug: bool = False,
                  usage: tuple[type[BaseException], ...] = (),
                  known: tuple[type[BaseException], ...] = ()) -> int:
    """`run()`'s exit status, or an error's: one line on stderr, 2 for a UsageError (or one of
    `usage`), 130 for an interrupt, 1 for any other error (`known` ones and known_errors() say
    what is wrong; others are marked internal). With `debug` the traceback shows instead."""
    try:
        return run()
    # cast: mypy reads no exception classes in a tuple with a starred part
    except cast(_ErrorTypes, (UsageError, *usage)) as error:
        if debug:
            raise
        print(f"error: {describe(error)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        if debug:
            raise
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as error:  # noqa: BLE001 - a command line's top level: reported here
        if debug:
            raise
        said = isinstance(error, (*known_errors(), *known))
        print(f"error: {describe(error)}" + ("" if said else INTERNAL), file=sys.stderr)
        return 1


class ProgressLine:
    """One progress line: rewritten in place (\\r) on a terminal, one line per update otherwise
    (a log file or a pipe keeps every update)."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stdout
        self.tty = self.stream.isatty()
        self._width = 0

    def show(self, text: str) -> None:
        if self.tty:
            self.stream.write("\r" + text + " " * max(0, self._width - len(text)))
            self._width = len(text)
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty and self._width:
            self.stream.write("\n")
            self.stream.flush()
        self._width = 0


# -- the search command ------------------------------------------------------------------------
def add_arguments(parser: argparse.ArgumentParser, *, default_archive: str,
                  plots: bool) -> None:
    """The search's arguments; `default_archive` says where the archive goes without
    --archive, and `plots` whether this entry point can draw --plot."""
    parser.add_argument("spec", type=Path)
    parser.add_argument("--archive", type=Path, default=None, metavar="DIR",
                        help="the archive folder: archive.jsonl, parameterised.json and the "
                        f"plot go there, and an archive there is resumed (default: "
                        f"{default_archive})")
    parser.add_argument("--workers", type=whole(0, MAX_WORKERS, "workers"), default=None,
                        help=f"local worker processes, 1 to {MAX_WORKERS}; 0 or none given: "
                        f"one per CPU")
    parser.add_argument("--budget", type=whole(1, MAX_BUDGET, "budget"), default=None,
                        help="rollouts in all, archived ones included, at least 1 "
                        "(default: the spec's)")
    parser.add_argument("--scheduler", "--address", dest="scheduler", default=None,
                        metavar="ADDRESS", help="a Dask scheduler, e.g. tcp://host:8786")
    parser.add_argument("--fresh", action="store_true",
                        help="discard an archive where the search writes instead of resuming it")
    parser.add_argument("--resume", action="store_true",
                        help="resume the archive (what happens anyway unless --fresh)")
    if plots:
        parser.add_argument("--plot", type=Path, default=None, metavar="PNG",
                            help="where the archive plot goes (default: DIR/archive.png)")


def run(args: argparse.Namespace, *, default_paths: Callable[[Path], SearchPaths],
        plot: Plotter | None = None,
        known: tuple[type[BaseException], ...] = ()) -> int:
    """The search of `args.spec`, headless: 0 when it ran, 130 when interrupted (the archive
    keeps every finished rollout); UsageError for an argument that cannot be used, CommandError
    naming the spec, archive or scheduler for a failed run. `known` are the caller's own
    error classes that say what is wrong (a spec or a plot that failed with one is named)."""
    from ...node_tree.errors import FormatError
    from .spec import load_spec

    if args.fresh and args.resume:
        raise UsageError("arguments --fresh and --resume: choose one")
    spec_path = check_input_file(args.spec, "spec")
    folder = None if args.archive is None else check_output_folder(args.archive, "--archive")
    plot_path = getattr(args, "plot", None)
    if plot_path is not None:
        plot_path = check_output_file(plot_path, "--plot", suffix=".png", make_folder=True)
    try:
        spec = load_spec(spec_path)
    except (*known_errors(), *known) as error:
        raise CommandError(f"{spec_path}: {describe(error)}") from error
    paths = SearchPaths.in_folder(folder) if folder is not None else default_paths(spec_path)
    job = SearchJob(spec, paths, workers=args.workers, address=args.scheduler,
                    budget=args.budget, fresh=args.fresh)
    where = (f"scheduler {args.scheduler}" if args.scheduler
             else f"{args.workers or 'one per CPU'} worker processes")
    state = f"resuming {paths.archive}" if job.resumes else f"new archive {paths.archive}"
    print(f"search {spec_path}: budget {job.budget}, {where}; {state}", flush=True)
    line = ProgressLine()
    try:
        result = job.run(lambda progress: line.show(progress.line()))
    except KeyboardInterrupt:
        line.close()
        print(f"interrupted: {paths.archive} keeps every finished rollout; run the same "
              f"command to resume", file=sys.stderr)
        return 130
    except (FormatError, OSError, RuntimeError) as error:  # the archive, a worker, a cluster
        raise CommandError(f"{args.scheduler or paths.archive}: {describe(error)}") from error
    finally:
        line.close()
    written: Path | str = ""
    if plot is not None and result.records:
        try:
            written = plot(result.records, spec, plot_path or paths.plot)
        # only the figure failed (cast: see report_errors)
        except cast(_ErrorTypes, (ValueError, *known_errors(), *known)) as error:
            print(f"warning: the archive plot was not drawn: {describe(error)}",
                  file=sys.stderr)
    print("MotionNet search summary")
    for text in job.summary(written).lines():
        print(f"  {text}")
    sys.stdout.flush()
    return 0


def parser(prog: str = "python -m motionnet.physics.search") -> argparse.ArgumentParser:
    """The command line of `python -m motionnet.physics.search` (no Blender, so no plot)."""
    main_parser = OneLineParser(prog=prog, description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    main_parser.add_argument("--debug", action="store_true",
                             help="show an error's traceback instead of its one line")
    add_arguments(main_parser, default_archive="beside SPEC: SPEC.archive.jsonl and "
                  "SPEC.parameterised.json", plots=False)
    return main_parser


def main(argv: list[str] | None = None) -> int:
    """`python -m motionnet.physics.search`: the search with the archive beside the spec by
    default."""
    args = parser().parse_args(argv)
    return report_errors(lambda: run(args, default_paths=SearchPaths.beside_spec),
                         debug=args.debug)
