"""Config dataclasses. They are OmegaConf structured configs: printable, saved as YAML beside every
checkpoint, and overridable from the Hydra command line down to each term parameter."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from standup.managers.terms import CurriculumTermCfg, EventTermCfg, RewardTermCfg, TermCfg, TerminationTermCfg
from standup.sim.floor import FloorCfg
from standup.sim.robot import RobotCfg


@dataclass
class SimCfg:
    frame_skip: int = 8  # 8 x 2 ms physics steps per policy step (16 ms)
    # Contact/constraint buffers per world. Measured on this G1 (tools/scene_info.py, tests/test_sim.py):
    # lying poses make <= 20 contacts, standing 28; 64 contacts and 400 rows leave ample headroom.
    nconmax: int = 64
    njmax: int = 400
    overflow_check_interval: int = 24  # policy steps between (host-syncing) overflow checks
    # Threads that compile MuJoCo Warp's static step modules side by side before the first step (0: Warp compiles
    # each module when first launched, one after another). Pays only with an empty kernel cache
    # (standup/sim/warp_modules.py).
    preload_workers: int = 0


@dataclass
class ObservationGroupCfg:
    terms: dict[str, TermCfg] = field(default_factory=dict)  # concatenated in this order
    # Sensor noise: term name -> std of zero-mean Gaussian noise added to that term's every element each step
    # (a term left out, or std 0, is exact). Evaluation may clear it.
    noise: dict[str, float] = field(default_factory=dict)
    # Policy steps stacked, newest first: the group's output is [o_t, o_{t-1}, ..., o_{t-history+1}] (each o with
    # its own sensor noise); a world's first observation after a reset stands in for the steps before it.
    # 1: this step only (the paper). A history lets an actor without a velocity sensor infer one (a push).
    history: int = 1


@dataclass
class PhaseGateCfg:
    """w_t = clip((phi - start) / span, 0, 1); w_track = 1 - track_drop * w_t (paper, Sec. II-B)."""

    start: float = 0.65
    span: float = 0.35
    track_drop: float = 0.5


@dataclass
class ManagerBasedRLEnvCfg:
    """What the generic env (``standup.envs.manager_based_rl_env``) is built from: a robot on a floor, the
    simulation, and the term tables of its managers."""

    robot: RobotCfg = field(default_factory=RobotCfg)
    floor: FloorCfg = field(default_factory=FloorCfg)
    sim: SimCfg = field(default_factory=SimCfg)
    episode_length_s: float | None = None  # time limit [s]; None: the longest one a command term defines
    # PPO sees r_t * reward_scale (None: the policy step dt, as Isaac Lab and mjlab do). The paper's
    # per-step rewards (Table I) sum to ~4 a step, ~700 a discounted episode at gamma 0.995: a critic
    # that has to fit that with clipped gradients never catches up and the policy stays on the floor
    # (measured: 196 iterations at 8192 worlds, value loss 1488 -> 201, pelvis height unchanged).
    # The paper normalises rewards instead (SB3 VecNormalize); a constant scale keeps the optimum, needs
    # no state, and (rsl_rl normalises advantages) changes only what the critic has to fit. Logged
    # Episode_Reward/* are the unscaled per-step means, in Table I's units.
    reward_scale: float | None = None
    observations: dict[str, ObservationGroupCfg] = field(default_factory=dict)  # group -> ordered terms
    rewards: dict[str, RewardTermCfg] = field(default_factory=dict)
    terminations: dict[str, TerminationTermCfg] = field(default_factory=dict)
    events: dict[str, EventTermCfg] = field(default_factory=dict)
    curriculum: dict[str, CurriculumTermCfg] = field(default_factory=dict)


@dataclass
class EnvCfg(ManagerBasedRLEnvCfg):
    """The stand-up env: the generic env's tables plus the settings of its reference-motion command and
    residual-PD action terms (``standup.envs.standup_env.StandUpEnv`` builds those terms from them)."""

    motion: str = "default"  # "default", a shipped motion name, or a path to a BONES-SEED .csv / .npz
    motion_height: str = "ground"  # a .csv motion's height correction: ground|body|balanced|lift|constant|none
    motion_hand_carry: float = 0.0  # [s] with height body|balanced, the arm fix carried from frame to frame (0: each
    #                                 frame from the clip's angles, the shipped clip policies' reference)
    action_scale: float = 0.25  # q_cmd = q_ref + s_a a
    stand_time: float = 2.0  # standing interval after the reference ends [s]
    # Which reference frame r_t is scored against (decided against the authors' eval.py):
    #   "next":      the frame i_{t+1} of the state the step produced (the frame the next observation shows);
    #   "commanded": the frame i_t the action aimed at (q_cmd = q_ref(i_t) + 0.25 a), as the authors' code
    #                scores it (its reward is computed before its step counter advances).
    # Kept at "next": the state after the step is 16 ms (~2 frames at 120 fps) past the commanded frame,
    # so "next" compares like with like in time; the gap is one policy step either way.
    reward_frame: str = "next"
    # The root part (first 6) of the reference velocity q̇_ref: "finite_difference" (of the reference's
    # root trajectory, like the joints) or "zero" (the authors' code zeroes it and differences the joints
    # only). Kept at "finite_difference": the reset state then carries the reference's own root motion and
    # the observation's q̇_ref is a consistent velocity; while lying (the start frames) both are ~0.
    ref_root_velocity: str = "finite_difference"
    phase_gate: PhaseGateCfg = field(default_factory=PhaseGateCfg)


@dataclass
class AgentCfg:
    """rsl_rl OnPolicyRunner + PPO settings (paper, Sec. II-A, scaled to thousands of GPU worlds)."""

    # The shipped g1_hard_default policy: 4096 worlds x 24 steps x 720 iterations = 70.8 M samples
    # (the paper: ~70 M), 620 s on one H100 as two resumed commands (policies/README.md).
    num_envs: int = 4096
    num_steps_per_env: int = 24
    max_iterations: int = 720
    save_interval: int = 25
    hidden_dims: list[int] = field(default_factory=lambda: [512, 256, 128])
    activation: str = "elu"
    init_noise_std: float = 1.0
    obs_normalization: bool = True
    gamma: float = 0.995
    lam: float = 0.95
    clip_param: float = 0.2
    num_learning_epochs: int = 5
    num_mini_batches: int = 4
    learning_rate: float = 3.0e-4
    schedule: str = "adaptive"  # rsl_rl's KL-adaptive step size (desired_kl); "fixed" keeps learning_rate
    desired_kl: float = 0.01
    entropy_coef: float = 0.003
    value_loss_coef: float = 1.0
    max_grad_norm: float = 1.0
    # rsl_rl's PPO update waits for the GPU 4-6 times per minibatch (loss .item()s, KL comparisons);
    # true: standup.jobs.sync_free_ppo.SyncFreePPO, the same update with one host sync per update
    sync_free_update: bool = False
    # torch.compile of actor and critic (rsl_rl's torch_compile_mode): null (off), "default" or
    # "max-autotune-no-cudagraphs"; the CUDA-graph modes clash with rsl_rl's forward pattern and are refused
    torch_compile_mode: str | None = None
    # torch.set_float32_matmul_precision in the training process: "highest" (float32 matmuls), "high" (TF32 tensor
    # cores on Ampere and later GPUs: 10-bit mantissa products, float32 sums) or "medium" (bfloat16 products). Only
    # the actor's and critic's layers multiply matrices (the env's terms are elementwise); play.py stays "highest"
    matmul_precision: str = "highest"
    # A ceiling on the action std that falls with training progress: [[progress, std], ...], piecewise linear, held
    # before the first point and after the last (null: none). It brings the policy PPO optimises close to the mean
    # action that play.py, the export and the targets use (standup.jobs.std_schedule)
    std_max: list | None = None  # (a bare list: OmegaConf refuses ints in a List[List[float]]; validate checks it)


@dataclass
class TaskCfg:
    task_name: str = "???"
    env: EnvCfg = field(default_factory=EnvCfg)
    agent: AgentCfg = field(default_factory=AgentCfg)
    # Fine-tuning: weights + observation normaliser to start from ("auto": the shipped policy for
    # the default motion, see policies/README.md), or null to train from scratch.
    init_checkpoint: Any = None
