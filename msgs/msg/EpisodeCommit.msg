# The world's word that an episode is finished and held by every recorder that reports to it (or that the
# world stopped waiting for them), published before the world counts the episode as done in its metrics.
# A world killed before this leaves the episode to the world that resumes it, which flies it again as a new
# attempt. A bag's reader keeps, of every episode, exactly the attempt its last commit names.

std_msgs/Header header
uint32 episode
uint64 attempt                # WorldState.attempt of the attempt that flew it
uint32 slots
float64 episode_return        # J of that attempt, as the world's metrics have it
