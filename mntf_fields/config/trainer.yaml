/**/trainer:
  ros__parameters:
    robot_radius: 0.30      # [m]
    iterations: 1500
    time_budget: 20.0       # [s] per network after its last change (training thread's CPU time on cpu), times its area scale
    area_reference: 50.0    # [m^2] budget scale = clip(area / area_reference, 1, max_scale)
    max_scale: 6.0
    retrain_fraction: 0.02  # [1] map changes up to this share of a domain's free cells keep its training
    converge_validations: 2 # [1] stop after this many validations in a row without a failed rollout (0: whole budget)
    slice_seconds: 1.0      # [s]
    batch_pairs: 256
    width: 64
    fourier_features: 64
    device: cpu
    model_dir: ""
    checkpoint_period: 10.0 # [s] a learning network's best weights so far, for the planner (0: finished only)
    max_busy: 0.3           # [1] share of the training thread taking in maps
    nominal_speed: 1.0      # [m/s]
    seed: 0
    map_frame: map
