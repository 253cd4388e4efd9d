sumo:
  physics:
    density: 13.0
    gear: 150.0
    joint_damping: 1.0
    joint_armature: 1.0
    friction: 1.0
    timestep: 0.005
    frame_skip: 5
    integrator: implicitfast
    mirror: subtree
  arena:
    half_size: 2.3
    height: 0.5
    out_margin: 0.2
    start_distance: 2.0
    start_position_noise: 0.05
    start_yaw_noise: 0.1
    start_joint_noise: 0.02
  rewards:
    win: 100.0
    approach: 20.0
    velocity_toward: 400.0
    push_out: 200.0
    reach: 0.9
    draw: 100.0
    schedules:
      approach:
        kind: linear
        end: 0.25
        end_frames: 62500
      velocity_toward:
        kind: linear
        end: 0.25
        end_frames: 62500
      push_out:
        kind: linear
        end: 0.25
        end_frames: 62500
  max_steps: 500
  tip_cos: 0.0
  velocity_limit: 200.0
  body: ant
learner:
  obs_dim: 152
  act_dim: 8
  actor_hidden: [128, 128]
  critic_hidden: [128, 128]
  num_critics: 2
  min_scale: 0.05
  max_scale: 1.0
  squash: tanh
  target_entropy: -8.0
  actor_delay: 0
  anchor_weight: 0.0
  anchor_decay_updates: 0
  behaviour_weight: 0.0
  batch_size: 8
  sequence_length: 10
  num_value_samples: 2
  replay_capacity: 10000
  min_replay_size: 100
  samples_per_insert: 32.0
  reward_scale: 0.01
  agents_per_chunk: 2
hparams:
  actor_lr: 0.0003
  critic_lr: 0.0003
  entropy_cost: 0.001
  discount: 0.995
  retrace_lambda: 0.95
  target_update_period: 100.0
league:
  n_body_fixed: 8
  n_body_improving: 8
  n_matches: 16
  total_frames: 2000000
  elo_k: 16.0
  evolution_interval_frames: 16000
  evolution:
    warmup_frames: 100000
    eligibility_frames: 6250
    recipient_cooldown_frames: 250
    threshold: 0.45
    body_mutation: 0.01
    default_hparam_perturb: 0.2
    hparam_mutation: log
    coin_bias: 0.5
  warmup:
    probability: 0.5
    kinds: [standing, random, charger]
  past:
    probability: 0.0
    every_frames: 100000
    size: 16
  curriculum:
    mode: frames
    start_distance: [1.0, 2.0]
    platform_half_size: [1.2, 2.3]
    frames_to_final: 62500
  warm_start:
    teacher: 'off'
    steps: 32000
    matches: 16
    noise: 0.3
    updates: 2000
    batch_size: 256
  inherit_replay: copy
run:
  seed: 0
  physics_threads: 0
  checkpoint_every_frames: 500000
  keep_checkpoints: 3
  save_replay: false
  log_every_frames: 20000
  progress_seconds: 10.0
  scripted_eval_every_frames: 400000
  scripted_eval_matches: 8
  ray_workers: 0
  ray_steps_per_call: 1
  backend: serial
  ray_ready_timeout_s: 300.0
  tensorboard: false
