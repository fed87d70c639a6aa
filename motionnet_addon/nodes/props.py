"""How each node_tree property type lives on a Blender node, read and written losslessly.

One `Adapter` per `PropertyDecl.type` declares the RNA properties the generated node class gets
(`annotations`), converts between the node and the plain value a `Graph` holds (`read`,
`write`) and draws it. Floats are kept in double precision (`exact`); splines and step keys are
F-curves of the tree's Action (`fcurves`); the rest are native Blender properties.
"""

from __future__ import annotations

import copy
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any, TypeVar, cast

import bpy
import numpy as np

from ...node_tree.channels import COMPONENTS, CONTROL_CHANNELS
from ...node_tree.kinds import SOCKET_KINDS, NodeKind, PropertyDecl, StepKeys
from ...node_tree.spline import Keyframe, Spline, recalculate_handles
from ..errors import ConversionError
from ..ui import exact
from . import fcurves
from .identity import sync_all_group_sockets

NONE_ITEM = "_NONE"  # Blender enum identifiers cannot be "": node_tree's "" (no component)
RESERVED = set(dir(bpy.types.Node)) | {"keys", "values", "items", "get", "name", "type"}


@dataclass
class Context:
    """What converting a property needs beyond the node: the time unit and the group trees."""

    fps: float
    group_trees: dict = field(default_factory=dict)  # group name -> MotionNetTree


def rna_name(decl: PropertyDecl) -> str:
    """The node attribute of a declared property (renamed where Blender's Node has one)."""
    return f"{decl.name}_" if decl.name in RESERVED else decl.name


_T = TypeVar("_T")


def _default(decl: PropertyDecl, fallback: _T) -> _T:
    """The declared default, `fallback` if it has none: node_tree.kinds declares it of the
    property's type (a float's a number, a vector's three), which `fallback` names."""
    return cast(_T, decl.default or fallback)


def _enum_id(choice: str) -> str:
    return choice if choice else NONE_ITEM


def _enum_value(identifier: str) -> str:
    return "" if identifier == NONE_ITEM else identifier


def _enum_items(choices: Iterable[str]) -> list[tuple[str, str, str]]:
    return [(_enum_id(c), c or "none", "") for c in choices]


def _node_where(node: bpy.types.Node) -> str:
    return fcurves.describe_node(node)


class Adapter:
    """The default: one native RNA property of the same name."""

    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        raise NotImplementedError

    def init(self, node: bpy.types.Node, decl: PropertyDecl) -> None:
        """Set the declared default on a node just added in the editor."""
        self.write(node, decl, decl.default, Context(fcurves.scene_fps()))

    def read(self, node: bpy.types.Node, decl: PropertyDecl, ctx: Context) -> Any:
        return getattr(node, rna_name(decl))

    def write(self, node: bpy.types.Node, decl: PropertyDecl, value: Any, ctx: Context) -> None:
        setattr(node, rna_name(decl), value)

    def draw(self, node: bpy.types.Node, decl: PropertyDecl, layout: bpy.types.UILayout,
             full: bool) -> None:
        layout.prop(node, rna_name(decl))


class FloatAdapter(Adapter):
    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        return {rna_name(decl): exact.float_property(rna_name(decl), float(_default(decl, 0.0)),
                                                     name=decl.name, description=decl.doc)}

    def read(self, node: bpy.types.Node, decl: PropertyDecl, ctx: Context) -> float:
        return exact.get_float(node, rna_name(decl), float(_default(decl, 0.0)))

    def write(self, node: bpy.types.Node, decl: PropertyDecl, value: Any, ctx: Context) -> None:
        exact.set_float(node, rna_name(decl), value)


class IntAdapter(Adapter):
    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        return {rna_name(decl): bpy.props.IntProperty(name=decl.name, description=decl.doc,
                                                      default=int(_default(decl, 0)))}

    def read(self, node: bpy.types.Node, decl: PropertyDecl, ctx: Context) -> int:
        return int(getattr(node, rna_name(decl)))


class BoolAdapter(Adapter):
    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        return {rna_name(decl): bpy.props.BoolProperty(name=decl.name, description=decl.doc,
                                                       default=bool(decl.default))}

    def read(self, node: bpy.types.Node, decl: PropertyDecl, ctx: Context) -> bool:
        return bool(getattr(node, rna_name(decl)))


class StringAdapter(Adapter):
    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        return {rna_name(decl): bpy.props.StringProperty(name=decl.name, description=decl.doc,
                                                         default=str(decl.default or ""))}

    def read(self, node: bpy.types.Node, decl: PropertyDecl, ctx: Context) -> str:
        return str(getattr(node, rna_name(decl)))


class EnumAdapter(Adapter):
    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        return {rna_name(decl): bpy.props.EnumProperty(
            name=decl.name, description=decl.doc, items=_enum_items(decl.choices),
            default=_enum_id(_default(decl, "")))}

    def read(self, node: bpy.types.Node, decl: PropertyDecl, ctx: Context) -> str:
        return _enum_value(getattr(node, rna_name(decl)))

    def write(self, node: bpy.types.Node, decl: PropertyDecl, value: Any, ctx: Context) -> None:
        if value not in decl.choices:
            raise ConversionError(f"{_node_where(node)}: {decl.name} '{value}' is not one of "
                                  f"{decl.choices}", nodes=(node.name,))
        setattr(node, rna_name(decl), _enum_id(value))


class VectorAdapter(Adapter):
    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        return {rna_name(decl): exact.vector_property(
            rna_name(decl), tuple(_default(decl, (0.0, 0.0, 0.0))), name=decl.name,
            description=decl.doc)}

    def read(self, node: bpy.types.Node, decl: PropertyDecl,
             ctx: Context) -> tuple[float, float, float]:
        return exact.get_vector(node, rna_name(decl), _default(decl, (0.0, 0.0, 0.0)))

    def write(self, node: bpy.types.Node, decl: PropertyDecl, value: Any, ctx: Context) -> None:
        exact.set_vector(node, rna_name(decl), value)


class NumberAdapter(Adapter):
    """A float or a 3-vector (Constant.value): a switch and one exact property for each."""

    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        name = rna_name(decl)
        return {
            name: exact.float_property(name, 0.0, name=decl.name, description=decl.doc),
            f"{name}_vector": exact.vector_property(f"{name}_vector", name=decl.name,
                                                     description=decl.doc),
            f"{name}_is_vector": bpy.props.BoolProperty(name="Vector",
                                                        description="a 3-vector, not a scalar"),
        }

    def read(self, node: bpy.types.Node, decl: PropertyDecl,
             ctx: Context) -> float | tuple[float, float, float]:
        name = rna_name(decl)
        if getattr(node, f"{name}_is_vector"):
            return exact.get_vector(node, f"{name}_vector", (0.0, 0.0, 0.0))
        return exact.get_float(node, name, 0.0)

    def write(self, node: bpy.types.Node, decl: PropertyDecl, value: Any, ctx: Context) -> None:
        name = rna_name(decl)
        is_vector = isinstance(value, (list, tuple))
        setattr(node, f"{name}_is_vector", is_vector)
        if is_vector:
            exact.set_vector(node, f"{name}_vector", value)
        else:
            exact.set_float(node, name, value)

    def draw(self, node: bpy.types.Node, decl: PropertyDecl, layout: bpy.types.UILayout,
             full: bool) -> None:
        name = rna_name(decl)
        row = layout.row(align=True)
        row.prop(node, f"{name}_vector" if getattr(node, f"{name}_is_vector") else name,
                 text="")
        row.prop(node, f"{name}_is_vector", text="", icon="EMPTY_AXIS")


class SplinesAdapter(Adapter):
    """Trajectory splines: F-curves `["<curve_name>_<i>"]` of the tree's action."""

    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        return {}

    def init(self, node: bpy.types.Node, decl: PropertyDecl) -> None:
        fps = fcurves.scene_fps()
        default = Spline(recalculate_handles((Keyframe(0.0, 0.0), Keyframe(1.0, 0.0))))
        self.write(node, decl, (default,), Context(fps))

    def read(self, node: bpy.types.Node, decl: PropertyDecl, ctx: Context) -> tuple[Spline, ...]:
        where = _node_where(node)
        curves = fcurves.node_curves(node, (1, 3))
        try:
            return tuple(fcurves.spline_from_fcurve(fc, ctx.fps, where, len(curves))
                         for fc in curves)
        except ValueError as error:  # a SplineError: e.g. keys at the same time
            raise ConversionError(f"{where}: {error}", nodes=(node.name,)) from None

    def write(self, node: bpy.types.Node, decl: PropertyDecl, value: Any, ctx: Context) -> None:
        tree = node.id_data
        fcurves.remove_node_fcurves(tree, node.curve_name)
        for index, spline in enumerate(value):
            if not isinstance(spline, Spline):
                raise ConversionError(f"{_node_where(node)}: spline {index} is {spline!r}",
                                      nodes=(node.name,))
            fcurve = fcurves.new_fcurve(tree, node.curve_name, index, fcurves.curve_title(node))
            fcurves.write_spline(fcurve, spline, ctx.fps)

    def draw(self, node: bpy.types.Node, decl: PropertyDecl, layout: bpy.types.UILayout,
             full: bool) -> None:
        curves = fcurves.node_fcurves(node.id_data, node.curve_name)
        keys = sum(len(fc.keyframe_points) for fc in curves)
        layout.label(text=f"{len(curves)} F-curve{'s' * (len(curves) != 1)}, {keys} keys",
                     icon="GRAPH")
        if full:
            row = layout.row(align=True)
            row.operator("motionnet.trajectory_components", text="Scalar").vector = False
            row.operator("motionnet.trajectory_components", text="Vector").vector = True
            layout.operator("motionnet.show_curves", icon="GRAPH")


class StepsAdapter(Adapter):
    """A step function's (time, level) keys: one CONSTANT F-curve of the tree's action."""

    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        return {}

    def read(self, node: bpy.types.Node, decl: PropertyDecl, ctx: Context) -> StepKeys:
        (curve,) = fcurves.node_curves(node, (1,))
        keys, _ = fcurves.steps_from_fcurve(curve, ctx.fps, _node_where(node))
        return keys

    def write(self, node: bpy.types.Node, decl: PropertyDecl, value: Any, ctx: Context) -> None:
        tree = node.id_data
        periodic = PERIODIC.read(node, None, ctx)
        fcurves.remove_node_fcurves(tree, node.curve_name)
        fcurve = fcurves.new_fcurve(tree, node.curve_name, 0, fcurves.curve_title(node))
        fcurves.write_steps(fcurve, value, periodic, ctx.fps)

    def draw(self, node: bpy.types.Node, decl: PropertyDecl, layout: bpy.types.UILayout,
             full: bool) -> None:
        curves = fcurves.node_fcurves(node.id_data, node.curve_name)
        count = len(curves[0].keyframe_points) if curves else 0
        layout.label(text=f"{count} step keys", icon="IPO_CONSTANT")
        if full:
            layout.operator("motionnet.show_curves", icon="GRAPH")


def _get_periodic(node: bpy.types.Node) -> bool:
    curves = fcurves.node_fcurves(node.id_data, node.curve_name)
    if curves:
        return fcurves.is_periodic(curves[0])
    return bool(node.get("mn_periodic", True))


def _set_periodic(node: bpy.types.Node, value: bool) -> None:
    node["mn_periodic"] = bool(value)  # kept for a node whose curve is not written yet
    curves = fcurves.node_fcurves(node.id_data, node.curve_name)
    if curves:
        fcurves.set_periodic(curves[0], bool(value))


class PeriodicAdapter(Adapter):
    """StepFunction.periodic is the Cycles modifier on its F-curve: one truth, two views."""

    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        return {rna_name(decl): bpy.props.BoolProperty(
            name=decl.name, description=decl.doc, get=_get_periodic, set=_set_periodic)}

    def init(self, node: bpy.types.Node, decl: PropertyDecl) -> None:
        _set_periodic(node, bool(decl.default))

    def read(self, node: bpy.types.Node, decl: PropertyDecl | None, ctx: Context) -> bool:
        return _get_periodic(node)  # `decl` unused: StepsAdapter reads it without one

    def write(self, node: bpy.types.Node, decl: PropertyDecl, value: Any, ctx: Context) -> None:
        _set_periodic(node, bool(value))


PERIODIC = PeriodicAdapter()


class SamplesAdapter(Adapter):
    """Dense samples (motion capture): a flat double array and its width (1 or 3)."""

    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        return {}

    def read(self, node: bpy.types.Node, decl: PropertyDecl,
             ctx: Context) -> tuple[float, ...] | tuple[tuple[float, ...], ...]:
        flat = [float(v) for v in node.get("mn_samples", ())]
        width = int(node.get("mn_samples_width", 1))
        if width == 3:
            return tuple(tuple(flat[i:i + 3]) for i in range(0, len(flat), 3))
        return tuple(flat)

    def write(self, node: bpy.types.Node, decl: PropertyDecl, value: Any, ctx: Context) -> None:
        values = list(value)
        width = 3 if values and isinstance(values[0], (list, tuple)) else 1
        flat = np.asarray(values, dtype=np.float64).ravel()
        node["mn_samples"] = flat.tolist()
        node["mn_samples_width"] = width

    def draw(self, node: bpy.types.Node, decl: PropertyDecl, layout: bpy.types.UILayout,
             full: bool) -> None:
        width = int(node.get("mn_samples_width", 1))
        count = len(node.get("mn_samples", ())) // max(width, 1)
        layout.label(text=f"{count} {'vector' if width == 3 else 'scalar'} samples",
                     icon="SEQ_HISTOGRAM")


class MotionNetTargetItem(bpy.types.PropertyGroup):
    """One control target of a ControlOutput node: channel, joint or body, component, scale."""

    channel: bpy.props.EnumProperty(
        name="Channel", items=[(n, n, s.doc) for n, s in CONTROL_CHANNELS.items()],
        description="the control channel this target drives (a joint angle, a gain, a "
                    "virtual force, ...)")
    target: bpy.props.StringProperty(name="Target", description="joint or body name")
    component: bpy.props.EnumProperty(name="Component",
                                      items=_enum_items(("",) + COMPONENTS),
                                      description="the one component of a vector channel "
                                      "this target drives (empty: the whole channel)")
    scale: exact.float_property("scale", 1.0, name="Scale",
                                description="-1 mirrors (the right arm's angle inverted)")
    scale_vector: exact.vector_property("scale_vector", (1.0, 1.0, 1.0), name="Scale",
                                        description="per-component factors the value is "
                                        "multiplied by (-1 mirrors that component)")
    scale_is_vector: bpy.props.BoolProperty(name="Per component",
                                            description="scale each component separately")


class TargetsAdapter(Adapter):
    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        return {rna_name(decl): bpy.props.CollectionProperty(
                    type=MotionNetTargetItem, name=decl.name,
                    description="the control channels this output drives"),
                f"{rna_name(decl)}_index": bpy.props.IntProperty(
                    description="the target selected in the list")}

    def read(self, node: bpy.types.Node, decl: PropertyDecl,
             ctx: Context) -> tuple[dict[str, Any], ...]:
        out = []
        for item in getattr(node, rna_name(decl)):
            scale: float | tuple[float, float, float]
            if item.scale_is_vector:
                scale = exact.get_vector(item, "scale_vector", (1.0, 1.0, 1.0))
            else:
                scale = exact.get_float(item, "scale", 1.0)
            out.append({"channel": item.channel, "target": item.target or None,
                        "component": _enum_value(item.component) or None, "scale": scale})
        return tuple(out)

    def write(self, node: bpy.types.Node, decl: PropertyDecl, value: Any, ctx: Context) -> None:
        items = getattr(node, rna_name(decl))
        items.clear()
        for index, target in enumerate(value):
            item = items.add()
            channel = target.get("channel")
            if channel not in CONTROL_CHANNELS:
                raise ConversionError(f"{_node_where(node)} target {index}: unknown control "
                                      f"channel '{channel}'", nodes=(node.name,))
            item.channel = channel
            item.target = target.get("target") or ""
            item.component = _enum_id(target.get("component") or "")
            scale = target.get("scale", 1.0)
            item.scale_is_vector = isinstance(scale, (list, tuple))
            if item.scale_is_vector:
                exact.set_vector(item, "scale_vector", scale)
            else:
                exact.set_float(item, "scale", scale)

    def draw(self, node: bpy.types.Node, decl: PropertyDecl, layout: bpy.types.UILayout,
             full: bool) -> None:
        items = getattr(node, rna_name(decl))
        if not full:
            for item in items:
                text = item.channel + (f"[{item.target}]" if item.target else "")
                component = _enum_value(item.component)
                layout.label(text=text + (f".{component}" if component else ""), icon="FORWARD")
            return
        name = rna_name(decl)
        row = layout.row()
        row.template_list("UI_UL_list", f"motionnet_targets_{node.name}", node, name, node,
                          f"{name}_index", rows=2)
        column = row.column(align=True)
        column.operator("motionnet.target_add", icon="ADD", text="")
        column.operator("motionnet.target_remove", icon="REMOVE", text="")
        index = getattr(node, f"{name}_index")
        if 0 <= index < len(items):
            item = items[index]
            box = layout.box()
            box.prop(item, "channel")
            spec = CONTROL_CHANNELS[item.channel]
            if spec.target != "none":
                box.prop(item, "target")
            if spec.kind == "vector":
                box.prop(item, "component")
            row = box.row(align=True)
            row.prop(item, "scale_vector" if item.scale_is_vector else "scale")
            row.prop(item, "scale_is_vector", text="", icon="EMPTY_AXIS")


class MotionNetInterfaceItem(bpy.types.PropertyGroup):
    """One socket of a group's interface (on its GroupInput or GroupOutput node)."""

    def _changed(self, context: bpy.types.Context) -> None:
        sync_all_group_sockets()

    name: bpy.props.StringProperty(name="Name", default="value", update=_changed)
    kind: bpy.props.EnumProperty(name="Kind", items=[(k, k, "") for k in SOCKET_KINDS],
                                 update=_changed, description="the kind of value the socket "
                                 "carries (a number, a vector, a step)")


class InterfaceAdapter(Adapter):
    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        return {rna_name(decl): bpy.props.CollectionProperty(
                    type=MotionNetInterfaceItem,
                    description="the sockets this group node shows, in order"),
                f"{rna_name(decl)}_index": bpy.props.IntProperty(
                    description="the socket selected in the list")}

    def read(self, node: bpy.types.Node, decl: PropertyDecl,
             ctx: Context) -> tuple[tuple[str, str], ...]:
        return tuple((item.name, item.kind) for item in getattr(node, rna_name(decl)))

    def write(self, node: bpy.types.Node, decl: PropertyDecl, value: Any, ctx: Context) -> None:
        items = getattr(node, rna_name(decl))
        items.clear()
        for name, kind in value:
            item = items.add()
            item.name = name
            item.kind = kind
        node.sync_sockets()

    def draw(self, node: bpy.types.Node, decl: PropertyDecl, layout: bpy.types.UILayout,
             full: bool) -> None:
        if not full:
            return
        name = rna_name(decl)
        row = layout.row()
        row.template_list("UI_UL_list", f"motionnet_interface_{node.name}", node, name, node,
                          f"{name}_index", rows=2)
        column = row.column(align=True)
        column.operator("motionnet.interface_add", icon="ADD", text="")
        column.operator("motionnet.interface_remove", icon="REMOVE", text="")
        items = getattr(node, name)
        index = getattr(node, f"{name}_index")
        if 0 <= index < len(items):
            layout.prop(items[index], "name")
            layout.prop(items[index], "kind")


def _poll_group_tree(self: bpy.types.Node, tree: bpy.types.NodeTree) -> bool:
    return tree.bl_idname == "MotionNetTree" and tree.is_group and tree != self.id_data


def _group_changed(self: bpy.types.Node, context: bpy.types.Context) -> None:
    self.sync_sockets()


class GroupAdapter(Adapter):
    """Group.group names a saved group: here a pointer to that group's tree."""

    def annotations(self, decl: PropertyDecl) -> dict[str, Any]:
        return {"group_tree": bpy.props.PointerProperty(
            type=bpy.types.NodeTree, name="Group", poll=_poll_group_tree,
            update=_group_changed, description=decl.doc)}

    def init(self, node: bpy.types.Node, decl: PropertyDecl) -> None:
        pass

    def read(self, node: bpy.types.Node, decl: PropertyDecl, ctx: Context) -> str:
        tree = node.group_tree
        return "" if tree is None else group_name(tree)

    def write(self, node: bpy.types.Node, decl: PropertyDecl, value: Any, ctx: Context) -> None:
        tree = ctx.group_trees.get(value)
        if value and tree is None:
            raise ConversionError(f"{_node_where(node)}: no saved group '{value}'",
                                  nodes=(node.name,))
        node.group_tree = tree
        node.sync_sockets()

    def draw(self, node: bpy.types.Node, decl: PropertyDecl, layout: bpy.types.UILayout,
             full: bool) -> None:
        layout.template_ID(node, "group_tree", new="motionnet.group_new")


def group_name(tree: bpy.types.NodeTree) -> str:
    """The name of a group tree inside a Graph (datablock names may carry a .001)."""
    return tree.group_name or tree.name


ADAPTERS: dict[str, Adapter] = {
    "float": FloatAdapter(),
    "int": IntAdapter(),
    "bool": BoolAdapter(),
    "string": StringAdapter(),
    "enum": EnumAdapter(),
    "vector": VectorAdapter(),
    "number": NumberAdapter(),
    "splines": SplinesAdapter(),
    "steps": StepsAdapter(),
    "samples": SamplesAdapter(),
    "targets": TargetsAdapter(),
    "interface": InterfaceAdapter(),
}
SPECIAL: dict[tuple[str, str], Adapter] = {
    ("StepFunction", "periodic"): PERIODIC,
    ("Group", "group"): GroupAdapter(),
}
CURVE_TYPES = ("splines", "steps")


def adapter(kind_name: str, decl: PropertyDecl) -> Adapter:
    special = SPECIAL.get((kind_name, decl.name))
    if special is not None:
        return special
    try:
        return ADAPTERS[decl.type]
    except KeyError:
        raise ConversionError(f"node kind {kind_name}: property type '{decl.type}' has no "
                              f"Blender form") from None


def read_properties(node: bpy.types.Node, kind: NodeKind, ctx: Context) -> dict:
    try:
        return {decl.name: adapter(kind.name, decl).read(node, decl, ctx)
                for decl in kind.properties}
    except ConversionError as error:
        if error.nodes:
            raise
        raise ConversionError(str(error), nodes=(node.name,)) from None


def write_properties(node: bpy.types.Node, kind: NodeKind, properties: dict,
                     ctx: Context) -> None:
    declared = {decl.name for decl in kind.properties}
    for name in properties:
        if name not in declared:
            raise ConversionError(f"{_node_where(node)}: '{name}' is not a property of "
                                  f"{kind.name}", nodes=(node.name,))
    # periodic before keys: writing the keys' curve reads it
    for decl in sorted(kind.properties, key=lambda d: d.type in CURVE_TYPES):
        value = properties.get(decl.name, copy.deepcopy(decl.default))
        adapter(kind.name, decl).write(node, decl, value, ctx)


classes = (MotionNetTargetItem, MotionNetInterfaceItem)
