"""The headless command line: `python -m motionnet demo | take | export | search | play`.

demo    a new scene with the humanoid under the best shipped controller (the walk), pushed
        back once, for 10 s, baked as a take, a short clip rendered with Cycles (PNG frames
        and an MP4, the camera following the walker), the .blend and the controller JSON
        saved, and a summary printed.
take    the same for a given controller file, length, pushes and frame rate.
export  a controller tree of a .blend file as JSON.
search  the sampling search of a spec (thesis 4.2) in worker processes or on a Dask cluster,
        resuming the archive in its folder, with a progress line, the archive plot and a
        summary: physics/search/cli.py's command line (`python -m motionnet.physics.search` is the
        same), with the cache folder as the default archive folder.
play    a take of a parameterised controller (a search's export) for an objective, with the
        achieved descriptor printed beside the asked one.

Everything goes through the add-on's own classes (runner, baker, conversion), as the
operators do; bpy runs as a Python module here.

Every error is one line on stderr, `error: ...`, naming the argument or file; the exit status
is 2 for an argument that cannot be used (checked before anything is simulated, output folders
included) and 1 for a run that failed. `--debug` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import re
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, cast

import bpy

from ...handnet.errors import HandNetError
from ...node_tree.errors import NodeTreeError
from ...node_tree.json_format import save
from ...node_tree.text import excerpt
from ...physics.errors import PhysicsError
from ...physics.search import ParameterisedController
from ...physics.search import cli as search_cli
from ...physics.search.cli import (
    CommandError,
    OneLineParser,
    UsageError,
    check_input_file,
    check_output_file,
    check_output_folder,
    describe,
    report_errors,
)
from ...physics.search.job import SearchPaths
from ...physics.search.spec import DESCRIPTOR_PREFIXES
from ...robot.errors import RobotError
from .. import loader, register
from ..character.operators import add_humanoid
from ..character.scene_setup import follow_character
from ..errors import MotionNetError, blender_error_text
from ..io.operators import export_tree, import_controller
from ..nodes.fcurves import scene_fps
from ..search.play import parse_objective, played_graph
from ..search.plot import archive_plot
from ..search.props import default_folder

if TYPE_CHECKING:
    from ..simulation.runner import SimulationRunner

CONTROLLERS = loader.EXTENSION_ROOT / "controllers"
BEST_CONTROLLER = CONTROLLERS / "walk.json"  # ~1.08 m/s after a 0.7 s start-up
DEMO_SECONDS = 10.0
# N at the torso for 0.2 s, against the direction of travel. The walk's bench figures are
# ~200 N forward, ~590 N backward and ~120 N sideways (controllers/README.md), but what it takes
# depends on the gait phase; this push keeps it walking (8.8 m in the demo's 10 s).
DEMO_PUSH_FORCE = 120.0
DEMO_PUSH_START = 5.0
PUSH_PATTERN = re.compile(r"(?P<body>[^:]+):(?P<force>[^@]+)@(?P<start>[^+]+)\+(?P<duration>.+)")
# What a take's numbers may be: at least one animation frame, at most an hour (a longer bake is
# a typo, and would run for hours); a push of at most 100 kN (the humanoid weighs 0.7 kN).
MIN_SECONDS = 1.0 / 60.0
MAX_SECONDS = 3600.0
MAX_PUSH_FORCE = 1e5
# the first bytes of a .blend: plain, gzip- and zstd-compressed
BLEND_MAGIC = (b"BLENDER", b"\x1f\x8b", b"\x28\xb5\x2f\xfd")


def _excerpt(value: object) -> str:
    return excerpt(value)


def _finite(text: str, what: str, low: float, high: float, low_open: bool = False) -> float:
    """A number from the command line, finite and within [low, high] (low excluded when
    `low_open`); ArgumentTypeError naming `what` otherwise (argparse adds the argument)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    inside = (low < value if low_open else low <= value) and value <= high
    if not (math.isfinite(value) and inside):
        bound = f"more than {low:g}" if low_open else f"at least {low:g}"
        raise argparse.ArgumentTypeError(f"{what} must be a number {bound} and at most "
                                          f"{high:g}, got {_excerpt(text)}")
    return value


def _seconds(text: str) -> float:
    """A take length: one frame (1/60 s) to MAX_SECONDS."""
    return _finite(text, "the take length (s)", MIN_SECONDS, MAX_SECONDS)


# the NTSC rates as written, and how Blender keeps them (fps, fps_base)
NTSC_RATES = {"23.976": (24, 1.001), "29.97": (30, 1.001), "59.94": (60, 1.001)}
MAX_FPS = 1000


def _fps(text: str) -> tuple[int, float]:
    """A scene frame rate as Blender keeps it, (fps, fps_base): a whole number of frames a
    second, or one of the NTSC rates 23.976, 29.97, 59.94."""
    if text.strip() in NTSC_RATES:
        return NTSC_RATES[text.strip()]
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= MAX_FPS:
        raise argparse.ArgumentTypeError(f"the frame rate must be a whole number of frames a "
                                          f"second from 1 to {MAX_FPS}, or one of "
                                          f"{', '.join(NTSC_RATES)}; got {_excerpt(text)}")
    return value, 1.0


@dataclass(frozen=True)
class PushSpec:
    """A scheduled push: world force (N) on a body from `start` for `duration` seconds."""

    body: str
    force: tuple[float, float, float]
    start: float
    duration: float

    @classmethod
    def parse(cls, text: str) -> PushSpec:
        """"torso:100,0,0@2+0.2" -> 100 N along x at the torso from 2 s for 0.2 s.

        Every number must be finite and in range (a NaN start would never push): argparse's
        error names the part that is not."""
        match = PUSH_PATTERN.fullmatch(text.strip())
        parts = match["force"].split(",") if match is not None else []
        if match is None or len(parts) != 3 or not match["body"].strip():
            raise argparse.ArgumentTypeError(
                f"push {_excerpt(text)}: expected BODY:FX,FY,FZ@START+DURATION, e.g. "
                f"torso:100,0,0@2+0.2")
        try:
            # three components: `parts` has three, checked above
            force = cast(tuple[float, float, float],
                         tuple(_finite(v, "each force component (N)", -MAX_PUSH_FORCE,
                                       MAX_PUSH_FORCE) for v in parts))
            start = _finite(match["start"], "START (s)", 0.0, MAX_SECONDS)
            duration = _finite(match["duration"], "DURATION (s)", 0.0, MAX_SECONDS,
                               low_open=True)
        except argparse.ArgumentTypeError as error:
            raise argparse.ArgumentTypeError(f"push {_excerpt(text)}: {error}") from None
        return cls(match["body"].strip(), force, start, duration)

    def label(self) -> str:
        """The push as it is written on the command line."""
        force = ",".join(f"{f:g}" for f in self.force)
        return f"{self.body}:{force}@{self.start:g}+{self.duration:g}"

    def describe(self) -> str:
        """"120 N backward (-120,0,0) at torso, 6.00-6.20 s": a push as the summary says it."""
        magnitude = sum(f * f for f in self.force) ** 0.5
        axis = max(range(3), key=lambda i: abs(self.force[i]))
        names = (("forward", "backward"), ("left", "right"), ("up", "down"))
        direction = names[axis][self.force[axis] < 0] if magnitude else "zero"
        components = ",".join(f"{f:g}" for f in self.force)
        return (f"{magnitude:.0f} N {direction} ({components}) at {self.body}, "
                f"{self.start:.2f}-{self.start + self.duration:.2f} s")


DEMO_PUSHES = (PushSpec("torso", (-DEMO_PUSH_FORCE, 0.0, 0.0), DEMO_PUSH_START, 0.2),)
DEMO_FRAMES = "121:360:3"  # 4 s of walking at 20 fps, the push (frame 301) near the end


def _bpy() -> ModuleType:
    if not hasattr(bpy.types.Scene, "motionnet"):
        register()
    return bpy


def new_take_scene(controller: Path, fps: tuple[int, float] = (60, 1.0)) -> bpy.types.Scene:
    """An empty file, a new scene at `fps` ((fps, fps_base), as Blender keeps it) with the
    humanoid, and the controller as its tree, its curves keyed in that scene's frames."""
    bpy = _bpy()

    bpy.ops.wm.read_homefile(use_empty=True)
    obj = add_humanoid(bpy.context, new_scene=True, fps=fps)
    scene = obj.users_scene[0]
    scene.motionnet.tree = import_controller(str(controller), scene_fps(scene))
    return scene


def bake(scene: bpy.types.Scene, seconds: float, pushes: Sequence[PushSpec],
         observe: Callable[[SimulationRunner], object] | None = None) -> dict:
    """Simulate and bake `seconds` from frame 1 with `pushes`; returns the summary.

    `observe(runner)` is called before the first tick and after every tick (it measures)."""
    Push = loader.load('physics.simulation').Push
    PushError = loader.load('motionnet_addon.simulation.runner').PushError
    SimulationRunner = loader.load('motionnet_addon.simulation.runner').SimulationRunner
    TakeBaker = loader.load('motionnet_addon.takes.bake').TakeBaker

    fps = scene_fps(scene)
    scene.frame_start, scene.frame_end = 1, 1 + int(round(seconds * fps))
    runner = SimulationRunner.from_scene(scene, write_pose=False)  # and the scene's keyed pushes
    try:  # before the first tick: a push on no body is the argument's error
        runner.schedule_pushes([(f"argument --push: {push.label()}",
                                 Push(push.body, push.force, push.start, push.duration))
                                for push in pushes])
    except PushError as error:
        raise UsageError(str(error)) from None
    started = time.perf_counter()
    baker = TakeBaker(runner, scene.motionnet.character, scene.frame_start, scene.frame_end,
                      fps)
    if observe is not None:
        observe(runner)
    while True:
        before = baker.done
        done = baker.step(60 if observe is None else 1)
        if observe is not None and baker.done > before:
            observe(runner)
        if done:
            break
    simulated = time.perf_counter() - started
    started = time.perf_counter()
    track = baker.finish()
    written = time.perf_counter() - started
    runner.finish()
    return {"take": track.name, "simulated_s": runner.time, "distance_m": runner.distance(),
            "falls": runner.falls, "error": runner.error, "wall_s": simulated,
            "bake_write_s": written, "pushes": len(pushes), "push_list": tuple(pushes)}


def render_clip(scene: bpy.types.Scene, folder: Path, frames: range,
                size: tuple[int, int] = (320, 180), samples: int = 8) -> dict:
    """PNG frames of the take with Cycles, then an MP4 of them through the sequencer.

    The camera follows the character's pelvis over the ground, so a walk stays framed."""
    bpy = _bpy()

    folder.mkdir(parents=True, exist_ok=True)
    if scene.motionnet.character is not None:
        follow_character(scene, scene.motionnet.character)
    render = scene.render
    render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.use_denoising = False
    render.resolution_x, render.resolution_y = size
    render.resolution_percentage = 100
    render.image_settings.media_type = "IMAGE"
    render.image_settings.file_format = "PNG"
    render.filepath = str(folder / "frame_")
    take_range = scene.frame_start, scene.frame_end, scene.frame_step
    scene.frame_start, scene.frame_end, scene.frame_step = frames.start, frames.stop - 1, \
        frames.step
    try:
        bpy.ops.render.render(animation=True, scene=scene.name)
    finally:
        scene.frame_start, scene.frame_end, scene.frame_step = take_range
    pngs = sorted(p for p in folder.glob("frame_*.png"))
    result = {"frames": len(pngs), "png_folder": str(folder), "mp4": ""}
    video = _encode_mp4(pngs, folder / "clip.mp4", scene.render.fps / frames.step, size)
    if video:
        result["mp4"] = video
    return result


def _encode_mp4(pngs: Sequence[Path], target: Path, fps: float, size: tuple[int, int]) -> str:
    """An H.264 MP4 of the PNG frames, or "" when this Blender has no FFmpeg output."""
    bpy = _bpy()
    formats = bpy.types.ImageFormatSettings.bl_rna.properties["file_format"].enum_items
    if not pngs or "FFMPEG" not in formats.keys():
        return ""
    clip = bpy.data.scenes.new("MotionNet clip")
    try:
        editor = clip.sequence_editor_create()
        strip = editor.strips.new_image("frames", str(pngs[0]), 1, 1)
        for png in pngs[1:]:
            strip.elements.append(png.name)
        clip.frame_start, clip.frame_end = 1, len(pngs)
        clip.render.fps, clip.render.fps_base = max(1, round(fps)), 1.0
        clip.render.resolution_x, clip.render.resolution_y = size
        settings = clip.render.image_settings
        if "media_type" in settings.bl_rna.properties:
            settings.media_type = "VIDEO"
        settings.file_format = "FFMPEG"
        clip.render.ffmpeg.format = "MPEG4"
        clip.render.ffmpeg.codec = "H264"
        clip.render.filepath = str(target)
        bpy.ops.render.render(animation=True, scene=clip.name)
    finally:
        bpy.data.scenes.remove(clip)
    return str(target) if target.exists() else ""


def save_outputs(scene: bpy.types.Scene, out: Path, stem: str) -> dict:
    """The take's .blend and controller JSON in `out` (made if need be)."""
    bpy = _bpy()

    out.mkdir(parents=True, exist_ok=True)
    scene.frame_set(scene.frame_start)
    controller = out / f"{stem}.json"
    export_tree(scene.motionnet.tree, str(controller), scene_fps(scene))
    blend = out / f"{stem}.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), check_existing=False)
    return {"blend": str(blend), "controller": str(controller)}


def print_summary(summary: dict) -> None:
    print("MotionNet summary")
    if "source" in summary:
        print(f"  loaded:         {summary['source']}")
    count = summary["pushes"]
    print(f"  take:           {summary['take']} ({count} push{'' if count == 1 else 'es'})")
    for push in summary.get("push_list", ()):
        print(f"  push:           {push.describe()}")
    print(f"  simulated time: {summary['simulated_s']:.2f} s "
          f"(in {summary['wall_s']:.1f} s, {summary['simulated_s'] / summary['wall_s']:.1f}x "
          f"real time; keys written in {summary['bake_write_s'] * 1000:.0f} ms)")
    print(f"  distance:       {summary['distance_m']:.3f} m (centre of mass over the ground)")
    print(f"  falls:          {summary['falls']}")
    if summary.get("error"):
        print(f"  STOPPED:        {summary['error']}")
    for key in ("frames", "mp4", "png_folder", "blend", "controller"):
        if key in summary:
            value = summary[key]
            if key == "mp4" and not value:
                value = "not written: this Blender has no FFmpeg video output"
            print(f"  {key + ':':15s} {value}")


def demo(out: Path, clip_frames: range) -> dict:
    """The walk, pushed back once (see DEMO_PUSH_FORCE for why only backward), baked, and
    rendered with the camera following it."""
    scene = new_take_scene(BEST_CONTROLLER)
    summary = {"source": f"{BEST_CONTROLLER.name} (the walk)"}
    summary.update(bake(scene, DEMO_SECONDS, DEMO_PUSHES))
    summary.update(render_clip(scene, out / "frames", clip_frames))
    summary.update(save_outputs(scene, out, "demo"))
    return summary


def _export(blend: Path, target: Path, tree_name: str | None) -> str:
    """Write the named tree (or the first scene's controller) of `blend` to `target`."""
    bpy = _bpy()

    try:
        bpy.ops.wm.open_mainfile(filepath=str(blend))
    except RuntimeError as error:
        raise CommandError(f"{blend}: Blender cannot open it: "
                           f"{blender_error_text(error)}") from None
    if tree_name:
        tree = bpy.data.node_groups.get(tree_name)
    else:
        tree = next((s.motionnet.tree for s in bpy.data.scenes if s.motionnet.tree), None)
    if tree is None or tree.bl_idname != "MotionNetTree":
        raise CommandError(f"{blend}: no MotionNet controller tree"
                           + (f" named {_excerpt(tree_name)}" if tree_name else ""))
    with about(blend):
        export_tree(tree, str(target))
    return tree.name


# -- checks before anything runs (the file checks are the search command line's) -------------
def check_pushes(pushes: Iterable[PushSpec], seconds: float) -> None:
    """A push that starts after the take ends would never push: the argument's error."""
    for push in pushes:
        if push.start >= seconds:
            raise UsageError(f"argument --push: {push.label()} starts at {push.start:g} s, "
                             f"not within the {seconds:g} s take")


# -- errors ------------------------------------------------------------------------------------
def typed_errors() -> tuple[type[BaseException], ...]:
    """The project's own error classes, and OSError: they say what is wrong themselves."""

    return (NodeTreeError, PhysicsError, RobotError, HandNetError, MotionNetError, OSError)


@contextlib.contextmanager
def about(where: object, also: tuple[type[BaseException], ...] = ()) -> Iterator[None]:
    """Name the file a typed error (or one of `also`) was about: CommandError "<where>: ..."
    (a UsageError already names its argument and passes)."""
    try:
        yield
    except UsageError:
        raise
    except (*typed_errors(), *also) as error:
        raise CommandError(f"{where}: {describe(error)}") from error


def search(args: argparse.Namespace) -> int:
    """The search of a spec, headless: physics/search/cli.py's, with the Blender side's
    default folder (the cache folder), plot and worker path."""

    return search_cli.run(args, default_paths=lambda spec: SearchPaths.in_folder(
        default_folder(spec)), plot=archive_plot,
        known=typed_errors())


class DescriptorMeter:
    """The search's objective descriptors measured on a take, by physics.search.rollout's
    rules: a body's height above where it started (its maximum and its final value), or a
    Result node's value at the end."""

    def __init__(self, names: Iterable[str]) -> None:
        self.names = tuple(names)
        self.bodies = sorted({n.split(":", 1)[1] for n in self.names
                              if n.startswith(DESCRIPTOR_PREFIXES)})
        self.rest: dict[str, float] | None = None
        self.highest = dict.fromkeys(self.bodies, 0.0)
        self.last: dict[str, float] = {}
        self.runner: SimulationRunner | None = None

    def __call__(self, runner: SimulationRunner) -> None:
        self.runner = runner
        heights = {b: float(runner.sim.body_position(b)[2]) for b in self.bodies}
        if self.rest is None:
            self.rest = heights
            return
        for body, height in heights.items():
            self.last[body] = height - self.rest[body]
            self.highest[body] = max(self.highest[body], self.last[body])

    def values(self) -> tuple[float, ...]:
        results = dict(self.runner.network.result_values()) if self.runner else {}
        values = []
        for name in self.names:
            kind, _, body = name.partition(":")
            if body in self.bodies and kind == "max_height":
                values.append(self.highest[body])
            elif body in self.bodies:
                values.append(self.last.get(body, 0.0))
            else:
                value = results.get(name, float("nan"))
                values.append(float(value[0] if isinstance(value, tuple | list) else value))
        return tuple(values)


def play(parameterised: Path, objective_text: str, seconds: float, out: Path) -> int:
    """A take of the parameterised controller for an objective, and what it achieved."""

    check_input_file(parameterised, "parameterised")
    out = check_output_folder(out, "--out")
    with about(parameterised, also=(ValueError,)):  # JSON, and numbers that are not
        controller = ParameterisedController.load(parameterised)
    names = controller.objective_names
    try:
        objective = parse_objective(objective_text, len(names))
    except ValueError:
        raise UsageError(f"argument --objective: expected {len(names)} finite number"
                         f"{'s separated by commas' if len(names) != 1 else ''} "
                         f"({', '.join(names)}), got {_excerpt(objective_text)}") from None
    with about(parameterised, also=(ValueError,)):
        graph, vector = played_graph(controller, objective)
    outside = extrapolation(controller, objective)
    if outside:
        print(f"warning: {outside}", file=sys.stderr, flush=True)
    out.mkdir(parents=True, exist_ok=True)
    played = out / "played.json"
    save(graph, played)
    with about(parameterised):
        scene = new_take_scene(played)
        meter = DescriptorMeter(controller.objective_names)
        summary = bake(scene, seconds, (), observe=meter)
        summary.update(save_outputs(scene, out, "take"))
    print_summary(summary)
    print("  parameters:     " + "  ".join(
        f"{p['node']}:{p['path']} = {v:.6g}" for p, v in
        zip(controller.parameters, vector, strict=True)))
    for name, asked, achieved in zip(controller.objective_names, objective, meter.values(),
                                     strict=True):
        print(f"  objective:      {name}: asked {asked:.6g}, achieved {achieved:.6g} "
              f"({achieved - asked:+.3g})")
    sys.stdout.flush()
    return _stopped(summary, parameterised)


def extrapolation(controller: ParameterisedController, objective: Sequence[float]) -> str:
    """"" when each objective value lies within the archive's successes; else which do not:
    the interpolation holds between examples, and beyond them the parameters are a guess."""
    outside = []
    for index, (name, value) in enumerate(zip(controller.objective_names, objective,
                                              strict=True)):
        achieved = [example[0][index] for example in controller.examples]
        if achieved and not min(achieved) <= value <= max(achieved):
            outside.append(f"{name} {value:g} is outside the archive's successes "
                           f"({min(achieved):.4g} to {max(achieved):.4g})")
    if not outside:
        return ""
    return "objective " + "; ".join(outside) + ": the parameters are extrapolated"


def _stopped(summary: dict, source: object) -> int:
    """0, or 1 and the error line for a run that stopped (its take up to there is saved)."""
    if not summary.get("error"):
        return 0
    print(f"error: {source}: the run stopped: "
          f"{describe(Exception(summary['error']))}", file=sys.stderr)
    return 1


def _frames(text: str) -> range:
    """"START:END[:STEP]" (END inclusive) -> range."""
    try:
        parts = [int(p) for p in text.split(":")]
        start, end = parts[0], parts[1]
        step = parts[2] if len(parts) > 2 else 1
        if end < start or step < 1 or len(parts) > 3:
            raise ValueError
    except (ValueError, IndexError):
        raise argparse.ArgumentTypeError(f"frames {_excerpt(text)}: expected "
                                          f"START:END[:STEP]") from None
    return range(start, end + 1, step)


def parser() -> argparse.ArgumentParser:
    debug = OneLineParser(add_help=False)  # a parent of the subcommands' OneLineParsers
    debug.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                       help="show an error's traceback instead of its one line")
    main = OneLineParser(prog="python -m motionnet", description=__doc__,
                         formatter_class=argparse.RawDescriptionHelpFormatter, parents=[debug])
    commands = main.add_subparsers(dest="command", required=True)
    demo_cmd = commands.add_parser("demo", help="the humanoid, pushed, baked and rendered",
                                   parents=[debug])
    demo_cmd.add_argument("--out", type=Path, default=Path("demo_out"))
    demo_cmd.add_argument("--frames", type=_frames, default=_frames(DEMO_FRAMES),
                          help=f"frames of the clip to render (default {DEMO_FRAMES}: "
                          f"2-6 s of the walk, the push at 5 s included)")
    take = commands.add_parser("take", help="bake a take of a controller file",
                               parents=[debug])
    take.add_argument("controller", type=Path)
    take.add_argument("--seconds", type=_seconds, default=5.0,
                      help=f"take length, {MIN_SECONDS:.4g} (one frame) to {MAX_SECONDS:g} s")
    take.add_argument("--push", type=PushSpec.parse, action="append", default=[],
                      metavar="BODY:FX,FY,FZ@START+DURATION",
                      help=f"a world force in N (each at most {MAX_PUSH_FORCE:g}) from START "
                      f"for DURATION s; repeatable")
    take.add_argument("--fps", type=_fps, default=(60, 1.0), metavar="FPS",
                      help="the scene's frame rate: the controller's curves are keyed and the "
                      "take is baked in its frames (default 60; also e.g. 24, 25, 30, 29.97); "
                      "the simulation keeps its own 1200 Hz physics and 60 Hz ticks")
    take.add_argument("--out", type=Path, default=Path("take_out"))
    take.add_argument("--render", type=_frames, default=None, metavar="START:END[:STEP]")
    export = commands.add_parser("export", help="a controller tree of a .blend as JSON",
                                 parents=[debug])
    export.add_argument("blend", type=Path)
    export.add_argument("--out", type=Path, required=True, metavar="FILE",
                        help="the controller JSON to write (in a folder that exists)")
    export.add_argument("--tree", default=None, help="the tree's name (default: the scene's "
                        "controller)")
    search_cmd = commands.add_parser("search", help="the sampling search of a spec (resumes "
                                     "the archive in its folder)", parents=[debug])
    search_cli.add_arguments(search_cmd, default_archive="the cache folder's search/<spec "
                             "name>", plots=True)
    play_cmd = commands.add_parser("play", help="bake a take of a parameterised controller "
                                   "for an objective", parents=[debug])
    play_cmd.add_argument("parameterised", type=Path)
    play_cmd.add_argument("--objective", required=True, metavar="VALUE[,VALUE...]")
    play_cmd.add_argument("--seconds", type=_seconds, default=3.0,
                          help="take length (the spec's rollout_seconds compares best)")
    play_cmd.add_argument("--out", type=Path, default=Path("play_out"))
    return main


def main(argv: list[str] | None = None) -> int:
    """Run one command: 0 when it worked, 2 for an argument that cannot be used, 1 for a run
    that failed, each error one line on stderr (with --debug, its traceback)."""
    args = parser().parse_args(argv)
    return report_errors(lambda: _run(args), debug=getattr(args, "debug", False),
                         known=typed_errors())


def quiet_mujoco() -> None:
    """MuJoCo prints each of its warnings (an unstable step) on stderr, many lines a run; the
    run's own typed error says what happened, on one line, so they show only with --debug
    (the simulation still counts them: physics.simulation reads the counters)."""
    mujoco = loader.load('mujoco')

    mujoco.set_mju_user_warning(lambda message: None)


def _run(args: argparse.Namespace) -> int:
    started = time.perf_counter()
    if not getattr(args, "debug", False):
        quiet_mujoco()
    if args.command == "demo":
        out = check_output_folder(args.out, "--out")
        summary = demo(out, args.frames)
        source: object = BEST_CONTROLLER
    elif args.command == "take":
        controller = check_input_file(args.controller, "controller")
        out = check_output_folder(args.out, "--out")
        check_pushes(args.push, args.seconds)
        fps = args.fps[0] / args.fps[1]
        if round(args.seconds * fps) < 1:
            raise UsageError(f"argument --seconds: {args.seconds:g} s is less than one frame "
                             f"at {fps:g} fps")
        with about(controller):
            scene = new_take_scene(controller, args.fps)
            summary = {"source": str(args.controller)}
            summary.update(bake(scene, args.seconds, args.push))
            if args.render is not None:
                summary.update(render_clip(scene, out / "frames", args.render))
            summary.update(save_outputs(scene, out, "take"))
        source = controller
    elif args.command == "search":
        return search(args)
    elif args.command == "play":
        return play(args.parameterised, args.objective, args.seconds, args.out)
    else:
        blend = check_input_file(args.blend, "blend", magic=BLEND_MAGIC, kind=".blend")
        target = check_output_file(args.out, "--out")
        name = _export(blend, target, args.tree)
        print(f"exported '{name}' to {target}")
        return 0
    print_summary(summary)
    print(f"  total:          {time.perf_counter() - started:.1f} s")
    sys.stdout.flush()
    return _stopped(summary, source)
