"""The packaged extension: the Linux zip of this Python's Blender lines, built with Blender's tool,
installs and works under this bpy (each supported line runs this file: `make test-blender`).

The install runs in a fresh Python process: Blender reads BLENDER_USER_RESOURCES when bpy starts,
and this session already has the repository's own motionnet_addon, node_tree and physics loaded.
That process sees only what Blender ships (bpy and its dependencies, numpy): the venv's mujoco,
numba (with llvmlite), OpenCV and pyserial are hidden, so they must come from the zip's wheels.
"""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import textwrap
import tomllib
import zipfile
from pathlib import Path

import pytest

from .conftest import pop_frame_rates

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools"))
import build_extension  # noqa: E402
from extension_sandbox import blender_like_site, user_environment  # noqa: E402

WHEEL_CACHE = ROOT / "dist" / "wheel-cache"  # dist/ is ignored; kept between runs

INSTALL_AND_RUN = textwrap.dedent("""
    import json, sys
    sys.path[:0] = [sys.argv[1]]
    import bpy

    result = {}
    for module in ("mujoco", "cv2", "numba", "llvmlite"):
        try:
            __import__(module)
            result[module + "_before"] = True
        except ImportError:
            result[module + "_before"] = False
    status = bpy.ops.extensions.package_install_files(
        filepath=sys.argv[2], repo="user_default", enable_on_install=True)
    result["install"] = sorted(status)
    import addon_utils

    NAME = "bl_ext.user_default.motionnet"
    result["enabled"] = NAME in bpy.context.preferences.addons
    import bl_ext.user_default.motionnet as package
    from bl_ext.user_default.motionnet.motionnet_addon.simulation import warmup

    result["package_dir"] = package.__path__[0]
    result["warmup_running"] = warmup.STATE.running  # compiling in another process
    result["warmup_done"] = warmup.wait(150)
    state = warmup.STATE
    result["warmup"] = {"error": state.error, "background": state.background,
                        "here": getattr(state.prepared, "how", None), "status": warmup.status()}
    result["kernel_folder"] = bpy.utils.extension_path_user(NAME, path="kernels")
    import mujoco

    result["mujoco_file"] = mujoco.__file__
    import cv2

    result["cv2_file"] = cv2.__file__
    import llvmlite
    import numba

    result["numba_file"], result["llvmlite_file"] = numba.__file__, llvmlite.__file__
    for module in ("glfw", "OpenGL", "mujoco_studio", "websockets"):
        result[module + "_loaded"] = module in sys.modules  # left out of the zip: not needed

    @numba.njit
    def squares(n):
        total = 0
        for i in range(n):
            total += i * i
        return total

    result["jit_squares"] = squares(10)  # compiled by the bundled llvmlite
    from bl_ext.user_default.motionnet.motionnet_addon.ui import plots

    png = plots.save_png(plots.line_plot({"z": ([0.0, 1.0, 2.0], [0.9, 0.8, 0.9])},
                                         title="pelvis", x_label="t", y_label="z"),
                         sys.argv[3] + ".png")
    result["plot_shape"] = list(cv2.imread(str(png)).shape)

    # as a new user would: add the humanoid (it comes with the standing controller), simulate
    result["add"] = sorted(bpy.ops.motionnet.add_humanoid())
    scene = bpy.context.scene
    result["controller"] = getattr(scene.motionnet.tree, "name", None)
    result["simulate"] = sorted(bpy.ops.motionnet.simulate(seconds=1.0))
    result["status"] = scene.motionnet.status
    character = scene.motionnet.character
    result["pelvis_z"] = (character.matrix_world @ character.pose.bones["pelvis"].head).z
    result["export"] = sorted(bpy.ops.motionnet.export_controller(filepath=sys.argv[3]))

    # a two-worker search from the installed package: the workers load it under its name
    from bl_ext.user_default.motionnet.physics.search.job import SearchJob
    from bl_ext.user_default.motionnet.physics.search.spec import load_spec

    spec = load_spec(package.__path__[0] + "/controllers/search_demo_spec.json")
    searched = SearchJob(spec, sys.argv[3] + "_search", workers=2, budget=4).run()
    result["search_rollouts"] = len(searched.records)
    result["search_module"] = type(searched.records[0]).__module__

    # nothing of the extension under any name but its own
    import os

    folder = os.path.realpath(package.__path__[0]) + os.sep
    ours = [name for name, module in list(sys.modules.items())
            if os.path.realpath(getattr(module, "__file__", None) or "/").startswith(folder)
            and "/.local/" not in (getattr(module, "__file__", None) or "")]
    result["modules_outside_package"] = sorted(name for name in ours if name != NAME
                                               and not name.startswith(NAME + "."))
    result["modules_inside_package"] = len(ours)
    controller = package.__path__[0] + "/controllers/standing.json"
    result["import"] = sorted(bpy.ops.motionnet.import_controller(filepath=controller))

    cycle = []
    for enable in (False, True):
        (addon_utils.enable if enable else addon_utils.disable)(NAME, default_set=True)
        operator = bpy.types.Operator.bl_rna_get_subclass_py("MOTIONNET_OT_simulate")
        cycle.append([NAME in bpy.context.preferences.addons,
                      hasattr(bpy.types.Scene, "motionnet"), operator is not None])
    result["cycle"] = cycle
    result["add_again"] = sorted(bpy.ops.motionnet.add_humanoid(new_scene=False))
    print("RESULT " + json.dumps(result))
""")


def family() -> build_extension.Family:
    """The extension family of the Python running the tests (its Blender lines' zip)."""
    return build_extension.family(f"{sys.version_info.major}.{sys.version_info.minor}")


def files_of(folder: Path) -> dict[str, str]:
    """Relative path -> sha256 of every file under `folder`, less the bytecode that Python's
    import system writes into every add-on's `__pycache__` (numba's files there would count)."""
    found = {}
    for path in sorted(folder.rglob("*")):
        if path.is_dir() or (path.parent.name == "__pycache__" and path.suffix == ".pyc"):
            continue
        found[path.relative_to(folder).as_posix()] = hashlib.sha256(path.read_bytes()).hexdigest()
    return found


def test_linux_zip_installs_enables_simulates_and_writes_only_its_user_folder(tmp_path):
    """The Linux zip of this Python's Blender lines, from the zip alone in a fresh user folder:
    installs, enables, warms up in the background, adds the humanoid and simulates one second;
    the compiled kernel is cached under the extension's user folder and the installed add-on's
    folder holds exactly the zip's files afterwards."""
    linux = build_extension.PLATFORMS["linux-x64"]
    line = family()
    try:
        wheels = build_extension.resolve(linux, WHEEL_CACHE, line.python)
    except build_extension.WheelError as error:
        pytest.skip(f"the Linux wheels cannot be downloaded (no package registry?): {error}")
    names = {w.name for w in wheels}
    bundled = {w.split("-")[0] for w in names}
    assert {"mujoco", "mujoco_core", "numba", "llvmlite", "opencv_contrib_python_headless",
            "pyserial"} <= bundled
    assert not bundled & {"numpy", "bpy", "glfw", "pyopengl", "PyOpenGL", "mujoco_studio",
                          "mujoco_studio_wasm", "websockets"}
    tag = f"cp{sys.version_info.major}{sys.version_info.minor}"
    for name in names:  # compiled wheels for this Python only (OpenCV's are abi3)
        python_tag = name.split("-")[-3]
        assert python_tag in (tag, "cp37", "py3", "py2.py3"), name

    (zip_path,) = build_extension.build(line, ["linux-x64"], WHEEL_CACHE, tmp_path / "dist")
    assert zip_path.name == f"motionnet-0.1.0-{line.name}-linux_x64.zip"
    with zipfile.ZipFile(zip_path) as archive:
        entries = {info.filename: hashlib.sha256(archive.read(info)).hexdigest()
                   for info in archive.infolist() if not info.is_dir()}
        manifest = tomllib.loads(archive.read("blender_manifest.toml").decode())
    tops = {name.split("/")[0] for name in entries}
    assert {"__init__.py", "blender_manifest.toml", "motionnet_addon", "node_tree", "physics",
            "controllers", "wheels"} <= tops
    assert not tops & {"tests", "bench", "tools", ".venv", "dist", "Makefile", "pyproject.toml"}
    assert not any("__pycache__" in name or name.endswith(".pyc") for name in entries)
    assert sorted(n for n in entries if n.startswith("wheels/")) == \
        sorted(f"wheels/{name}" for name in names)
    assert manifest["platforms"] == ["linux-x64"]
    assert manifest["blender_version_min"] == line.version_min
    assert manifest.get("blender_version_max") == line.version_max
    import bpy

    version = ".".join(map(str, bpy.app.version[:2]))
    assert version in line.blenders  # this Blender is one the zip says it serves

    site = blender_like_site(tmp_path / "site", wheels)
    resources = tmp_path / "blender_user"
    exported = tmp_path / "exported.json"
    done = subprocess.run([sys.executable, "-S", "-c", INSTALL_AND_RUN, str(site),
                           str(zip_path), str(exported)], cwd=tmp_path,
                          env=user_environment(resources),
                          capture_output=True, text=True, timeout=300)
    lines = [line for line in done.stdout.splitlines() if line.startswith("RESULT ")]
    assert done.returncode == 0 and lines, done.stdout[-2000:] + done.stderr[-4000:]
    result = json.loads(lines[-1][len("RESULT "):])

    assert result["mujoco_before"] is False  # only the bundled wheels provide MuJoCo
    assert result["cv2_before"] is False  # and OpenCV
    assert result["numba_before"] is False and result["llvmlite_before"] is False  # and numba
    assert result["install"] == ["FINISHED"] and result["enabled"]
    for module in ("mujoco", "cv2", "numba", "llvmlite"):
        assert Path(result[module + "_file"]).is_relative_to(resources), module
    for module in ("glfw", "OpenGL", "mujoco_studio", "websockets"):
        assert result[module + "_loaded"] is False, module
    assert result["jit_squares"] == 285
    assert result["plot_shape"] == [400, 640, 3]  # plots.py draws with the bundled cv2

    # the warm-up process compiled the kernel (empty cache) into the user folder, then
    # Blender loaded it from there
    assert result["warmup_running"] and result["warmup_done"], result["warmup"]
    assert result["warmup"]["error"] == "", result["warmup"]
    background = result["warmup"]["background"]
    assert background["how"] == "compiled" and result["warmup"]["here"] == "loaded"
    kernel_folder = Path(result["kernel_folder"])
    assert kernel_folder.is_relative_to(resources / "extensions")
    assert Path(background["cache_path"]).is_relative_to(kernel_folder)
    cached = [p.name for p in kernel_folder.rglob("*") if p.suffix in (".nbi", ".nbc")]
    assert any(name.startswith("step_kernel.control_step") for name in cached), cached
    assert result["warmup"]["status"].startswith("Physics step: compiled in the background")
    assert "then loaded in" in result["warmup"]["status"]

    assert result["add"] == ["FINISHED"] and result["controller"]  # the standing controller
    assert result["simulate"] == ["FINISHED"], result["status"]
    assert "t =   1.00 s" in result["status"] and "standing" in result["status"], result["status"]
    assert result["pelvis_z"] > 0.7  # standing after a second, its pose written to the bones
    assert result["export"] == ["FINISHED"] and result["import"] == ["FINISHED"]
    assert result["search_rollouts"] == 4
    assert result["search_module"].startswith("bl_ext.user_default.motionnet.physics.search.")
    assert result["modules_outside_package"] == [] and result["modules_inside_package"] > 100
    shipped = json.loads((ROOT / "controllers" / "standing.json").read_text())
    # the exported nodes are the shipped ones, plus where the import placed them in the editor
    nodes = [{k: v for k, v in node.items() if k != "location"}
             for node in json.loads(exported.read_text())["nodes"]]
    # ... and the frame rate each curve was keyed in: the scene's, one for all
    rates = {rate for node in nodes for rate in pop_frame_rates(node)}
    assert len(rates) == 1 and rates.pop() > 0
    assert nodes == shipped["nodes"]
    assert result["cycle"] == [[False, False, False], [True, True, True]]
    assert result["add_again"] == ["FINISHED"]  # registered again, the operators work

    # nothing was written into the installed add-on: its folder holds exactly the zip's files
    installed = Path(result["package_dir"])
    assert installed.is_relative_to(resources)
    assert files_of(installed) == entries


def test_every_platform_bundles_the_mujoco_that_imports_without_its_viewer():
    """The wheels left out (MuJoCo's viewer and studio) are proven unneeded by the Linux zip's
    import above; on Windows and macOS the same mujoco package imports, because each
    platform's mujoco-core wheel carries the same mujoco/__init__.py (and nothing of ours
    imports them)."""
    line = family()
    inits = {}
    versions = build_extension.pins(line.python)
    for name, platform in build_extension.PLATFORMS.items():
        try:
            wheel = build_extension._download(f"mujoco-core=={versions['mujoco-core']}",
                                              platform, line.python, WHEEL_CACHE)
        except build_extension.WheelError as error:
            pytest.skip(f"the wheels cannot be downloaded (no package registry?): {error}")
        with zipfile.ZipFile(wheel) as archive:
            inits[name] = archive.read("mujoco/__init__.py")
    assert inits["windows-x64"] == inits["linux-x64"] == inits["macos-arm64"]
    assert b"import glfw" not in inits["linux-x64"]
    for folder in ("motionnet_addon", "physics", "node_tree", "robot", "handnet"):
        for path in (ROOT / folder).rglob("*.py"):
            text = path.read_text()
            for module in ("glfw", "OpenGL", "mujoco.viewer", "mujoco_studio", "websockets"):
                assert f"import {module}" not in text, (path, module)


def test_without_opencv_plots_raise_a_typed_error_naming_the_fix():
    """Where the bundled cv2 cannot run (older macOS: OpenCV has macOS 13+ or 15+ wheels
    only) or the add-on runs from source without it, a plot fails with OpenCVMissingError,
    an OSError the Search and Robot operators report, not an ImportError traceback."""
    code = textwrap.dedent("""
        import sys
        sys.modules["cv2"] = None  # as in a Blender without OpenCV: import cv2 fails
        from motionnet.motionnet_addon.ui import plots
        try:
            plots.line_plot({"z": ([0.0, 1.0], [0.0, 1.0])}, title="t", x_label="x",
                            y_label="y")
        except OSError as error:
            print("ERROR:", type(error).__name__, error)
    """)
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    (line,) = [line for line in done.stdout.splitlines() if line.startswith("ERROR:")]
    assert line.startswith("ERROR: OpenCVMissingError the plots need OpenCV (cv2)")
    pinned = build_extension.pins(family().python)["opencv-contrib-python-headless"]
    assert f"pip install opencv-contrib-python-headless=={pinned}" in line


def test_the_opencv_install_hint_names_each_familys_pinned_opencv():
    """The hint of plots.py and the Kinect panel names the OpenCV whose wheels fit Blender's
    numpy: the one each family pins."""
    from motionnet.motionnet_addon import loader

    for line in build_extension.families():
        versions = build_extension.pins(line.python)
        major = int(versions["numpy"].split(".")[0])
        assert loader.OPENCV_FOR_NUMPY[major] == versions["opencv-contrib-python-headless"]
