"""The motion network editor: the node tree, its sockets and nodes (generated from node_tree's
kinds), the F-curves they keep, conversion to and from node_tree.Graph, templates, the Add menu
and the controller panel."""


# its modules that register classes, in order (properties, operators, panels); unregistered in
# reverse. Named, not imported: importing one module of a feature loads no other.
MODULES = ("sockets", "props", "tree", "menus", "operators", "templates", "panels")
