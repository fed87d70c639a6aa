"""The simulated character: the armature built from its description, Add Humanoid and Import MJCF,
the per-joint gains, and the Character panel."""


# its modules that register classes, in order (properties, operators, panels); unregistered in
# reverse. Named, not imported: importing one module of a feature loads no other.
MODULES = ("props", "operators", "joint_gains", "panels")
