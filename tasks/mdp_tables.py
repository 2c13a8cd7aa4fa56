"""The paper's tables as term configs, shared by the tasks (paper, Sec. II and Table I)."""

from __future__ import annotations

from standup.config import ObservationGroupCfg
from standup.managers.terms import CurriculumTermCfg, EventTermCfg, RewardTermCfg, TermCfg, TerminationTermCfg

T = TermCfg
R = RewardTermCfg

# Reset-noise std: joint positions [rad] and generalised velocities. The paper's (g1_hard, and the start of
# g1_soft's curriculum), and the end of g1_soft's curriculum (the strongest noise a policy trains with).
RESET_NOISE_STD = {"joint": 0.005, "velocity": 0.005}
RESET_NOISE_STD_END = {"joint": 0.030, "velocity": 0.100}


def observations() -> dict:
    """o_t = [q_{2:}, qdot, q_ref_{2:}, qdot_ref, e_q, e_qdot, e_stand, phi, a_{t-1}] for actor and critic."""
    terms = {
        "qpos": T("base_qpos"),
        "qvel": T("base_qvel"),
        "ref_qpos": T("ref_qpos"),
        "ref_qvel": T("ref_qvel"),
        "joint_pos_error": T("joint_pos_error"),
        "joint_vel_error": T("joint_vel_error"),
        "stand_pose_error": T("stand_pose_error"),
        "phase": T("phase"),
        "last_action": T("last_action"),
    }
    return {"policy": ObservationGroupCfg(terms=terms)}


def tracking_rewards(gate: str | None = "track") -> dict:
    """Reference-tracking rewards (Table I, top), weight, kernel scale."""
    return {
        "pose": R("joint_pos_tracking", {"scale": 4.0}, weight=2.0, gate=gate),
        "vel": R("joint_vel_tracking", {"scale": 0.03}, weight=0.7, gate=gate),
        "root_xy": R("root_xy_tracking", {"scale": 2.0}, weight=0.2, gate=gate),
        "height": R("pelvis_height_tracking", {"scale": 10.0}, weight=1.0, gate=gate),
        "orientation": R("root_orientation_tracking", {"scale": 1.0}, weight=0.5, gate=gate),
    }


def standing_rewards() -> dict:
    """Standing rewards, phase > 0.65, gated by w_t (Table I, middle)."""
    return {
        "stand_pose": R("stand_pose", {"scale": 5.0}, weight=2.0, gate="stand"),
        "upright": R("uprightness", weight=2.0, gate="stand"),
        "stand_height": R("stand_height", {"scale": 20.0}, weight=1.5, gate="stand"),
    }


def regularisation() -> dict:
    """Constant 0.2 and the regularisation penalties (Table I, bottom)."""
    return {
        "alive": R("constant", weight=0.2),
        "foot_slip": R("foot_slip", weight=-0.15),
        "action": R("action_l2", weight=-0.002),
        "action_smoothness": R("action_rate_l2", weight=-0.005),
    }


def full_reward() -> dict:
    """r_t = w_track r_track + w_t r_final + 0.2 - 0.15 p_slip - 0.002 p_ctrl - 0.005 p_smooth."""
    return {**tracking_rewards("track"), **standing_rewards(), **regularisation()}


def terminations() -> dict:
    return {
        "nonfinite": TerminationTermCfg("nonfinite_state"),
        "pelvis_height": TerminationTermCfg("pelvis_height_out_of_range", {"min_height": -0.1, "max_height": 1.8}),
        "time_out": TerminationTermCfg("time_out", time_out=True),
    }


def reset_events(std_q: float = RESET_NOISE_STD["joint"], std_qd: float = RESET_NOISE_STD["velocity"]) -> dict:
    """Start frame from the first 6 reference frames; Gaussian noise on joint positions and all velocities."""
    return {
        "start_frame": EventTermCfg("reset_to_reference", {"start_frames": START_FRAMES_PAPER}),
        "joint_noise": EventTermCfg("joint_position_noise", {"std": std_q}),
        "velocity_noise": EventTermCfg("velocity_noise", {"std": std_qd}),
    }


# Start states (top-level `start=`, standup/jobs/train.py): where along the reference an episode begins.
# Each edits a task's env config in place: the start_frame event's frames and the start-state curriculum.
START_FRAMES_PAPER = 6  # the paper: a frame drawn from the first 6 reference frames
START_CURRICULUM_UNTIL = 0.7  # start=curriculum: training progress by which the start frames reach the paper's 6
START_CURRICULUM_HOLD = 0.0  # start=curriculum|reverse: training progress up to which the schedule holds its first value
START_REVERSE_BEGIN = 0.75  # start=reverse: the starts first span the last 25 % of the reference (the authors' clip: standing)
START_REVERSE_UNTIL = 0.7  # start=reverse: training progress by which the starts span the whole reference


def start_paper(env) -> None:
    """The paper's protocol: the first 6 frames throughout training."""
    env.events["start_frame"].params["start_frames"] = START_FRAMES_PAPER
    env.curriculum.pop("start_state", None)


def start_whole(env) -> None:
    """Reference-state initialisation: a frame drawn over the whole reference (start_frames=-1)."""
    env.events["start_frame"].params["start_frames"] = -1
    env.curriculum.pop("start_state", None)


def start_curriculum(env, until: float = START_CURRICULUM_UNTIL, hold: float = START_CURRICULUM_HOLD) -> None:
    """The whole reference up to progress ``hold``, then annealed linearly to the paper's first 6 frames by
    progress ``until``."""
    env.events["start_frame"].params["start_frames"] = -1
    env.curriculum["start_state"] = CurriculumTermCfg(
        "anneal_start_frames", {"end": START_FRAMES_PAPER, "until": until, "hold": hold})


def start_reverse(env, begin: float = START_REVERSE_BEGIN, until: float = START_REVERSE_UNTIL,
                  hold: float = START_CURRICULUM_HOLD) -> None:
    """Reverse curriculum: start frames from fraction ``begin`` of the reference to its end, the first of them
    moved linearly to frame 0 by progress ``until`` (then the whole reference; the soft stage starts from
    the paper's first 6 frames)."""
    env.events["start_frame"].params["start_frames"] = -1
    env.events["start_frame"].params["first_frame"] = 0  # the curriculum sets it before the first reset
    env.curriculum["start_state"] = CurriculumTermCfg(
        "anneal_first_frame", {"begin": begin, "until": until, "hold": hold})


START_STATES = {"paper": start_paper, "whole": start_whole, "curriculum": start_curriculum, "reverse": start_reverse}


def reset_noise_curriculum() -> dict:
    """sigma_q(p) = 0.005 + p (0.030 - 0.005), sigma_qdot(p) = 0.005 + p (0.100 - 0.005) (RESET_NOISE_STD -> _END)."""
    a, b = RESET_NOISE_STD, RESET_NOISE_STD_END
    return {
        "joint_noise": CurriculumTermCfg("linear_param", {"term": "joint_noise", "param": "std", "start": a["joint"],
                                                          "end": b["joint"]}),
        "velocity_noise": CurriculumTermCfg("linear_param", {"term": "velocity_noise", "param": "std",
                                                             "start": a["velocity"], "end": b["velocity"]}),
    }


# -- issue #24: what a real G1 measures, and the world it has to cope with ------------------------------
# Sensor noise (std of Gaussian noise on every element, each policy step), the actor's observation only.
PROPRIO_NOISE = {"gravity": 0.03, "ang_vel": 0.1, "joint_pos": 0.01, "joint_vel": 0.5}


def proprio_observations(noise: dict | None = None) -> dict:
    """Actor ("policy"): what the robot measures (IMU in the pelvis: gravity direction and angular velocity in
    the pelvis frame; joint encoders) and what its controller knows (reference joints and their velocities,
    the reference's tilt, phase, its last action); no root height, world position, linear velocity or yaw.
    Critic ("critic"): the privileged state, the paper's observation plus the floor's contact parameters."""
    policy = {
        "gravity": T("projected_gravity"),
        "ang_vel": T("base_ang_vel"),
        "joint_pos": T("joint_pos"),
        "joint_vel": T("joint_vel"),
        "ref_joint_pos": T("ref_joint_pos"),
        "ref_joint_vel": T("ref_joint_vel"),
        "ref_gravity": T("ref_projected_gravity"),
        "phase": T("phase"),
        "last_action": T("last_action"),
    }
    critic = dict(observations()["policy"].terms, floor=T("floor_params"))
    return {"policy": ObservationGroupCfg(terms=policy, noise=dict(noise or {})),
            "critic": ObservationGroupCfg(terms=critic)}


OBSERVATION_SETS = {"default": observations, "proprio": proprio_observations}  # top-level `obs=` (train/play)

E = EventTermCfg


def robust_randomisation() -> dict:
    """Every randomisation of g1_robust, drawn per world at each reset (mode "reset"; "interval" for the push).
    Ranges are the full ones; ``robust_curriculum`` starts some of them narrower."""
    return {
        #          term                      range(s)                                                         mode
        "floor_softness": E("floor_softness", {"timeconst_range": [0.02, 0.2]}),  # solimp tied to it (hard..soft..beyond)
        "floor_friction": E("floor_friction", {"friction_range": [0.4, 1.2]}),
        "link_mass": E("body_mass_scale", {"scale_range": [0.9, 1.1]}),  # every body, inertia with it
        "com": E("body_com_offset", {"offset_range": [-0.02, 0.02], "bodies": ["pelvis", "torso_link"]}),
        "pd_gains": E("pd_gain_scale", {"kp_scale_range": [0.85, 1.15], "kd_scale_range": [0.8, 1.2]}),
        "latency": E("action_latency", {"delay_range": [0, 2], "max_delay": 2}),  # policy steps of 16 ms
        "heading": E("random_root_yaw", {"yaw_range": [-3.141592653589793, 3.141592653589793],
                                         "offset_range": [-0.5, 0.5]}),  # after start_frame and the noise
        "push": E("push_horizontal", {"speed_range": [0.0, 0.5], "phase_range": [0.2, 0.8]},
                  mode="interval", interval_range_s=[1.0, 3.0]),
    }


def robust_curriculum() -> dict:
    """Ranges widening linearly with training progress (narrow -> full), and the g1_soft reset-noise schedule."""
    def widen(term, param, start, end):
        return CurriculumTermCfg("widen_range", {"term": term, "param": param, "start": start, "end": end})

    return {
        **reset_noise_curriculum(),
        "floor_softness": widen("floor_softness", "timeconst_range", [0.02, 0.1], [0.02, 0.2]),
        "latency": widen("latency", "delay_range", [0, 0], [0, 2]),
        "push": widen("push", "speed_range", [0.0, 0.1], [0.0, 0.5]),
    }
