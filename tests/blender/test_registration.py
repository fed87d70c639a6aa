"""Registration, the extension-package import path, and drawing every panel and node."""

from __future__ import annotations

import ast
import subprocess
import sys
import textwrap
from pathlib import Path

import bpy
import pytest
from motionnet import motionnet_addon
from motionnet.motionnet_addon import loader
from motionnet.motionnet_addon.character.operators import add_humanoid
from motionnet.motionnet_addon.nodes import tree as nodes
from motionnet.motionnet_addon.nodes.convert import graph_to_tree

ROOT = Path(__file__).resolve().parents[2]


def test_register_unregister_register(addon):
    names = [cls.__name__ for cls in motionnet_addon.classes]
    assert len(names) == len(set(names))
    motionnet_addon.unregister()
    assert not hasattr(bpy.types.Scene, "motionnet")
    assert bpy.types.Node.bl_rna_get_subclass_py("MotionNetAddNode") is None
    motionnet_addon.register()
    assert hasattr(bpy.types.Scene, "motionnet")
    assert bpy.types.Node.bl_rna_get_subclass_py("MotionNetAddNode") is not None
    assert hasattr(bpy.ops.motionnet, "simulate")


def test_operator_and_class_names_follow_the_conventions():
    for cls in motionnet_addon.classes:
        if issubclass(cls, bpy.types.Operator):
            verb = cls.bl_idname.split(".", 1)[1]
            assert cls.bl_idname.startswith("motionnet.") and cls.__name__ == \
                f"MOTIONNET_OT_{verb}"
        elif issubclass(cls, bpy.types.Panel):
            assert cls.__name__.startswith("MOTIONNET_PT_")
    # every registered class carries the prefix (a PropertyGroup's name is an RNA type name
    # shared with every other add-on)
    unprefixed = [cls.__name__ for cls in motionnet_addon.classes
                  if not cls.__name__.startswith(("MotionNet", "MOTIONNET_"))]
    assert unprefixed == []


def test_enabling_imports_no_physics_and_compiles_in_another_process():
    """Enabling defines classes and starts the warm-up process: MuJoCo, numba, OpenCV and the
    physics modules that use them are not imported here until the warm-up is done, which then
    loads the kernel that the other process put in the cache."""
    code = textwrap.dedent("""
        import sys
        from motionnet import motionnet_addon
        motionnet_addon.register()
        heavy = sorted(m for m in sys.modules
                       if m.split(".")[0] in ("mujoco", "numba", "llvmlite", "cv2", "dask"))
        print("heavy", heavy)
        print("physics", sorted(m for m in sys.modules if m.startswith("motionnet.physics.")))
        from motionnet.motionnet_addon.simulation import warmup
        print("running", warmup.STATE.running, warmup.STATE.process.pid)
        print("waited", warmup.wait(300), repr(warmup.STATE.error))
        from motionnet.physics import step_kernel
        print("ready", step_kernel.ready(), warmup.STATE.background["how"],
              warmup.STATE.prepared.how)
        print("status", warmup.status())
    """)
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert "heavy []" in out
    # the light pure modules the glue imports at its top (numpy and the standard library only)
    # the light pure modules the glue imports at its top (numpy and the standard library only),
    # none of those that load through loader.load
    loaded = ast.literal_eval(next(line for line in out if line.startswith("physics "))[8:])
    assert {"motionnet.physics.errors", "motionnet.physics.kernel_cache",
            "motionnet.physics.search.job"} <= set(loaded)
    assert not {f"motionnet.{name}" for name in loader.HEAVY_MODULES} & set(loaded), loaded
    assert any(line.startswith("running True") for line in out)
    assert "waited True ''" in out
    ready = next(line for line in out if line.startswith("ready")).split()
    assert ready[1] == "True" and ready[2] in ("compiled", "loaded") and ready[3] == "loaded"
    status = next(line for line in out if line.startswith("status"))
    assert ", then loaded in" in status


def test_works_as_an_extension_package(tmp_path):
    """Inside Blender the repository root is the package bl_ext.<repo>.motionnet: the add-on
    and its pure siblings load under it, and nothing else of it lands in sys.modules (no
    top-level node_tree, physics, robot or handnet to clash with another add-on's)."""
    (tmp_path / "bl_ext_test").mkdir()
    (tmp_path / "bl_ext_test" / "__init__.py").write_text("")
    (tmp_path / "bl_ext_test" / "motionnet").symlink_to(ROOT)
    code = textwrap.dedent("""
        import os, sys
        from pathlib import Path
        assert not any(os.path.isdir(os.path.join(p, "node_tree")) for p in sys.path if p)
        import importlib
        extension = importlib.import_module("bl_ext_test.motionnet")
        extension.register()
        import bpy
        root = Path(extension.__file__).resolve().parent
        addon = sys.modules["bl_ext_test.motionnet.motionnet_addon"]
        node_tree = sys.modules["bl_ext_test.motionnet.node_tree"]
        print(addon.loader.extension_package(), node_tree.__file__)
        bpy.ops.motionnet.add_humanoid(new_scene=False)
        extension.unregister()
        extension.register()
        print("ok", len(bpy.context.scene.motionnet.character.data.bones))
        def of_root(module):
            path = Path(getattr(module, "__file__", None) or "/").resolve()
            return root in path.parents and not path.relative_to(root).parts[0].startswith(".")
        ours = [name for name, module in list(sys.modules.items()) if of_root(module)]
        print("outside", sorted(name for name in ours if not name.startswith("bl_ext_test.")))
        print("inside", len(ours))
    """)
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                            text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    # Blender's own lines (Info:, and a warning for the standing controller's tree while its
    # class is unregistered) between ours
    lines = result.stdout.splitlines()
    package, node_tree_file = next(line for line in lines if line.startswith("bl_ext")).split()
    assert package == "bl_ext_test.motionnet"
    assert Path(node_tree_file).resolve() == ROOT / "node_tree" / "__init__.py"
    assert "ok 15" in lines
    assert "outside []" in lines, lines
    assert int(next(line for line in lines if line.startswith("inside")).split()[1]) > 100


class FakeLayout:
    """Stands in for UILayout: records labels and checks every drawn property exists."""

    def __init__(self, log: list) -> None:
        self.log = log
        self.alert = self.enabled = True

    def _child(self, *args, **kwargs):
        return FakeLayout(self.log)

    row = column = box = split = _child

    def prop(self, data, name, **kwargs) -> None:
        assert name in data.bl_rna.properties or name.startswith('["'), \
            f"{type(data).__name__} has no property '{name}'"

    def label(self, text="", **kwargs) -> None:
        self.log.append(text)

    def operator(self, idname, **kwargs):
        module, name = idname.split(".")
        assert hasattr(getattr(bpy.ops, module), name), idname
        return type("Properties", (), {})()

    def template_list(self, listtype, list_id, data, name, active_data, active_name, **kw):
        assert name in data.bl_rna.properties and active_name in active_data.bl_rna.properties

    def template_ID(self, data, name, **kwargs) -> None:
        assert name in data.bl_rna.properties

    def menu(self, name, **kwargs) -> None:
        pass

    def separator(self, **kwargs) -> None:
        pass

    def context_pointer_set(self, name, value) -> None:
        pass


@pytest.fixture
def drawn_scene(empty_file, every_kind_graph):
    add_humanoid(bpy.context, new_scene=False)
    empty_file.motionnet.tree = graph_to_tree(every_kind_graph)
    return empty_file


def test_every_node_draws(drawn_scene):
    tree = drawn_scene.motionnet.tree
    log: list = []
    for node in tree.nodes:
        node.draw_buttons(bpy.context, FakeLayout(log))
        node.draw_buttons_ext(bpy.context, FakeLayout(log))
    assert "1 F-curve, 4 keys" in log and "2 vector samples" in log


def test_every_viewport_panel_draws(drawn_scene):
    from motionnet.motionnet_addon.character import panels as character_panels
    from motionnet.motionnet_addon.nodes import panels as node_panels
    from motionnet.motionnet_addon.simulation import panels as simulation_panels
    from motionnet.motionnet_addon.takes import panels as take_panels

    for cls in (*character_panels.classes, *node_panels.classes, *simulation_panels.classes,
                *take_panels.classes):
        if issubclass(cls, bpy.types.Panel) and cls.bl_space_type == "VIEW_3D":
            panel = type("P", (), {"layout": FakeLayout([])})()
            cls.draw(panel, bpy.context)


def test_errors_and_values_draw_on_the_node(drawn_scene):
    from motionnet.motionnet_addon.nodes import live

    tree = drawn_scene.motionnet.tree
    node = tree.nodes["gain"]
    nodes.set_errors(tree, "something is wrong with this node", ("gain",))
    live.publish(tree, {"gain": "0.100"})
    log: list = []
    node.draw_buttons(bpy.context, FakeLayout(log))
    assert log[:2] == ["something is wrong with this node", "= 0.100"]
    live.clear(tree)
