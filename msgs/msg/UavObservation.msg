# Local observation of one UAV at one control slot: everything its actor may see.
# `features` follows the layout named by `layout_version` (see msgs/README.md); its length does not
# depend on the fleet size, so an actor trained at one fleet size deploys unchanged at another.

uint32 LAYOUT_VERSION=1

std_msgs/Header header        # stamp = simulation time of the slot, frame_id = "world"
uint32 episode
uint32 slot
uint32 uav_id
geometry_msgs/Point position  # metres, world frame (x east, y north, z up)
uint32[] user_ids             # users served this slot, nearest first
uint32[] target_ids           # targets sensed this slot, nearest first
float32[] features
uint32 layout_version
