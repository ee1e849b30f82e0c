# Action of one UAV for the slot named by (episode, slot): [dx, dy, dz, delta_1, delta_2, rho] in [-1, 1].
# The world clamps values outside the box and replaces a non-finite or wrongly sized action by the fallback.

uint32 ACTION_SIZE=6

std_msgs/Header header
uint32 episode
uint32 slot
uint32 uav_id
float32[] action
