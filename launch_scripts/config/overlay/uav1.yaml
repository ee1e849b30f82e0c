# UAV 1's own parameters, read after the shared fleet.yaml (fleet.sh --overlay-dir launch_scripts/config/overlay).
/uav1/actor:
  ros__parameters:
    uav_id: 1
