# The world model's constants (docs/world-model.md "World model"). Every key is optional: a missing one takes the
# default shown. Load with `--config launch_scripts/config/world.yaml`; unknown keys are an error that names the key.
area_x: 500.0                 # Lx, m
area_y: 500.0                 # Ly, m
horizon: 200                  # T, slots per episode
slot_seconds: 1.0             # sim seconds per slot
num_uavs: 3                   # M
num_users: null               # K (null: 2 per UAV; must be a multiple of M)
num_targets: null             # L (null: 1 per UAV; must be a multiple of M)
altitude_min: 100.0           # m
altitude_max: 150.0           # m
uav_max_displacement: 5.0     # V_max, m per slot (3-D)
ground_max_speed: 0.5         # v_max, m per slot
ground_speed_sigma: 0.2       # sigma_v, m per slot
safety_distance: 30.0         # d_min, m
antennas: 4                   # N_t
max_power: 0.1                # P_max (20 dBm)
noise_power: 1.0e-4           # sigma^2
bandwidth: 1.0                # B
sensing_threshold_coeff: 2.0e-6   # Gamma_0
reference_gain_db: 10.0       # beta_0
los_a: 9.61
los_b: 0.16
eta_los_db: 1.0
eta_nlos_db: 20.0
rician_k_db: null             # small-scale fading off
beam_residual_scale: 0.5
margin_epsilon: 1.0e-12
mobility: random              # random | road (walks road_scene's graph)
road_scene: null              # a scene file, e.g. launch_scripts/scenes/helsinki_grid.yaml
reward:
  rate: 1.0                   # lambda_r
  pass: 0.5                   # lambda_p
  margin: 0.5                 # lambda_m
  violation: 1.0              # zeta
  collision: 10.0             # c_col
memory_limit_mb: 4096.0         # one world (and a batch of worlds, a TD3 replay buffer) may need at most this; larger sizes are refused
