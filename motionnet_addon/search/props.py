"""`scene.motionnet_search`: the Search panel's spec, archive, workers and budget, the spec's
parameters and objectives as the panel lists them, and the last search's progress; where a
scene's search archive goes."""

# Blender's class names (MOTIONNET_OT_verb, MOTIONNET_PT_panel) are not CapWords.
# ruff: noqa: N801

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import bpy

from ...node_tree.errors import FormatError, NodeTreeError
from ...node_tree.json_format import save
from ...physics.search import load_spec, spec_from_dict
from ...physics.search.spec import parse_spec_text
from ..errors import MotionNetError
from ..nodes.convert import tree_to_graph
from ..nodes.fcurves import scene_fps
from ..preferences import cache_folder

if TYPE_CHECKING:

    from ...node_tree.graph import Graph
    from ...physics.search.spec import SearchSpec



class SearchError(MotionNetError):
    """A search that cannot start or finish: names the spec, tree, archive or scheduler."""


def default_folder(spec_path: str | Path, tree_name: str = "") -> Path:
    """cache/search/<spec stem>[-<tree>]: one archive per problem, so Start resumes it."""

    stem = Path(spec_path).stem or "search"
    if tree_name:
        stem += "-" + bpy.path.clean_name(tree_name)
    return Path(cache_folder()) / "search" / stem


def _spec_data(spec_path: Path) -> dict:
    """The spec file's data, read as the search reads it (physics.search.spec: UTF-8, no
    duplicate keys, no nesting too deep, no huge integers), or a typed error."""

    try:
        raw = spec_path.read_bytes()
    except OSError as error:
        raise SearchError(f"cannot read the search spec {spec_path}: {error.strerror}") from None
    data = parse_spec_text(raw, str(spec_path))
    if not isinstance(data, dict):
        raise FormatError("$", f"expected an object, got {type(data).__name__}")
    return data


def spec_for_tree(spec_path: str | Path, graph: Graph) -> SearchSpec:
    """The spec file's cost, objective and search settings for a controller graph.

    The graph's exposed parameters and their bounds (the Controller panel) are searched; of the
    spec's "parameters" entries only the hard limits are kept (entries naming a parameter the
    graph does not expose are the spec's FormatError, listing what it exposes).
    """

    spec_path = Path(spec_path)
    data = _spec_data(spec_path)
    parameters = data.get("parameters", [])
    if isinstance(parameters, list):
        data["parameters"] = [{k: v for k, v in item.items() if k not in ("low", "high")}
                              if isinstance(item, dict) else item for item in parameters]
    with tempfile.TemporaryDirectory(prefix="motionnet-search-") as folder:
        controller = Path(folder) / "controller.json"
        save(graph, controller)
        data["controller"] = str(controller)
        return spec_from_dict(data, spec_path.parent)


# -- scene settings ---------------------------------------------------------------------------
def _refresh(self: MotionNetSearchSettings, context: bpy.types.Context) -> None:
    refresh_spec_info(self.id_data)


class MotionNetSearchParameter(bpy.types.PropertyGroup):
    """A searched parameter as the panel lists it (read from the spec, for display)."""

    low: bpy.props.FloatProperty(name="Low", description="low end of the range the search "
                                 "now samples the parameter in (the spec's, then as it grows)")
    high: bpy.props.FloatProperty(name="High", description="high end of the range the search "
                                  "now samples the parameter in (the spec's, then as it grows)")
    limit_low: bpy.props.FloatProperty(name="Limit Low", description="the spec's hard lower "
                                       "limit, if any: the sampled range never grows below it")
    limit_high: bpy.props.FloatProperty(name="Limit High", description="the spec's hard upper "
                                        "limit, if any: the sampled range never grows above it")
    value: bpy.props.FloatProperty(name="Played", description="the value the last Play gave")
    played: bpy.props.BoolProperty(description="whether Play has given the parameter a value "
                                   "(shown next to it)")


class MotionNetSearchObjective(bpy.types.PropertyGroup):
    """An objective: its asked range, and the value to play."""

    low: bpy.props.FloatProperty(name="Low", description="low end of the objective range the "
                                 "spec asks the search to cover")
    high: bpy.props.FloatProperty(name="High", description="high end of the objective range "
                                  "the spec asks the search to cover")
    value: bpy.props.FloatProperty(name="Objective", precision=4,
                                   description="the objective to play (e.g. a height or a "
                                   "distance): the archive's interpolation gives the parameters")


class MotionNetSearchSettings(bpy.types.PropertyGroup):
    source: bpy.props.EnumProperty(
        name="Controller", update=_refresh, description="which controller the search varies",
        items=[("SPEC", "Spec's Controller", "search the controller file the spec names"),
               ("TREE", "Scene's Controller", "search the scene's controller tree and its "
                "exposed parameters; the spec gives the cost, objective and budget")])
    spec_path: bpy.props.StringProperty(name="Spec", subtype="FILE_PATH", update=_refresh,
                                        description="the search spec (JSON): cost, "
                                        "objective, budget, parameter limits")
    archive_folder: bpy.props.StringProperty(
        name="Archive", subtype="DIR_PATH",
        description="where the archive, the export and the plot go (empty: the cache "
        "folder's search/<spec>); an archive there is resumed")
    workers: bpy.props.IntProperty(name="Workers", default=0, min=0, max=256,
                                   description="worker processes (0: one per CPU)")
    budget: bpy.props.IntProperty(name="Budget", default=0, min=0,
                                  description="rollouts in all, archived ones included (0: the "
                                  "spec's budget)")
    scheduler: bpy.props.StringProperty(name="Scheduler", description="a Dask scheduler "
                                        "address (tcp://host:8786) to run the rollouts on a "
                                        "cluster; empty: this machine")
    fresh: bpy.props.BoolProperty(name="Start Over", description="discard the archive in the "
                                  "folder instead of resuming it")
    parameters: bpy.props.CollectionProperty(
        type=MotionNetSearchParameter,
        description="the parameters the spec searches, with their bounds (read-only)")
    objectives: bpy.props.CollectionProperty(
        type=MotionNetSearchObjective,
        description="the spec's objectives, each with its range and the value to play")
    spec_error: bpy.props.StringProperty(description="why the spec could not be read (empty: "
                                         "it was read)")
    status: bpy.props.StringProperty(name="Status", description="the progress or result of "
                                     "the running or last search (read-only)")
    bounds: bpy.props.StringProperty(name="Bounds", description="the current sampling bounds")
    rollouts: bpy.props.IntProperty(description="rollouts done so far, archived ones "
                                    "included (read-only)")
    successes: bpy.props.IntProperty(description="rollouts so far that succeeded: standing, "
                                     "within the cost and the objective range (read-only)")
    total: bpy.props.IntProperty(description="rollouts the search does in all, its budget "
                                 "(read-only)")
    parameterised_path: bpy.props.StringProperty(
        name="Parameterised", subtype="FILE_PATH",
        description="the parameterised controller Play reads (written by each search)")
    plot_image: bpy.props.PointerProperty(type=bpy.types.Image, name="Plot",
                                          description="the last search's plot: the objectives "
                                          "achieved and the success rate")


def search_spec(scene: bpy.types.Scene) -> tuple[SearchSpec, bpy.types.NodeTree | None]:
    """The spec the scene's search settings describe, and the tree searched (or None)."""

    settings = scene.motionnet_search
    if not settings.spec_path:
        raise SearchError("choose a search spec file in the Search panel")
    spec_path = Path(bpy.path.abspath(settings.spec_path))
    if settings.source == "TREE":
        tree = scene.motionnet.tree
        if tree is None:
            raise SearchError("the scene has no controller tree: choose one in the Controller "
                              "panel, or search the spec's controller")
        return spec_for_tree(spec_path, tree_to_graph(tree, scene_fps(scene))), tree

    if not spec_path.is_file():
        raise SearchError(f"no search spec at {spec_path}")
    return load_spec(spec_path), None


def search_folder(scene: bpy.types.Scene, tree: bpy.types.NodeTree | None = None) -> Path:
    settings = scene.motionnet_search
    if settings.archive_folder:
        return Path(bpy.path.abspath(settings.archive_folder))
    return default_folder(bpy.path.abspath(settings.spec_path),
                          tree.name if tree is not None else "")


def show_spec(settings: MotionNetSearchSettings, spec: SearchSpec) -> None:
    """The spec's parameters and objective range into the panel's lists."""
    settings.spec_error = ""
    old = {o.name: o.value for o in settings.objectives}
    settings.parameters.clear()
    for p in spec.parameters:
        item = settings.parameters.add()
        item.name = f"{p.node}:{p.path}"
        item.low, item.high = p.low, p.high
        item.limit_low, item.limit_high = p.limit_low, p.limit_high
    settings.objectives.clear()
    for name, (low, high) in zip(spec.objective_names, spec.objective_range, strict=True):
        item = settings.objectives.add()
        item.name, item.low, item.high = name, low, high
        item.value = old.get(name, (low + high) / 2)


def refresh_spec_info(scene: bpy.types.Scene) -> None:
    """Re-read the spec for the panel; a bad spec shows its message instead."""

    settings = scene.motionnet_search
    try:
        spec, _ = search_spec(scene)
    except (NodeTreeError, MotionNetError, OSError) as error:
        settings.spec_error = describe_error(error)
        return
    show_spec(settings, spec)


def describe_error(error: BaseException) -> str:
    text = str(error) or type(error).__name__
    return text if isinstance(error, MotionNetError | OSError) else \
        f"{type(error).__name__}: {text}"


classes = (MotionNetSearchParameter, MotionNetSearchObjective, MotionNetSearchSettings)


def register() -> None:
    bpy.types.Scene.motionnet_search = bpy.props.PointerProperty(
        type=MotionNetSearchSettings, description="the Search panel's settings and the last "
        "search's progress")


def unregister() -> None:
    del bpy.types.Scene.motionnet_search
