"""The sampling search from Blender: its settings, the background job, the archive plot, Play, and
the Search panel."""


# its modules that register classes, in order (properties, operators, panels); unregistered in
# reverse. Named, not imported: importing one module of a feature loads no other.
MODULES = ("props", "operators", "panels")
