"""Pose write-back and take baking against the simulation they record, in the same run.

Prints `name: value` lines. `writeback_us_per_tick` is `PoseWriter.write` (bone basis from the
MuJoCo bodies, then `foreach_set` into the pose bones) for the default humanoid, once per
animation tick of a standing run; `writeback_share` is that over the physics tick it follows.
`bake_share` is what baking a 600-frame take adds (recording each tick's pose, then writing all
keys into the Action with `foreach_set`) over the time spent simulating the same ticks; it must
stay under 0.1.
"""

from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import bpy  # noqa: E402

import motionnet_addon  # noqa: E402
from motionnet_addon.convert import graph_to_tree  # noqa: E402
from motionnet_addon.ops_character import add_humanoid  # noqa: E402
from motionnet_addon.runner import SimulationRunner  # noqa: E402
from motionnet_addon.takes import TakeBaker  # noqa: E402
from node_tree.json_format import load  # noqa: E402

STANDING = ROOT / "controllers" / "standing.json"
WRITEBACK_TICKS = 300
BAKE_FRAMES = 600
BAKE_SHARE_LIMIT = 0.1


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


def main() -> None:
    motionnet_addon.register()
    try:
        scene = standing_scene()
        figures = writeback(scene)
        figures.update(bake(standing_scene()))
    finally:
        motionnet_addon.unregister()
    for name, value in figures.items():
        print(f"{name}: {value:.4g}" if isinstance(value, float) else f"{name}: {value}")
    if figures["bake_share"] >= BAKE_SHARE_LIMIT:
        sys.exit(f"bake_share {figures['bake_share']:.3f} is not under {BAKE_SHARE_LIMIT}")


if __name__ == "__main__":
    main()
