"""Every property MotionNet registers says what it does: a tooltip (its description).

Walks every class the add-on registers (operators' properties as `bpy.ops` holds them,
property groups, nodes, the tree, preferences) and every `motionnet*` property it adds to
Blender's own types; properties Blender defines (rna_type, a Node's or an Operator's own) and
hidden ones (filter_glob) are not ours to describe.
"""

from __future__ import annotations

import bpy
from motionnet import motionnet_addon

# the ones issue 16 names: these, at least, must be described
NAMED = {
    "MOTIONNET_OT_trajectory_components": ("vector",),
    "MOTIONNET_OT_expose_parameter": ("path", "low", "high"),
    "MOTIONNET_OT_add_humanoid": ("height", "mass"),
    "MOTIONNET_OT_push": ("duration",),
    "MOTIONNET_OT_retarget_map_preset": ("preset",),
    "MOTIONNET_OT_import_mocap": ("sample_rate", "into"),
    "MOTIONNET_OT_template_save": ("what",),
}


def _properties(cls):
    """(owner name, properties, Blender's own property names) of a registered class."""
    if issubclass(cls, bpy.types.Operator):
        group, name = cls.bl_idname.split(".")
        rna = getattr(getattr(bpy.ops, group), name).get_rna_type()
        return cls.__name__, rna.properties, {"rna_type"}
    rna = cls.bl_rna
    inherited = set(rna.base.properties.keys()) if rna.base is not None else set()
    return cls.__name__, rna.properties, inherited | {"rna_type"}


def _described() -> tuple[dict[str, str], list[str]]:
    """Each property's description by "Owner.property", and the ones without one."""
    seen: dict[str, str] = {}
    for cls in motionnet_addon.classes:
        owner, properties, blender_own = _properties(cls)
        for prop in properties:
            if prop.identifier not in blender_own and not prop.is_hidden:
                seen[f"{owner}.{prop.identifier}"] = prop.description
    for type_name in dir(bpy.types):  # what register() hooks add to Blender's own types
        rna = getattr(getattr(bpy.types, type_name), "bl_rna", None)
        base = getattr(rna, "base", None)
        for prop in getattr(rna, "properties", ()):
            if prop.identifier.startswith("motionnet") and \
                    (base is None or prop.identifier not in base.properties):
                seen[f"{type_name}.{prop.identifier}"] = prop.description
    missing = [name for name, text in seen.items() if not text.strip()]
    return seen, missing


def test_every_motionnet_property_has_a_tooltip():
    seen, missing = _described()
    assert len(seen) > 250  # the walk reaches the operators, groups, nodes and Blender types
    assert "MotionNetSceneSettings.pushes" in seen and "Scene.motionnet" in seen
    unexpected = sorted(missing)
    assert not unexpected, f"{len(unexpected)} properties without a tooltip: {unexpected}"


def test_the_properties_issue_16_names_have_tooltips():
    seen, _ = _described()
    for owner, names in NAMED.items():
        for name in names:
            assert len(seen[f"{owner}.{name}"]) > 10, f"{owner}.{name}: {seen[f'{owner}.{name}']!r}"
