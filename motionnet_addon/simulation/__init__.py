"""The live run: the scene's run settings and keyed pushes, the modal Simulate operator (its
stepping in runner.py), the background warm-up of the physics step, and the Simulation panel."""


# its modules that register classes, in order (properties, operators, panels); unregistered in
# reverse. Named, not imported: importing one module of a feature loads no other.
MODULES = ("props", "operators", "panels")
