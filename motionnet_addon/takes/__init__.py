"""Takes: the scene's frame range simulated and baked into an Action on its own NLA track, and the
Takes panel."""


# its modules that register classes, in order (properties, operators, panels); unregistered in
# reverse. Named, not imported: importing one module of a feature loads no other.
MODULES = ("operators", "panels")
