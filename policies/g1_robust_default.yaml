task_name: g1_robust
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
    name: soft
    solref:
    - 0.1
    - 1.0
    solimp:
    - 0.0
    - 0.95
    - 0.02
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
        gravity:
          func: projected_gravity
          params: {}
        ang_vel:
          func: base_ang_vel
          params: {}
        joint_pos:
          func: joint_pos
          params: {}
        joint_vel:
          func: joint_vel
          params: {}
        ref_joint_pos:
          func: ref_joint_pos
          params: {}
        ref_joint_vel:
          func: ref_joint_vel
          params: {}
        ref_gravity:
          func: ref_projected_gravity
          params: {}
        phase:
          func: phase
          params: {}
        last_action:
          func: last_action
          params: {}
      noise:
        gravity: 0.03
        ang_vel: 0.1
        joint_pos: 0.01
        joint_vel: 0.5
    critic:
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
        floor:
          func: floor_params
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
    floor_softness:
      func: floor_softness
      params:
        timeconst_range:
        - 0.02
        - 0.2
      mode: reset
      interval_range_s: null
    floor_friction:
      func: floor_friction
      params:
        friction_range:
        - 0.4
        - 1.2
      mode: reset
      interval_range_s: null
    link_mass:
      func: body_mass_scale
      params:
        scale_range:
        - 0.9
        - 1.1
      mode: reset
      interval_range_s: null
    com:
      func: body_com_offset
      params:
        offset_range:
        - -0.02
        - 0.02
        bodies:
        - pelvis
        - torso_link
      mode: reset
      interval_range_s: null
    pd_gains:
      func: pd_gain_scale
      params:
        kp_scale_range:
        - 0.85
        - 1.15
        kd_scale_range:
        - 0.8
        - 1.2
      mode: reset
      interval_range_s: null
    latency:
      func: action_latency
      params:
        delay_range:
        - 0
        - 2
        max_delay: 2
      mode: reset
      interval_range_s: null
    heading:
      func: random_root_yaw
      params:
        yaw_range:
        - -3.141592653589793
        - 3.141592653589793
        offset_range:
        - -0.5
        - 0.5
      mode: reset
      interval_range_s: null
    push:
      func: push_horizontal
      params:
        speed_range:
        - 0.0
        - 0.5
        phase_range:
        - 0.2
        - 0.8
      mode: interval
      interval_range_s:
      - 1.0
      - 3.0
  curriculum:
    joint_noise:
      func: linear_param
      params:
        term: joint_noise
        param: std
        start: 0.005
        end: 0.03
    velocity_noise:
      func: linear_param
      params:
        term: velocity_noise
        param: std
        start: 0.005
        end: 0.1
    floor_softness:
      func: widen_range
      params:
        term: floor_softness
        param: timeconst_range
        start:
        - 0.02
        - 0.1
        end:
        - 0.02
        - 0.2
    latency:
      func: widen_range
      params:
        term: latency
        param: delay_range
        start:
        - 0
        - 0
        end:
        - 0
        - 2
    push:
      func: widen_range
      params:
        term: push
        param: speed_range
        start:
        - 0.0
        - 0.1
        end:
        - 0.0
        - 0.5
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
  max_iterations: 800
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
init_checkpoint: logs/study/robust_staged_seed1/proprio_hard
motion: default
obs: null
start: null
device: auto
seed: 1
logger: jsonl
wandb_project: standup
resume: logs/study/robust_staged_seed1/robust
checkpoint_dir: logs/study/robust_staged_seed1/robust
