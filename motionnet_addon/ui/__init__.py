"""Shared pieces of the interface: the generic list operator, the sidebar panel base, exact (double)
properties, images and plots, the online-access check."""


# its modules that register classes, in order (properties, operators, panels); unregistered in
# reverse. Named, not imported: importing one module of a feature loads no other.
MODULES = ("list_ops",)
