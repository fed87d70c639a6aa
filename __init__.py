"""MotionNet Blender extension entry point: register()/unregister() only.

The add-on's Blender layer lives in motionnet_addon/; it is imported inside these functions so that
importing the extension package (e.g. by Blender's extension tooling) stays cheap.
"""


def register() -> None:
    from . import motionnet_addon

    motionnet_addon.register()


def unregister() -> None:
    from . import motionnet_addon

    motionnet_addon.unregister()
