"""The robot link (thesis chapter 5): connecting, streaming postures, the joint map, footstep
planning, and the Robot panels."""


# its modules that register classes, in order (properties, operators, panels); unregistered in
# reverse. Named, not imported: importing one module of a feature loads no other.
MODULES = ("operators", "panels")
