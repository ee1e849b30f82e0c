# The paper's five metrics for one finished episode, plus how often the world had to fall back.

std_msgs/Header header
uint32 episode
uint64 seed
uint32 num_uavs
uint32 slots

float64 episode_return        # J = sum of team rewards
float64 comm_sum_rate         # mean over slots of U_comm
float64 sensing_pass_rate     # passing / all target links
float64 sensing_margin        # mean normalized margin
float64 collision_risk        # mean over slots of N_col (lower is better)
float64 isac_violation_cost   # mean over slots of zeta*N_vio + c_col*N_col

uint32 fallback_timeout       # actions missing or late at the slot deadline
uint32 fallback_malformed     # wrong length or wrong uav_id
uint32 fallback_non_finite    # NaN or infinite values
uint32 stale_actions          # actions for an earlier (episode, slot), dropped
uint32 rejected_malformed     # action messages rejected: wrong length, wrong uav_id, undecodable
uint32 rejected_non_finite    # action messages rejected for NaN or infinite values
