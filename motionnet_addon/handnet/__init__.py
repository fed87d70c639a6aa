"""The hand-configuration learner (thesis chapter 6): depth source, training, live recognition, its
view objects and the Kinect panels."""


# its modules that register classes, in order (properties, operators, panels); unregistered in
# reverse. Named, not imported: importing one module of a feature loads no other.
MODULES = ("props", "operators", "panels")
