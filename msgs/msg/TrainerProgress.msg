# Progress of an offline training run (`trainer train`), published on /trainer/progress.

std_msgs/Header header
string algorithm              # star_crdt, crdt, dt, bc, td3_bc, crr, omiga, omar
string run                    # the run folder
uint64 step                   # gradient steps done
uint64 total_steps            # gradient-step budget
float64 steps_per_second
string[] loss_names           # named losses of the last step, e.g. q_loss, actor_loss
float64[] loss_values
float64 validation_score      # log-only validation criterion of the last validation (NaN before the first)
float64 best_validation_score
bool done
