# UAV 2's own parameters, read after the shared fleet.yaml (fleet.sh --overlay-dir launch_scripts/config/overlay).
/uav2/actor:
  ros__parameters:
    uav_id: 2
