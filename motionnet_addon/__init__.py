"""The Blender layer of MotionNet: the only package that imports bpy.

It converts and displays; physics and graph evaluation happen in the pure packages.
"""

classes: tuple = ()


def register() -> None:
    import bpy

    for cls in classes:
        bpy.utils.register_class(cls)


def unregister() -> None:
    import bpy

    for cls in reversed(classes):
        bpy.utils.unregister_class(cls)
