"""cyclonedds IdlStruct types generated from the .msg files in msg/ (never written by hand), with
the DDS names ROS 2 uses, so that a Cyclone DDS peer can speak dac_msgs on the wire.

`types()` returns {"Observation": class, ...}: each class has the .msg fields in order, typed
for CDR, and typename "dac_msgs::msg::dds_::<Name>_"; std_msgs/Header, builtin_interfaces/Time
and rosgraph_msgs/Clock (what /clock carries) are included with their standard definitions, as
"Header", "Time" and "Clock".
"""

import pathlib
import types as pytypes
from dataclasses import dataclass, field

import cyclonedds.idl.types as t
from cyclonedds.idl import IdlStruct

ROOT = pathlib.Path(__file__).resolve().parents[2]
MSG_DIR = ROOT / "msg" / "msg"
PRIMITIVES = {"bool": bool, "int32": t.int32, "uint32": t.uint32, "uint64": t.uint64, "float32": t.float32, "float64": t.float64, "string": str}
STANDARD = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec\n",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "rosgraph_msgs/Clock": "builtin_interfaces/Time clock\n",
}


def fields_of(text):
    """(type, name) per field of a .msg text, comments and blank lines skipped."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            ty, name = line.split()[:2]
            out.append((ty, name))
    return out


def build(full_name, text, known):
    package, name = full_name.split("/")
    annotations, defaults = {}, {}
    for ty, fname in fields_of(text):
        base, is_array = (ty[:-2], True) if ty.endswith("[]") else (ty, False)
        if base in PRIMITIVES:
            py = PRIMITIVES[base]
        else:
            py = known[base]
        annotations[fname] = t.sequence[py] if is_array else py
        # Every field defaults as in ROS (zero, empty, a default sub-message).
        if is_array:
            defaults[fname] = field(default_factory=list)
        elif base in PRIMITIVES:
            defaults[fname] = {bool: False, str: ""}.get(py, 0)
        else:
            defaults[fname] = field(default_factory=py)
    body = {"__annotations__": annotations, **defaults}
    cls = pytypes.new_class(f"{name}_", (IdlStruct,), {"typename": f"{package}::msg::dds_::{name}_"}, lambda ns: ns.update(body))
    return dataclass(cls)


def types():
    known = {}
    for full_name, text in STANDARD.items():
        known[full_name] = build(full_name, text, known)
    out = {}
    for path in sorted(MSG_DIR.glob("*.msg")):
        out[path.stem] = build(f"dac_msgs/{path.stem}", path.read_text(), known)
    out["Header"], out["Time"], out["Clock"] = known["std_msgs/Header"], known["builtin_interfaces/Time"], known["rosgraph_msgs/Clock"]
    return out
