# ROS 2 parameters for a fleet, one file for every node (`--params-file launch_scripts/config/fleet.yaml`).
# `/**` is the shared base; a section per node overrides it for that node only. On real UAV computers keep
# this base on every machine and add the UAV's own section (or a small file of its own) next to it.
/**:
  ros__parameters:
    world:
      num_uavs: 3
      horizon: 200
/world:
  ros__parameters:
    episodes: 3
    seed: 1
    action_timeout_ms: 1000
/uav0/actor:
  ros__parameters:
    uav_id: 0
    policy: heuristic
/uav1/actor:
  ros__parameters:
    uav_id: 1
    policy: heuristic
/uav2/actor:
  ros__parameters:
    uav_id: 2
    policy: heuristic
