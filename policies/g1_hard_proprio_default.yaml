task_name: g1_hard
env:
  robot:
    xml: null
    pelvis_body: pelvis
    foot_bodies:
    - left_ankle_roll_link
    - right_ankle_roll_link
    floor_geom: floor
    stand_key: stand
    fallen_key: fallen
    visual_only: []
  floor:
    name: hard
    solref:
    - 0.02
    - 1.0
    solimp:
    - 0.9
    - 0.95
    - 0.001
    - 0.5
    - 2.0
    friction:
    - 1.0
    - 0.005
    - 0.0001
    priority: 10
  sim:
    frame_skip: 8
    nconmax: 64
    njmax: 400
    overflow_check_interval: 24
  episode_length_s: null
  reward_scale: null
  observations:
    policy:
      terms:
        qpos:
          func: base_qpos
          params: {}
        qvel:
          func: base_qvel
          params: {}
        ref_qpos:
          func: ref_qpos
          params: {}
        ref_qvel:
          func: ref_qvel
          params: {}
        joint_pos_error:
          func: joint_pos_error
          params: {}
        joint_vel_error:
          func: joint_vel_error
          params: {}
        stand_pose_error:
          func: stand_pose_error
          params: {}
        phase:
          func: phase
          params: {}
        last_action:
          func: last_action
          params: {}
      noise: {}
  rewards:
    pose:
      func: joint_pos_tracking
      params:
        scale: 4.0
      weight: 2.0
      gate: track
    vel:
      func: joint_vel_tracking
      params:
        scale: 0.03
      weight: 0.7
      gate: track
    root_xy:
      func: root_xy_tracking
      params:
        scale: 2.0
      weight: 0.2
      gate: track
    height:
      func: pelvis_height_tracking
      params:
        scale: 10.0
      weight: 1.0
      gate: track
    orientation:
      func: root_orientation_tracking
      params:
        scale: 1.0
      weight: 0.5
      gate: track
    stand_pose:
      func: stand_pose
      params:
        scale: 5.0
      weight: 2.0
      gate: stand
    upright:
      func: uprightness
      params: {}
      weight: 2.0
      gate: stand
    stand_height:
      func: stand_height
      params:
        scale: 20.0
      weight: 1.5
      gate: stand
    alive:
      func: constant
      params: {}
      weight: 0.2
      gate: null
    foot_slip:
      func: foot_slip
      params: {}
      weight: -0.15
      gate: null
    action:
      func: action_l2
      params: {}
      weight: -0.002
      gate: null
    action_smoothness:
      func: action_rate_l2
      params: {}
      weight: -0.005
      gate: null
  terminations:
    nonfinite:
      func: nonfinite_state
      params: {}
      time_out: false
    pelvis_height:
      func: pelvis_height_out_of_range
      params:
        min_height: -0.1
        max_height: 1.8
      time_out: false
    time_out:
      func: time_out
      params: {}
      time_out: true
  events:
    start_frame:
      func: reset_to_reference
      params:
        start_frames: 6
      mode: reset
      interval_range_s: null
    joint_noise:
      func: joint_position_noise
      params:
        std: 0.005
      mode: reset
      interval_range_s: null
    velocity_noise:
      func: velocity_noise
      params:
        std: 0.005
      mode: reset
      interval_range_s: null
  curriculum: {}
  motion: default
  motion_height: ground
  motion_hand_carry: 0.0
  action_scale: 0.25
  stand_time: 2.0
  reward_frame: next
  ref_root_velocity: finite_difference
  phase_gate:
    start: 0.65
    span: 0.35
    track_drop: 0.5
agent:
  num_envs: 4096
  num_steps_per_env: 24
  max_iterations: 720
  save_interval: 25
  hidden_dims:
  - 512
  - 256
  - 128
  activation: elu
  init_noise_std: 1.0
  obs_normalization: true
  gamma: 0.995
  lam: 0.95
  clip_param: 0.2
  num_learning_epochs: 5
  num_mini_batches: 4
  learning_rate: 0.0003
  schedule: adaptive
  desired_kl: 0.01
  entropy_coef: 0.003
  value_loss_coef: 1.0
  max_grad_norm: 1.0
  sync_free_update: false
  torch_compile_mode: null
init_checkpoint: null
motion: default
obs: proprio
start: null
device: auto
seed: 1
logger: jsonl
wandb_project: standup
resume: logs/study/robust_staged_seed1/proprio_hard
checkpoint_dir: logs/study/robust_staged_seed1/proprio_hard
