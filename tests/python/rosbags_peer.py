"""PyPI `rosbags` 0.11.9 as the independent reference for rosbag2 bags.

  read BAG     decode every message of BAG twice: with rosbags' Reader (types registered from the project's
               .msg files) and with AnyReader (types from the bag's own schemas); fail on any warning; print
               counts per topic, the first WorldState's reward and the RIHS01 hashes rosbags computes.
  time BAG     read and deserialize every message with rosbags' Reader (types registered from the .msg
               files); print the count and the seconds it took (for the reader benchmark).
  markers BAG  decode every /world/markers message with rosbags' own ROS2_JAZZY visualization_msgs types;
               print the markers per message, the count per namespace and marker type, and Jazzy's RIHS01.
  write OUT MODE [VERSION]   write a bag with rosbags' Writer (mcap, metadata VERSION 9 or 8) in
               compression MODE (none, file, message): 50 UavAction messages on /uav0/action with action [i, -i, 0.5, 0, 0, 0] / 100 and
               slot i; print what was written.
"""
import json
import pathlib
import sys
import time
import warnings

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

MSGS = pathlib.Path(__file__).resolve().parents[2] / "msgs"


def project_typestore():
    ts = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted((MSGS / "msg").glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"aeris_msgs/msg/{path.stem}"))
    ts.register(types)
    return ts


def read(bag):
    ts = project_typestore()
    counts, first_reward = {}, None
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with Reader(bag) as reader:
            hashes = {c.topic: c.digest if hasattr(c, "digest") else None for c in reader.connections}
            stored = {c.topic: getattr(c.ext, "type_description_hash", None) for c in reader.connections}
            for conn, _t, raw in reader.messages():
                msg = ts.deserialize_cdr(raw, conn.msgtype)
                counts[conn.topic] = counts.get(conn.topic, 0) + 1
                if conn.msgtype == "aeris_msgs/msg/WorldState" and first_reward is None:
                    first_reward = msg.reward
        any_counts = {}
        with AnyReader([pathlib.Path(bag)]) as reader:
            for conn, _t, raw in reader.messages():
                reader.deserialize(raw, conn.msgtype)
                any_counts[conn.topic] = any_counts.get(conn.topic, 0) + 1
    rihs = {t: ts.hash_rihs01(t) for t in sorted(ts.fielddefs) if t.startswith("aeris_msgs/")}
    print(json.dumps({"counts": counts, "anyreader_counts": any_counts, "first_reward": first_reward, "rihs01": rihs}))


def markers(bag):
    ts = get_typestore(Stores.ROS2_JAZZY)
    per_message, per_ns = [], {}
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with Reader(bag) as reader:
            conns = [c for c in reader.connections if c.topic == "/world/markers"]
            for conn, _t, raw in reader.messages(connections=conns):
                msg = ts.deserialize_cdr(raw, "visualization_msgs/msg/MarkerArray")
                per_message.append(len(msg.markers))
                for m in msg.markers:
                    key = f"{m.ns}:{m.type}"
                    per_ns[key] = per_ns.get(key, 0) + 1
    print(json.dumps({"per_message": per_message, "per_namespace_type": per_ns,
                      "jazzy_hash": ts.hash_rihs01("visualization_msgs/msg/MarkerArray")}))


def write(out, mode, version=9):
    ts = project_typestore()
    UavAction = ts.types["aeris_msgs/msg/UavAction"]
    Header = ts.types["std_msgs/msg/Header"]
    Time = ts.types["builtin_interfaces/msg/Time"]
    import numpy as np
    writer = Writer(out, version=version, storage_plugin=StoragePlugin.MCAP)
    if mode != "none":
        writer.set_compression(CompressionMode[mode.upper()], CompressionFormat.ZSTD)
    written = []
    with writer:
        conn = writer.add_connection("/uav0/action", "aeris_msgs/msg/UavAction", typestore=ts)
        for i in range(50):
            action = np.array([i, -i, 50, 0, 0, 0], dtype=np.float32) / 100
            msg = UavAction(header=Header(stamp=Time(sec=i, nanosec=0), frame_id="world"), episode=0, slot=i, uav_id=0, action=action)
            writer.write(conn, 1_000_000_000 * (i + 1), ts.serialize_cdr(msg, "aeris_msgs/msg/UavAction"))
            written.append([float(x) for x in action])
    print(json.dumps({"written": written}))


def time_read(bag):
    ts = project_typestore()
    start = time.perf_counter()
    n = 0
    with Reader(bag) as reader:
        for conn, _t, raw in reader.messages():
            ts.deserialize_cdr(raw, conn.msgtype)
            n += 1
    print(json.dumps({"messages": n, "seconds": time.perf_counter() - start}))


if __name__ == "__main__":
    if sys.argv[1] == "read":
        read(sys.argv[2])
    elif sys.argv[1] == "markers":
        markers(sys.argv[2])
    elif sys.argv[1] == "time":
        time_read(sys.argv[2])
    else:
        write(sys.argv[2], sys.argv[3], int(sys.argv[4]) if len(sys.argv) > 4 else 9)
