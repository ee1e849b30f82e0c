# Global outcome of one control slot, published by the world after it stepped.
# Only the centralized critics use `global_state`; actors never subscribe to it.

uint8 ACTION_ACCEPTED=0
uint8 FALLBACK_TIMEOUT=1
uint8 FALLBACK_MALFORMED=2
uint8 FALLBACK_NON_FINITE=3

std_msgs/Header header
uint32 episode
uint32 slot                   # the slot whose actions were applied
uint32 num_uavs
float32[] global_state        # the state the actions were taken in
uint32 observation_len        # its last num_uavs * observation_len values are the UAVs' local observations
float32[] joint_action        # num_uavs x 6, as applied (after clamping and fallback)
uint8[] action_status         # one per UAV: ACTION_ACCEPTED or a FALLBACK_* code

float64 reward                # team reward r_t
float64[] local_rewards       # per-UAV shares, summing to reward
float64 sum_rate              # U_comm
uint32 sensing_passes         # target links with beampattern gain >= threshold
float64 sensing_margin_sum    # sum of normalized margins
uint32 sensing_violations     # target links below threshold
uint32 collision_risk_pairs   # UAV pairs closer than d_min
bool done                     # last slot of the episode
uint64 attempt                # which start of the world flew this slot (its start time, ns since the epoch):
                              # a world resumed after a failure flies an unfinished episode again as a new attempt
float32[] next_global_state   # at the episode's last slot (done): the state the episode ends in, the true next
                              # state of that slot; empty before it (the next slot's global_state is the next state)
