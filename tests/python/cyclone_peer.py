"""Takes UAV N's place in a running fleet with Cyclone DDS: reads /uavN/observation, answers every slot with
the hover action (all zeros) on /uavN/action, and lists the ROS nodes seen on ros_discovery_info.

Prints one JSON line: {"answered": slots, "features": length of the first feature vector,
"nodes": [fully qualified node names], "first": {episode, slot, uav_id}}.
"""
import argparse
import json
import sys
import time

from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

import ros_types


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--domain", type=int, required=True)
    ap.add_argument("--uav", type=int, default=0)
    ap.add_argument("--slots", type=int, required=True, help="stop after answering this many distinct slots")
    ap.add_argument("--timeout", type=float, default=60.0)
    args = ap.parse_args()

    Observation = ros_types.message_type("aeris_msgs", "UavObservation")
    Action = ros_types.message_type("aeris_msgs", "UavAction")

    dp = DomainParticipant(args.domain)
    reliable = Policy.Reliability.Reliable(duration(seconds=1))
    obs_qos = Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(10))
    act_qos = Qos(reliable, Policy.Durability.Volatile, Policy.History.KeepLast(10))
    # ros_discovery_info has no key: every participant's sample is the same instance, so keep many.
    info_qos = Qos(reliable, Policy.Durability.TransientLocal, Policy.History.KeepLast(256))
    obs_reader = DataReader(dp, Topic(dp, f"rt/uav{args.uav}/observation", Observation), qos=obs_qos)
    act_writer = DataWriter(dp, Topic(dp, f"rt/uav{args.uav}/action", Action), qos=act_qos)
    info_reader = DataReader(dp, Topic(dp, "ros_discovery_info", ros_types.ParticipantEntitiesInfo), qos=info_qos)

    answered = set()
    nodes = set()
    first = None
    features = None
    deadline = time.monotonic() + args.timeout
    while len(answered) < args.slots and time.monotonic() < deadline:
        for info in info_reader.take(N=32):
            for n in info.node_entities_info_seq:
                ns = n.node_namespace.rstrip("/")
                nodes.add(f"{ns}/{n.node_name}")
        for obs in obs_reader.take(N=32):
            if first is None:
                first = {"episode": obs.episode, "slot": obs.slot, "uav_id": obs.uav_id}
                features = len(obs.features)
            answered.add((obs.episode, obs.slot))
            act_writer.write(Action(header=obs.header, episode=obs.episode, slot=obs.slot,
                                    uav_id=obs.uav_id, action=[0.0] * 6))
        time.sleep(0.001)
    # Stay a moment so the last actions are acknowledged before the participant leaves.
    time.sleep(0.5)
    for info in info_reader.take(N=32):
        for n in info.node_entities_info_seq:
            nodes.add(f"{n.node_namespace.rstrip('/')}/{n.node_name}")
    print(json.dumps({"answered": len(answered), "features": features, "nodes": sorted(nodes), "first": first}))
    sys.stdout.flush()
    return 0 if len(answered) >= args.slots else 1


if __name__ == "__main__":
    sys.exit(main())
