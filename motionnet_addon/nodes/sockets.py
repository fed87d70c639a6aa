"""Node sockets, one class per node_tree socket kind, coloured so links read at a glance."""

from __future__ import annotations

import bpy

from ...node_tree.kinds import SOCKET_KINDS

COLOURS = {
    "scalar": (0.63, 0.63, 0.63, 1.0),  # grey, as Blender's float sockets
    "vector": (0.39, 0.39, 0.78, 1.0),  # blue-violet, as Blender's vector sockets
    "step": (0.95, 0.65, 0.15, 1.0),  # amber: booleans that time things
    "any": (0.85, 0.85, 0.85, 0.6),  # pale: takes whatever it is given
}


def socket_idname(kind: str) -> str:
    return f"MotionNet{kind.capitalize()}Socket"


def _make_socket_class(kind: str) -> type:
    colour = COLOURS[kind]

    def draw(self: bpy.types.NodeSocket, context: bpy.types.Context, layout: bpy.types.UILayout,
             node: bpy.types.Node, text: str) -> None:
        layout.label(text=text)

    def draw_color(self: bpy.types.NodeSocket, context: bpy.types.Context,
                   node: bpy.types.Node) -> tuple[float, float, float, float]:
        return colour

    def draw_color_simple(cls: type[bpy.types.NodeSocket]) -> tuple[float, float, float, float]:
        return colour

    return type(socket_idname(kind), (bpy.types.NodeSocket,), {
        "bl_idname": socket_idname(kind),
        "bl_label": f"MotionNet {kind}",
        "__doc__": f"A {kind} value of a motion network.",
        "motionnet_kind": kind,
        "draw": draw,
        "draw_color": draw_color,
        "draw_color_simple": classmethod(draw_color_simple),
    })


SOCKET_CLASSES = tuple(_make_socket_class(kind) for kind in SOCKET_KINDS)
classes = SOCKET_CLASSES
