"""Pose write-back and take baking against the simulation they record, in the same run.

Prints `name: value` lines. `writeback_us_per_tick` is `PoseWriter.write` (bone basis from the
MuJoCo bodies, then `foreach_set` into the pose bones) for the default humanoid, once per
animation tick of a standing run; `writeback_share` is that over the physics tick it follows.
`bake_share` is what baking a 600-frame take adds (recording each tick's pose, then writing all
keys into the Action with `foreach_set`) over the time spent simulating the same ticks; it must
stay under 0.1.

The first Simulate after installing, with the Linux zip of this Python's Blender lines installed
from the zip alone into a fresh user folder (tools/extension_sandbox.py), each in a new process:
- `first_simulate_cold_s`: install and enable, then Simulate at once, with an empty kernel cache:
  the seconds from the operator's call to the end of its first tick (one tick, 1/60 s), which
  include waiting for the background warm-up process to compile the kernel (`cold_warmup` says
  what it did);
- `enable_s`: enabling the installed extension in a new process (imports, classes, starting the
  warm-up; at most ENABLE_LIMIT, 0.5 s), as at every start of Blender after the first (Python's
  bytecode of the add-on cached, as Blender writes it); `enable_from_source_s`: the same with
  no bytecode, as at the first start after installing (every module compiled); and
  `enable_modules_outside_package`: how many modules of the extension's folder are in
  sys.modules under a name outside its package (must be 0);
  then `first_simulate_s`: Simulate to its first tick after the warm-up is done (`warm_warmup`
  says it found the kernel in the cache); at most 1.
"""

from __future__ import annotations

import json
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools"))

import bpy  # noqa: E402
import build_extension  # noqa: E402
from extension_sandbox import blender_like_site, user_environment  # noqa: E402
from motionnet import motionnet_addon  # noqa: E402
from motionnet.motionnet_addon.character.operators import add_humanoid  # noqa: E402
from motionnet.motionnet_addon.nodes.convert import graph_to_tree  # noqa: E402
from motionnet.motionnet_addon.simulation.runner import SimulationRunner  # noqa: E402
from motionnet.motionnet_addon.takes.bake import TakeBaker  # noqa: E402
from motionnet.node_tree.json_format import load  # noqa: E402

STANDING = ROOT / "controllers" / "standing.json"
WRITEBACK_TICKS = 300
BAKE_FRAMES = 600
BAKE_SHARE_LIMIT = 0.1
FIRST_SIMULATE_LIMIT = 1.0
ENABLE_LIMIT = 0.5
WHEEL_CACHE = ROOT / "dist" / "wheel-cache"

# argv: site folder, zip ("" when installed already); prints one RESULT line of JSON
FIRST_SIMULATE = textwrap.dedent("""
    import json, sys, time
    sys.path[:0] = [sys.argv[1]]
    import bpy
    import addon_utils

    NAME = "bl_ext.user_default.motionnet"
    result = {}
    if sys.argv[2]:
        bpy.ops.extensions.package_install_files(filepath=sys.argv[2], repo="user_default",
                                                 enable_on_install=True)
    else:
        began = time.perf_counter()
        addon_utils.enable(NAME, default_set=True)
        result["enable_s"] = time.perf_counter() - began
        import os

        folder = os.path.realpath(sys.modules[NAME].__path__[0]) + os.sep
        result["outside"] = sorted(
            name for name, module in list(sys.modules.items())
            if os.path.realpath(getattr(module, "__file__", None) or "/").startswith(folder)
            and name != NAME and not name.startswith(NAME + "."))
    from bl_ext.user_default.motionnet.motionnet_addon.simulation import warmup

    bpy.ops.motionnet.add_humanoid()
    if not sys.argv[2]:
        warmup.wait()
    began = time.perf_counter()
    status = bpy.ops.motionnet.simulate(seconds=1.0 / 60.0)
    result["first_simulate_s"] = time.perf_counter() - began
    result["status"] = sorted(status)
    result["warmup"] = warmup.status()
    print("RESULT " + json.dumps(result))
""")


def standing_scene():
    """An empty file at 60 fps with the humanoid under the shipped standing controller."""
    bpy.ops.wm.read_homefile(use_empty=True)
    scene = bpy.context.scene
    scene.render.fps, scene.render.fps_base = 60, 1.0
    add_humanoid(bpy.context, new_scene=False)
    scene.motionnet.tree = graph_to_tree(load(str(STANDING)))
    return scene


def writeback(scene) -> dict[str, float]:
    """Median per-tick times of the physics tick and of the write-back after it."""
    runner = SimulationRunner.from_scene(scene)
    writer, runner.writer = runner.writer, None
    physics, written = [], []
    for _ in range(WRITEBACK_TICKS):
        started = time.perf_counter()
        runner.tick()
        physics.append(time.perf_counter() - started)
        started = time.perf_counter()
        writer.write(runner.sim)
        written.append(time.perf_counter() - started)
    runner.finish()
    return {"writeback_us_per_tick": statistics.median(written) * 1e6,
            "physics_us_per_tick": statistics.median(physics) * 1e6,
            "writeback_share": statistics.median(written) / statistics.median(physics)}


def bake(scene) -> dict[str, float]:
    """Simulating a 600-frame take against recording and writing it, in the same run."""
    scene.frame_start, scene.frame_end = 1, 1 + BAKE_FRAMES
    runner = SimulationRunner.from_scene(scene, write_pose=False)
    baker = TakeBaker(runner, scene.motionnet.character, scene.frame_start, scene.frame_end,
                      60.0)
    record, recording = baker._record, [0.0]

    def timed_record(index: int) -> None:
        started = time.perf_counter()
        record(index)
        recording[0] += time.perf_counter() - started

    baker._record = timed_record
    started = time.perf_counter()
    while not baker.step(60):
        pass
    stepping = time.perf_counter() - started
    started = time.perf_counter()
    track = baker.finish()
    writing = time.perf_counter() - started
    runner.finish()
    if runner.error or baker.done != baker.total_ticks:
        raise RuntimeError(f"the take stopped after {baker.done} ticks: {runner.error}")
    keys = sum(len(fc.keyframe_points) for fc in track.strips[0].action.layers[0]
               .strips[0].channelbags[0].fcurves)
    simulating = stepping - recording[0]
    return {"bake_frames": BAKE_FRAMES, "bake_keys": keys,
            "bake_simulate_ms": simulating * 1e3, "bake_record_ms": recording[0] * 1e3,
            "bake_write_ms": writing * 1e3,
            "bake_share": (recording[0] + writing) / simulating}


def first_simulate() -> dict[str, float | str]:
    """The first Simulate after installing the Linux zip: cold (empty kernel cache) and after
    the background warm-up, each in a new process on one fresh user folder."""
    line = build_extension.family(f"{sys.version_info.major}.{sys.version_info.minor}")
    wheels = build_extension.resolve(build_extension.PLATFORMS["linux-x64"], WHEEL_CACHE,
                                     line.python)
    with tempfile.TemporaryDirectory(prefix="motionnet-bench-") as scratch:
        folder = Path(scratch)
        (zip_path,) = build_extension.build(line, ["linux-x64"], WHEEL_CACHE, folder / "dist")
        site = blender_like_site(folder / "site", wheels)
        env = user_environment(folder / "blender_user")
        runs = []
        # installed (and enabled, compiling the bytecode), enabled again as at each later start
        # of Blender, then enabled from source as at the first start after an install (no
        # bytecode, none written)
        for argument, environment in ((str(zip_path), env), ("", env),
                                      ("", env | {"PYTHONDONTWRITEBYTECODE": "1"})):
            if environment is not env:
                for cache in (folder / "blender_user").rglob("__pycache__"):
                    if "motionnet" in cache.parts:
                        shutil.rmtree(cache)
            done = subprocess.run([sys.executable, "-S", "-c", FIRST_SIMULATE, str(site),
                                   argument], cwd=folder, env=environment, capture_output=True,
                                  text=True, timeout=600)
            found = [text for text in done.stdout.splitlines() if text.startswith("RESULT ")]
            if done.returncode != 0 or not found:
                raise RuntimeError(f"the installed extension failed:\n{done.stderr[-3000:]}")
            runs.append(json.loads(found[-1][len("RESULT "):]))
    cold, warm, from_source = runs
    for run in runs:
        if run["status"] != ["FINISHED"]:
            raise RuntimeError(f"Simulate did not finish: {run}")
    return {"first_simulate_cold_s": cold["first_simulate_s"], "cold_warmup": cold["warmup"],
            "enable_s": warm["enable_s"], "enable_from_source_s": from_source["enable_s"],
            "enable_modules_outside_package": len(warm["outside"]),
            "first_simulate_s": warm["first_simulate_s"],
            "warm_warmup": warm["warmup"]}


def main() -> None:
    figures = first_simulate()
    motionnet_addon.register()
    try:
        scene = standing_scene()
        figures.update(writeback(scene))
        figures.update(bake(standing_scene()))
    finally:
        motionnet_addon.unregister()
    for name, value in figures.items():
        print(f"{name}: {value:.4g}" if isinstance(value, float) else f"{name}: {value}")
    if figures["enable_s"] > ENABLE_LIMIT:
        sys.exit(f"enable_s {figures['enable_s']:.3f} is over {ENABLE_LIMIT}")
    if figures["enable_modules_outside_package"]:
        sys.exit("enabling put modules of the extension outside its package into sys.modules")
    if figures["bake_share"] >= BAKE_SHARE_LIMIT:
        sys.exit(f"bake_share {figures['bake_share']:.3f} is not under {BAKE_SHARE_LIMIT}")
    if figures["first_simulate_s"] > FIRST_SIMULATE_LIMIT:
        sys.exit(f"first_simulate_s {figures['first_simulate_s']:.2f} is over "
                 f"{FIRST_SIMULATE_LIMIT}")


if __name__ == "__main__":
    main()
