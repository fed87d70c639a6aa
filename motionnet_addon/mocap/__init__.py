"""Motion capture: BVH import through Blender's importer, retargeting to the character, and the
tracking network built from it."""


# its modules that register classes, in order (properties, operators, panels); unregistered in
# reverse. Named, not imported: importing one module of a feature loads no other.
MODULES = ("operators",)
