"""Controllers as JSON files: import and export of the controller tree."""


# its modules that register classes, in order (properties, operators, panels); unregistered in
# reverse. Named, not imported: importing one module of a feature loads no other.
MODULES = ("operators",)
