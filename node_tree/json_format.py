"""The controller file format: a motion network (a `Graph`) as JSON, and its JSON Schema.

Controllers are exported and imported as JSON (thesis), so a file must survive diffs, hand edits
and new MotionNet versions. Hence: every field is written explicitly, nothing defaults silently;
reading is strict and names the JSON path of the first problem in a `FormatError`; and files
carry a `schema_version` with step-by-step migrations of older layouts (as Sverchok does).

Version 2 (current), described by `schema/controller.schema.json` (generated, see
`controller_schema`)::

    {"schema_version": 2, "name": str, "description": str,
     "nodes": [{"id": str, "kind": str, "label": str, "location": [x, y],
                "properties": {...}}],
     "links": [{"from": [node, socket], "to": [node, socket], "via": [reroute, ...]}],
     "frames": [{"id": str, "label": str, "location": [x, y], "size": [width, height],
                 "label_size": int, "shrink": bool, "parent": frame | null,
                 "nodes": [node, ...]}],
     "reroutes": [{"id": str, "location": [x, y], "parent": frame | null}],
     "groups": {name: {"description": str, "inputs": [[name, kind], ...], "outputs": [...],
                       "nodes": [...], "links": [...], "frames": [...], "reroutes": [...]}},
     "exposed": [{"node": str, "path": str, "low": number, "high": number}]}

Layout is optional and ignored by evaluation (and by Graph equality). A node's `location` is
where it sits in the node editor (Blender's absolute node location, in editor units). The
node editor's frames and reroutes are kept too, at the top level and in each group: a frame
lists the nodes directly inside it (`nodes`) and the frame it is inside (`parent`, so frames
nest); its `location` is absolute like a node's, `size` its stored width and height (Blender
refits a frame to its contents while `shrink` is on), `label_size` 8 to 64. A reroute has an
absolute `location` and a `parent` frame; a link drawn through reroutes lists them in `via`,
source first. A reroute fanning out to several inputs is in several links' `via`, always fed
from the same place (it has one input): readers build each reroute and each shared segment
once. Node, frame and reroute ids share one name space (Blender's node names). A reroute that
no real output feeds carries no link, so it comes back unconnected. These fields are written
only when present (`location` when the node has one, `via` when the link passes reroutes,
`frames`/`reroutes` when there are any), so graphs built in code (the shipped controllers)
write the same text as before and files without them read as before (Blender then lays the
nodes out by depth). Being additive and optional they need no new schema version. Reading is
strict (an unknown node, frame or reroute id, a cycle of frame parents, a node in two frames,
a reroute fed from two places are FormatErrors at their path); writing drops layout that no
longer fits the graph's nodes and links (`graph.pruned_layout`: e.g. a frame listing a node
that was removed), since layout must never stop a controller from being saved.

A node's `properties` hold exactly its kind's declared properties (`kinds.KINDS`; a
StepFunction also the optional `frame_rate` of its keys, below), each written by its
`PropertyDecl.type`: float, int, bool, string, enum; vector `[x, y, z]`; number (a float or a
vector); splines `[{keyframes: [{time, value, interpolation, handle_left: [t, v],
handle_right, handle_left_type, handle_right_type, easing}], extrapolation, cycles: null |
{mode_before, mode_after, cycles_before, cycles_after}, auto_smoothing, frame_rate?}]`; steps
`[[time, level], ...]`; samples `[number, ...]` or `[[x, y, z], ...]`; targets `[{channel,
target, component, scale}]` (target and component may be null); interface `[[name, kind],
...]`. Floats are written with `repr`, so reading gives the same bits and the same evaluation.

Times are seconds. Keys made in Blender also carry the scene's `frame_rate` (frames per
second), the unit Blender evaluates them in (`Spline.frame_rate`, `kinds.StepKeys`): a spline
has it as its optional `frame_rate` field, step keys (an array, with no room for it) as the
optional `frame_rate` property beside them in the StepFunction's properties. With it a headless
run (the command line, the search's workers) evaluates every tick exactly as the Graph Editor
shows the curve; without it keys are evaluated in seconds, which agrees to about 2e-5 relative
but may put a tick next to a key on the other side of it. It is written only when set, so
graphs built in code (the shipped controllers) write the same text as before and files without
it read as before; a rate that is not a positive finite number is a FormatError at its path.
Like the layout fields it is additive and optional, so it needs no new schema version: files
without it are unchanged, and a MotionNet older than it refuses a file with it as an unknown
field named by its path (reading is strict) rather than evaluating it in seconds unawares.

Reading gives the canonical in-memory form: every sequence is a tuple (as the declared
defaults are; a frame's location, size and nodes and a link's via too), every target a dict
with all four keys (absent target/component as None), groups keyed by name with their name in
`Group.name`. `normalised(graph)` converts any graph to
that form, so `loads(dumps(graph)) == normalised(graph)`.

Version 1 (read and migrated, never written) differed in two places: a link was a string
`"from_node.socket -> to_node.socket"` (the socket after the last dot), and a StepFunction's
keys were objects `{"t": time, "v": level}`. Node ids containing " -> " could not be linked.

The format's parts live in `node_tree.controller_json`, one concern a module (fields, values,
splines, properties, write, read, layout, error_paths, migration, schema); this module is their
public face and the schema's command line.
"""

from __future__ import annotations

import argparse
import sys

from .controller_json.fields import LABEL_SIZES
from .controller_json.migration import MIGRATIONS, SCHEMA_VERSION, migrate
from .controller_json.properties import PROPERTY_TYPES
from .controller_json.read import graph_from_dict, load, loads, normalised
from .controller_json.schema import (
    SCHEMA_DIALECT,
    SCHEMA_PATH,
    controller_schema,
    schema_text,
    write_schema,
)
from .controller_json.splines import (
    CYCLES_FIELDS,
    FRAME_RATE,
    KEYFRAME_FIELDS,
    SPLINE_FIELDS,
    SPLINE_OPTIONAL,
)
from .controller_json.write import dumps, graph_to_dict, save

__all__ = [
    "CYCLES_FIELDS",
    "FRAME_RATE",
    "KEYFRAME_FIELDS",
    "LABEL_SIZES",
    "MIGRATIONS",
    "PROPERTY_TYPES",
    "SCHEMA_DIALECT",
    "SCHEMA_PATH",
    "SCHEMA_VERSION",
    "SPLINE_FIELDS",
    "SPLINE_OPTIONAL",
    "controller_schema",
    "dumps",
    "graph_from_dict",
    "graph_to_dict",
    "load",
    "loads",
    "migrate",
    "normalised",
    "save",
    "schema_text",
    "write_schema",
]


def _main(argv: list[str] | None = None) -> int:
    """`--write-schema` or `--check-schema` (exit 1 when the shipped file is stale)."""
    parser = argparse.ArgumentParser(prog="python -m motionnet.node_tree.json_format",
                                     description="The controller JSON schema.")
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--write-schema", action="store_true",
                       help=f"write the generated schema to {SCHEMA_PATH.name}")
    group.add_argument("--check-schema", action="store_true",
                       help="exit 1 if the shipped schema differs from the generated one")
    args = parser.parse_args(argv)
    if args.write_schema:
        print(write_schema())
        return 0
    current = SCHEMA_PATH.read_text(encoding="utf-8") if SCHEMA_PATH.exists() else ""
    if current != schema_text():
        print(f"{SCHEMA_PATH} is stale: run "
              "python -m motionnet.node_tree.json_format --write-schema")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(_main())
