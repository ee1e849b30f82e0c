"""Cyclone DDS (PyPI `cyclonedds`) types for the AERIS messages, declared from the project's .msg files.

An independent stand-in for `ros2 topic echo`: the types are built here from the .msg text, not from the
Rust code, and named as ROS 2 names them on the wire (`pkg::msg::dds_::Type_`).
"""
import dataclasses
import pathlib
import types as pytypes

from cyclonedds.idl import IdlStruct
from cyclonedds.idl import types as t

ROOT = pathlib.Path(__file__).resolve().parents[2] / "msgs"
PRIMITIVES = {
    "bool": bool, "byte": t.uint8, "char": t.uint8, "int8": t.int8, "uint8": t.uint8, "int16": t.int16,
    "uint16": t.uint16, "int32": t.int32, "uint32": t.uint32, "int64": t.int64, "uint64": t.uint64,
    "float32": t.float32, "float64": t.float64, "string": str,
}
_cache = {}


def msg_path(package, name):
    if package == "aeris_msgs":
        return ROOT / "msg" / f"{name}.msg"
    return ROOT / "ros_std" / package / "msg" / f"{name}.msg"


def message_type(package, name):
    """The IdlStruct class of package/msg/name, built from its .msg file (and its dependencies)."""
    key = (package, name)
    if key in _cache:
        return _cache[key]
    annotations = {}
    for raw in msg_path(package, name).read_text().splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        type_token, rest = line.split(None, 1)
        if "=" in rest:
            continue  # a constant
        field = rest.split()[0]
        base, _, array = type_token.partition("[")
        if base in PRIMITIVES:
            elem = PRIMITIVES[base]
        else:
            pkg, _, ty = base.rpartition("/")
            elem = message_type(pkg or package, ty)
        if array == "":
            annotations[field] = elem
        elif array == "]":
            annotations[field] = t.sequence[elem]
        else:
            annotations[field] = t.array[elem, int(array.rstrip("]"))]
    cls = pytypes.new_class(
        name, (IdlStruct,), {"typename": f"{package}::msg::dds_::{name}_"},
        lambda ns: ns.update({"__annotations__": annotations}),
    )
    cls = dataclasses.dataclass(cls)
    _cache[key] = cls
    return cls


# ros_discovery_info (rmw_dds_common, Jazzy: 16-byte gids), written out: it is not one of our .msg files.
@dataclasses.dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: t.array[t.uint8, 16]


@dataclasses.dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str
    node_name: str
    reader_gid_seq: t.sequence[Gid]
    writer_gid_seq: t.sequence[Gid]


@dataclasses.dataclass
class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    gid: Gid
    node_entities_info_seq: t.sequence[NodeEntitiesInfo]
