"""Build the MotionNet extension zips with Blender's own tool, wheels bundled per platform.

`make extension` runs this. One zip per family and platform: a family is the supported Blender
lines on one Python (pyproject's [tool.motionnet.blender]; 3.13 for Blender 5.1-5.3, 3.11 for 4.5
and 5.0), since its wheels are built for that Python and its numpy (2.x or 1.26), and OpenCV's
abi3 wheels allow one OpenCV version a platform. Each zip's manifest says which Blender versions
take it (`blender_version_min`, and `blender_version_max` where a newer family takes over).

The wheels are the dependency closure of the pins that Blender does not ship (mujoco-core,
numba and its llvmlite, OpenCV, pyserial), at the family's versions (its Python's lock file), as
binaries for each platform (`pip download --no-deps`), less what nothing imports (LEFT_OUT). A
clean copy of the extension, its manifest given the family's versions, platforms and wheels, is
built with `blender_ext.py build --split-platforms`: one zip per platform, with only its wheels.

    python tools/build_extension.py [--family 3.13 ...] [--platform linux-x64 ...]
                                    [--wheels DIR] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import tomllib
import zipfile
from dataclasses import dataclass
from pathlib import Path

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name

ROOT = Path(__file__).resolve().parent.parent
MANIFEST = ROOT / "blender_manifest.toml"
sys.path.insert(0, str(ROOT / "tools"))
import pinned_requirements  # noqa: E402

# Never bundled: Blender is bpy and ships numpy (numba's numpy requirement, >=1.22,<2.6, is met
# by Blender's). The two large wheels, together about 80 % of each zip (114-145 MB):
# - numba (physics/, the controller's 1200 Hz step kernel) brings llvmlite, its LLVM: 41-60 MB
#   a platform (numba itself 3-4 MB). Without it nothing simulates.
# - OpenCV (opencv-contrib-python-headless, cv2), 46-56 MB a platform: Blender does not ship it,
#   and the add-on needs it for the PNG plots of the Search and Robot panels
#   (motionnet_addon/ui/plots.py) and for the Kinect Training panel (handnet), which would
#   otherwise fail in every plain Blender.
NOT_BUNDLED = frozenset({"bpy", "numpy"})

# Required by mujoco's metadata but imported by nothing of ours, and `import mujoco` works without
# them (it imports its renderer and viewer only when asked): its interactive viewer and studio
# (glfw, PyOpenGL, mujoco-studio, which brings its wasm and websockets), about 14 MB a zip. The
# extension test imports the bundled MuJoCo from the Linux zip without them; the mujoco package is
# the same py3-none-any wheel on every platform, and test_extension.py checks that each platform's
# mujoco-core has the same __init__.py.
LEFT_OUT = frozenset({"glfw", "pyopengl", "mujoco-studio"})


@dataclass(frozen=True)
class Family:
    """The supported Blender lines on one Python: one zip per platform for all of them."""

    python: str  # "3.13"
    blenders: tuple[str, ...]  # the lines, oldest first: ("5.1", "5.2", "5.3")
    version_max: str | None  # the first Blender this family does not serve (a newer one does)

    @property
    def name(self) -> str:
        """As in the zip's name: "blender5.1-5.3"."""
        first, last = self.blenders[0], self.blenders[-1]
        return f"blender{first}" + (f"-{last}" if last != first else "")

    @property
    def version_min(self) -> str:
        return f"{self.blenders[0]}.0"

    def zip_name(self, version: str, platform: str) -> str:
        return f"motionnet-{version}-{self.name}-{platform.replace('-', '_')}.zip"


def families() -> list[Family]:
    """The families of pyproject's lines, newest first."""
    by_python: dict[str, list[str]] = {}
    for entry in pinned_requirements.lines():
        by_python.setdefault(entry["python"], []).append(entry["blender"])
    found, newer_min = [], None
    for python, blenders in by_python.items():  # lines are listed newest first
        family = Family(python, tuple(reversed(blenders)), newer_min)
        found.append(family)
        newer_min = family.version_min
    return found


def family(python: str) -> Family:
    """The family of one Python, e.g. "3.11"."""
    for candidate in families():
        if candidate.python == python:
            return candidate
    raise ValueError(f"no supported Blender line runs on Python {python}")


@dataclass(frozen=True)
class Platform:
    """A Blender platform, the wheel platform tags pip may pick for it, and its markers."""

    name: str
    pip_platforms: tuple[str, ...]
    markers: dict


# Blender 5.0 needs glibc 2.28 on Linux and macOS 11.2 on Apple Silicon.
_MANYLINUX = tuple(f"manylinux_2_{minor}_x86_64" for minor in range(28, 4, -1)) + (
    "manylinux2014_x86_64", "manylinux2010_x86_64", "manylinux1_x86_64")
_COMMON = {"implementation_name": "cpython", "platform_python_implementation": "CPython",
           "extra": ""}
PLATFORMS = {
    "linux-x64": Platform("linux-x64", _MANYLINUX, {
        **_COMMON, "sys_platform": "linux", "platform_system": "Linux",
        "platform_machine": "x86_64", "os_name": "posix"}),
    "windows-x64": Platform("windows-x64", ("win_amd64",), {
        **_COMMON, "sys_platform": "win32", "platform_system": "Windows",
        "platform_machine": "AMD64", "os_name": "nt"}),
    "macos-arm64": Platform("macos-arm64", ("macosx_11_0_arm64",), {
        **_COMMON, "sys_platform": "darwin", "platform_system": "Darwin",
        "platform_machine": "arm64", "os_name": "posix"}),
}


def markers(platform: Platform, python: str) -> dict:
    """The environment markers of `platform` under CPython `python`."""
    return {**platform.markers, "python_version": python, "python_full_version": f"{python}.0"}

# Platform tags a package may also use, after the platform's own (which pip prefers). OpenCV
# has no macOS 11 wheel for arm64: 4.11 (Blender 4.5-5.0) starts at macOS 13, 5.1 (Blender 5.1+)
# at macOS 15. The macOS zips bundle those, so on older macOS cv2 does not import and the plots
# and the Kinect Training panel say so (motionnet_addon/loader.py OPENCV_MACOS_FOR_NUMPY).
# numba 0.68 and llvmlite 0.50 have macOS 12+ arm64 wheels only, which the macOS zip bundles:
# their libraries are built for macOS 12, so on macOS 11 (untested) numba, and with it physics/,
# may fail to import.
EXTRA_PIP_PLATFORMS = {
    "opencv-contrib-python-headless": {"macos-arm64": ("macosx_13_0_arm64", "macosx_14_0_arm64",
                                                       "macosx_15_0_arm64")},
    "numba": {"macos-arm64": ("macosx_12_0_arm64",)},
    "llvmlite": {"macos-arm64": ("macosx_12_0_arm64",)},
}

# What the staged copy leaves out before the manifest's own exclusions apply.
STAGE_SKIP = frozenset({".git", ".venv", "dist", "wheels", "demo_out", "out", "__pycache__",
                        ".pytest_cache", ".ruff_cache", ".hypothesis", "MUJOCO_LOG.TXT"})


class WheelError(RuntimeError):
    """A wheel could not be found or downloaded (pip's message included)."""


def pins(python: str) -> dict[str, str]:
    """Exact versions by canonical name for a family: its Python's lock file, overridden by the
    direct pins of its lines (pyproject.toml with the lock's versions for that Python)."""
    found = {}
    entry = next(e for e in pinned_requirements.lines() if e["python"] == python)
    for line in [*pinned_requirements.lock(python), *pinned_requirements.requirements(entry)]:
        line = line.split("#", 1)[0].strip()
        if "==" in line:
            requirement = Requirement(line)
            found[canonicalize_name(requirement.name)] = str(requirement.specifier)[2:]
    return found


def bundled_roots() -> list[Requirement]:
    """The project's runtime dependencies that the extension has to bring along."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    roots = [Requirement(line) for line in project["dependencies"]]
    return [r for r in roots if canonicalize_name(r.name) not in NOT_BUNDLED]


def _download(spec: str, platform: Platform, python: str, folder: Path) -> Path:
    """One wheel of `spec` for `platform` and CPython `python` in `folder` (cached by an index
    file there). The platform's tags are tried first, then the package's EXTRA_PIP_PLATFORMS."""
    index_path = folder / "index.json"
    index = json.loads(index_path.read_text()) if index_path.exists() else {}
    key = f"{platform.name}|cp{python.replace('.', '')}|{spec}"
    cached = index.get(key)
    if cached and (folder / cached).exists():
        return folder / cached
    with tempfile.TemporaryDirectory(dir=folder) as scratch:
        command = [sys.executable, "-m", "pip", "download", "--quiet", "--no-deps",
                   "--only-binary=:all:", "--python-version", python,
                   "--retries", "2", "--timeout", "15",
                   "--dest", scratch, spec]
        name = canonicalize_name(Requirement(spec).name)
        extra = EXTRA_PIP_PLATFORMS.get(name, {}).get(platform.name, ())
        for tag in (*platform.pip_platforms, *extra):
            command += ["--platform", tag]
        done = subprocess.run(command, capture_output=True, text=True)
        wheels = list(Path(scratch).glob("*.whl"))
        if done.returncode != 0 or len(wheels) != 1:
            raise WheelError(f"pip download {spec} for {platform.name}, Python {python} failed: "
                             f"{(done.stderr or done.stdout).strip()[-800:]}")
        target = folder / wheels[0].name
        os.replace(wheels[0], target)
    index[key] = target.name
    index_path.write_text(json.dumps(index, indent=1, sort_keys=True) + "\n")
    return target


def _requires(wheel: Path) -> list[Requirement]:
    with zipfile.ZipFile(wheel) as archive:
        name = next(n for n in archive.namelist() if n.endswith(".dist-info/METADATA"))
        metadata = archive.read(name).decode("utf-8")
    return [Requirement(line.split(":", 1)[1].strip()) for line in metadata.splitlines()
            if line.startswith("Requires-Dist:")]


def resolve(platform: Platform, folder: Path, python: str) -> list[Path]:
    """The wheels of the bundled closure for `platform` and CPython `python`, downloaded into
    `folder`."""
    folder.mkdir(parents=True, exist_ok=True)
    versions = pins(python)
    todo = bundled_roots()
    seen: set[str] = set()
    wheels = []
    while todo:
        requirement = todo.pop(0)
        name = canonicalize_name(requirement.name)
        if name in seen or name in NOT_BUNDLED or name in LEFT_OUT:
            continue
        if requirement.marker is not None and \
                not requirement.marker.evaluate(markers(platform, python)):
            continue
        seen.add(name)
        version = versions.get(name)
        spec = f"{name}=={version}" if version else f"{name}{requirement.specifier}"
        wheel = _download(spec, platform, python, folder)
        wheels.append(wheel)
        todo += _requires(wheel)
    return sorted(wheels, key=lambda w: w.name)


def family_manifest(manifest: str, family: Family, platforms: list[str],
                    wheels: list[str]) -> str:
    """The repository's manifest for one family's build: its Blender versions, the platforms
    and the wheels (the repository's manifest lists none: they differ by family)."""
    versions = f'blender_version_min = "{family.version_min}"'
    if family.version_max:
        versions += f'\nblender_version_max = "{family.version_max}"'
    manifest, count = re.subn(r'^blender_version_min = "[^"]*"', versions, manifest,
                              count=1, flags=re.M)
    if count != 1:
        raise RuntimeError("blender_manifest.toml has no blender_version_min line")
    lines = [f"platforms = [{', '.join(json.dumps(p) for p in platforms)}]", "wheels = ["]
    lines += [f'  "./wheels/{name}",' for name in wheels]
    block = "\n".join(lines + ["]"])
    manifest, count = re.subn(r"^platforms = \[[^\]]*\]", lambda _: block, manifest,
                              count=1, flags=re.M)
    if count != 1:
        raise RuntimeError("blender_manifest.toml has no platforms line")
    return manifest


def stage(folder: Path, manifest: str, wheels: list[Path]) -> Path:
    """A copy of the extension source with only `wheels` and the given manifest."""
    if folder.exists():
        shutil.rmtree(folder)
    ignore = shutil.ignore_patterns(*STAGE_SKIP, "*.pyc")
    for entry in ROOT.iterdir():
        # hidden entries (.git, every .venv*, caches) never reach the zip (the manifest leaves
        # out ".*"), and a venv holds the checkout's own link (tools/dev_link.py): a copy that
        # followed it would copy the checkout into itself without end
        if entry.name in STAGE_SKIP or entry.name.startswith(".") or entry.name == MANIFEST.name:
            continue
        if entry.is_dir():
            shutil.copytree(entry, folder / entry.name, ignore=ignore, symlinks=True)
        else:
            folder.mkdir(parents=True, exist_ok=True)
            shutil.copy2(entry, folder / entry.name)
    (folder / "wheels").mkdir(parents=True)
    for wheel in wheels:
        shutil.copy2(wheel, folder / "wheels" / wheel.name)
    (folder / MANIFEST.name).write_text(manifest)
    return folder


def blender_ext_path() -> Path:
    """Blender's extension command line tool, found beside the bpy module without importing
    it (importing bpy starts Blender)."""
    import importlib.util

    spec = importlib.util.find_spec("bpy")
    if spec is None or spec.origin is None:
        raise FileNotFoundError("the bpy module is not installed: run `make setup`")
    base = Path(spec.origin).parent
    found = sorted(base.glob("*/scripts/addons_core/bl_pkg/cli/blender_ext.py"))
    if not found:
        raise FileNotFoundError(f"no blender_ext.py under {base}")
    return found[-1]


def build(family: Family, platforms: list[str], wheel_folder: Path, out: Path) -> list[Path]:
    """Resolve, download, stage and build one family; returns one zip per platform."""
    wheels: dict[str, Path] = {}
    for name in platforms:
        for wheel in resolve(PLATFORMS[name], wheel_folder, family.python):
            wheels[wheel.name] = wheel
    manifest = family_manifest(MANIFEST.read_text(), family, platforms, sorted(wheels))
    version = tomllib.loads(manifest)["version"]
    out.mkdir(parents=True, exist_ok=True)
    zips = []
    with tempfile.TemporaryDirectory(dir=out, prefix=".stage-") as scratch:
        source = stage(Path(scratch) / "motionnet", manifest, list(wheels.values()))
        built = Path(scratch) / "built"
        built.mkdir()
        done = subprocess.run([sys.executable, str(blender_ext_path()), "build",
                               "--source-dir", str(source), "--output-dir", str(built),
                               "--split-platforms"], capture_output=True, text=True)
        if done.returncode != 0:
            raise RuntimeError(f"blender_ext.py build failed:\n{done.stdout}{done.stderr}")
        for name in platforms:
            target = out / family.zip_name(version, name)
            os.replace(built / f"motionnet-{version}-{name.replace('-', '_')}.zip", target)
            zips.append(target)
    return zips


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    pythons = [f.python for f in families()]
    parser.add_argument("--family", action="append", choices=pythons,
                        help="the Python of a family (repeat); default: all")
    parser.add_argument("--platform", action="append", choices=sorted(PLATFORMS),
                        help="a Blender platform (repeat); default: all three")
    parser.add_argument("--wheels", type=Path, default=ROOT / "wheels",
                        help="download folder and cache of the wheels (default ./wheels)")
    parser.add_argument("--out", type=Path, default=ROOT / "dist",
                        help="where the zips go (default ./dist)")
    args = parser.parse_args()
    platforms = args.platform or list(PLATFORMS)
    zips = []
    try:
        for chosen in families():
            if args.family is None or chosen.python in args.family:
                zips += build(chosen, platforms, args.wheels.resolve(), args.out.resolve())
    except (WheelError, RuntimeError, FileNotFoundError) as error:
        sys.exit(f"make extension: {error}")
    for path in zips:
        print(f"{path.relative_to(ROOT) if path.is_relative_to(ROOT) else path}: "
              f"{path.stat().st_size / 1e6:.1f} MB")


if __name__ == "__main__":
    main()
