"""Domain-randomisation event terms ``f(env, mask, **params)`` (issue #24: one policy for any floor).

Each term draws one value per world in ``mask`` from the ranges its config gives (the task config reads
like a table, ``standup.tasks.mdp_tables.robust_randomisation``). They work in mode ``startup`` (once)
or ``reset`` (a fresh draw at every reset of a world, so that a curriculum that widens the ranges reaches
every world), with masked tensor ops only: no index lists, no host syncs.

Model fields (``@writes_model_fields``) are per-world copies in MuJoCo Warp's batched model: every field
written here has a leading ``*`` (batch) dimension in ``mujoco_warp``'s ``types.Model`` and every kernel
reads it as ``field[worldid % field.shape[0], ...]``; the env expands them before the first step and any
CUDA-graph capture, and the terms write them in place. Values are set from the compiled model (nominal),
never from the current per-world value, so repeated draws do not compound. Derived constants that
``mujoco_warp.set_const`` would recompute after a mass change (``body_subtreemass``, ``body_invweight0``,
``dof_invweight0``: only the constraint solver's regularisation scale) keep the nominal model's values.

Two terms change what the env does with its state, through its hooks (``env.ctrl_transforms``: f(env, ctrl) -> ctrl
on the PD targets, run by the action term; ``env.reference_transforms``: f(env, qpos, qvel) -> (qpos, qvel), run by the reference
command term; a term registers its hook on its first call):

* ``action_latency``: the PD targets reaching the motors are the ones computed ``k`` policy steps before (reference
  and residual alike: a robot's command arrives late as a whole).
* ``random_root_yaw``: the start state is turned about the vertical and shifted, and so is the reference
  motion of that world (every reference frame, with the same transform), so ``root_xy_tracking`` and
  ``root_orientation_tracking`` score the robot against a reference in its own frame.
"""

from __future__ import annotations

import math

import torch

from standup.managers.terms import register, writes_model_fields
from standup.mdp.events import _set_floor_field, _uniform
from standup.sim import floor as floor_presets
from standup.torch_math import quat_mul, yaw_quat


def _softness(preset) -> tuple[float, float, float]:
    """(solref time constant [s], solimp dmin, solimp width [m]) of a floor preset."""
    return float(preset.solref[0]), float(preset.solimp[0]), float(preset.solimp[2])


# the hard and soft presets, read from their one definition (standup.sim.floor)
HARD_FLOOR = _softness(floor_presets.hard())
SOFT_FLOOR = _softness(floor_presets.soft())


def _nominal(env, field: str) -> torch.Tensor:
    """The compiled (host) model's value of ``field`` as a float32 tensor on the env's device (cached)."""
    cache = env.__dict__.setdefault("_nominal_model", {})
    if field not in cache:
        cache[field] = torch.as_tensor(getattr(env.mj_model, field), dtype=torch.float32, device=env.device)
    return cache[field]


def _uniform_like(env, shape: tuple[int, ...], low: float, high: float) -> torch.Tensor:
    if not low <= high:
        raise ValueError(f"range [{low}, {high}] must have low <= high")
    return low + (high - low) * torch.rand((env.num_envs, *shape), device=env.device)


def _bodies(env, names) -> torch.Tensor:
    """Body ids of ``names`` (None: every body but the world), a cached index tensor on the env's device (no
    host-to-device copy per call)."""
    cache = env.__dict__.setdefault("_body_ids", {})
    key = None if names is None else tuple(names)
    if key not in cache:
        cache[key] = torch.as_tensor(_body_ids(env.mj_model, names), dtype=torch.long, device=env.device)
    return cache[key]


def _body_ids(m, names) -> list[int]:
    if names is None:
        return list(range(1, m.nbody))
    import mujoco

    ids = []
    for n in names:
        i = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, n)
        if i < 0:
            known = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b) for b in range(1, m.nbody)]
            raise ValueError(f"no body {n!r} in the robot model; bodies: {known}")
        ids.append(i)
    return ids


def _write(values: torch.Tensor, mask: torch.Tensor, new: torch.Tensor, index=...):
    """values[:, index] = new where mask (a world mask broadcast over the trailing dims), in place."""
    key = (slice(None), *(index if isinstance(index, tuple) else (index,)))
    old = values[key]
    m = mask.view(-1, *([1] * (old.ndim - 1)))
    values[key] = torch.where(m, new.to(values.dtype), old)


# -- floor ----------------------------------------------------------------------------------------
def floor_params_for_timeconst(timeconst, hard=HARD_FLOOR, soft=SOFT_FLOOR, dmax: float = 0.95):
    """(dmin, width) of a floor with solref time constant ``timeconst``: linear in the time constant through
    the hard preset (0.02 s: dmin 0.9, width 1 mm) and the soft one (0.1 s: dmin 0, width 20 mm), continued
    beyond them (0.2 s: width 43.75 mm), dmin clamped to [0, dmax), width to >= 0.1 mm. Tensors (their float
    dtype kept) or floats (float32)."""
    tc = torch.as_tensor(timeconst)
    tc = tc if tc.is_floating_point() else tc.float()
    s = (tc - hard[0]) / (soft[0] - hard[0])
    dmin = (hard[1] + s * (soft[1] - hard[1])).clamp(0.0, dmax - 1e-3)
    width = (hard[2] + s * (soft[2] - hard[2])).clamp(min=1e-4)
    return dmin, width


@register("event")
@writes_model_fields("geom_solref", "geom_solimp")
def floor_softness(env, mask: torch.Tensor, timeconst_range: tuple[float, float] = (0.02, 0.2),
                   dmin_range: tuple[float, float] | None = None, width_range: tuple[float, float] | None = None):
    """Each world's floor softness: the solref time constant [s] from U(timeconst_range) and the solimp
    dmin and width either tied to it (``floor_params_for_timeconst``: the hard preset at 0.02 s, the soft one
    at 0.1 s, continued beyond) or, given ``dmin_range`` / ``width_range`` [m], drawn on their own.
    The damping ratio, dmax, midpoint and power keep the compiled floor's values."""
    tc = _uniform(env, *timeconst_range)
    dmin, width = floor_params_for_timeconst(tc)
    if dmin_range is not None:
        dmin = _uniform(env, *dmin_range)
    if width_range is not None:
        width = _uniform(env, *width_range)
    _set_floor_field(env, mask, "geom_solref", 0, tc)
    _set_floor_field(env, mask, "geom_solimp", 0, dmin)
    _set_floor_field(env, mask, "geom_solimp", 2, width)


# -- robot --------------------------------------------------------------------------------------
@register("event")
@writes_model_fields("body_mass", "body_inertia")
def body_mass_scale(env, mask: torch.Tensor, scale_range: tuple[float, float] = (0.9, 1.1),
                    bodies: list[str] | None = None):
    """Each listed body's mass (None: every body) times a factor from U(scale_range), one per world and
    body; its rotational inertia scales with it (same shape, density scaled), the centre of mass stays."""
    ids = _bodies(env, bodies)
    s = _uniform_like(env, (len(ids),), *scale_range)
    _write(env.sim.model_field("body_mass"), mask, _nominal(env, "body_mass")[ids] * s, ids)
    _write(env.sim.model_field("body_inertia"), mask, _nominal(env, "body_inertia")[ids] * s[..., None], ids)


@register("event")
@writes_model_fields("body_ipos")
def body_com_offset(env, mask: torch.Tensor, offset_range: tuple[float, float] = (-0.02, 0.02),
                    bodies: list[str] | None = ("pelvis", "torso_link")):
    """Each listed body's centre of mass (``body_ipos``, body frame) shifted by U(offset_range) [m] per axis,
    per world and body."""
    ids = _bodies(env, None if bodies is None else list(bodies))
    d = _uniform_like(env, (len(ids), 3), *offset_range)
    _write(env.sim.model_field("body_ipos"), mask, _nominal(env, "body_ipos")[ids] + d, ids)


@register("event")
@writes_model_fields("actuator_gainprm", "actuator_biasprm")
def pd_gain_scale(env, mask: torch.Tensor, kp_scale_range: tuple[float, float] = (0.85, 1.15),
                  kd_scale_range: tuple[float, float] = (0.8, 1.2)):
    """Each actuator's PD gains scaled per world: kp by U(kp_scale_range), kd by U(kd_scale_range).
    A MuJoCo position actuator's force is gainprm[0] ctrl + biasprm[1] q + biasprm[2] qdot with
    gainprm[0] = kp = -biasprm[1] and biasprm[2] = -kd; kp is written to both (exactly opposite), so the
    actuator stays a servo about its target."""
    nu = env.mj_model.nu
    kp = _nominal(env, "actuator_gainprm")[:, 0] * _uniform_like(env, (nu,), *kp_scale_range)
    kd = _nominal(env, "actuator_biasprm")[:, 2] * _uniform_like(env, (nu,), *kd_scale_range)
    gain, bias = env.sim.model_field("actuator_gainprm"), env.sim.model_field("actuator_biasprm")
    _write(gain, mask, kp, (slice(None), 0))
    _write(bias, mask, -kp, (slice(None), 1))
    _write(bias, mask, kd, (slice(None), 2))


# -- action latency ---------------------------------------------------------------------------------
class ActionDelay:
    """A per-world delay line on the PD targets: ``delay[w]`` policy steps (0 .. ``max_delay``).

    Called by the action term on its targets (``env.ctrl_transforms``): returns q_cmd(t - delay), the
    reference and the residual of that step together. A world's first step after a reset
    (``episode_length_buf == 0``) fills its line with the targets it holds then (the reset pose the
    action term's reset set), so before ``delay`` steps have passed the motors keep that pose."""

    def __init__(self, env, max_delay: int):
        self.max_delay = int(max_delay)
        self.delay = torch.zeros(env.num_envs, dtype=torch.long, device=env.device)
        self.buffer = torch.zeros(env.num_envs, self.max_delay + 1, env.sim.ctrl.shape[-1], device=env.device)
        self._rows = torch.arange(env.num_envs, device=env.device)

    def __call__(self, env, ctrl: torch.Tensor) -> torch.Tensor:
        fresh = (env.episode_length_buf == 0).view(-1, 1, 1)
        past = torch.where(fresh, env.sim.ctrl.unsqueeze(1).expand_as(self.buffer), self.buffer)
        self.buffer = torch.cat((ctrl.unsqueeze(1), past[:, :-1]), dim=1)  # [:, k] = q_cmd(t-k)
        return self.buffer[self._rows, self.delay]


@register("event")
def action_latency(env, mask: torch.Tensor, delay_range: tuple[float, float] = (0, 2), max_delay: int = 2):
    """Each world's action latency, an integer number of policy steps (16 ms) drawn uniformly from
    round(delay_range[0]) .. round(delay_range[1]) (<= ``max_delay``, the length of the delay line)."""
    lo, hi = int(round(delay_range[0])), int(round(delay_range[1]))
    if not 0 <= lo <= hi <= max_delay:
        raise ValueError(f"action_latency: delay_range {list(delay_range)} must satisfy 0 <= low <= high <= "
                         f"max_delay={max_delay}")
    line = getattr(env, "action_delay", None)
    if line is None:
        line = env.action_delay = ActionDelay(env, max_delay)
        env.ctrl_transforms.append(line)
    elif line.max_delay != max_delay:
        raise ValueError(f"action_latency: max_delay changed from {line.max_delay} to {max_delay}")
    k = torch.randint(lo, hi + 1, (env.num_envs,), device=env.device)
    line.delay = torch.where(mask, k, line.delay)


# -- start pose: heading and position ---------------------------------------------------------------
class RootFrame:
    """A per-world rigid transform about the vertical: yaw ``yaw`` [rad] about the point ``pivot`` (x, y),
    then a horizontal shift ``offset`` [m]. Applied to a free-root state (qpos, qvel): position and
    orientation turned, world-frame linear velocity turned, body-frame angular velocity (MuJoCo's free
    joint qvel[3:6]) and joints unchanged."""

    def __init__(self, env, pivot: torch.Tensor):
        n = env.num_envs
        self.yaw = torch.zeros(n, device=env.device)
        self.offset = torch.zeros(n, 2, device=env.device)
        self.pivot = pivot

    def apply(self, qpos: torch.Tensor, qvel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        c, s = torch.cos(self.yaw), torch.sin(self.yaw)
        qpos, qvel = qpos.clone(), qvel.clone()
        dx, dy = qpos[:, 0] - self.pivot[0], qpos[:, 1] - self.pivot[1]
        qpos[:, 0] = self.pivot[0] + c * dx - s * dy + self.offset[:, 0]
        qpos[:, 1] = self.pivot[1] + s * dx + c * dy + self.offset[:, 1]
        qpos[:, 3:7] = quat_mul(yaw_quat(self.yaw), qpos[:, 3:7])
        vx, vy = qvel[:, 0].clone(), qvel[:, 1].clone()
        qvel[:, 0], qvel[:, 1] = c * vx - s * vy, s * vx + c * vy
        return qpos, qvel

    def __call__(self, env, qpos: torch.Tensor, qvel: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The env's reference hook: the reference of each world in that world's frame."""
        return self.apply(qpos, qvel)


@register("event")
def random_root_yaw(env, mask: torch.Tensor, yaw_range: tuple[float, float] = (-math.pi, math.pi),
                    offset_range: tuple[float, float] = (-0.5, 0.5)):
    """Reset (after ``reset_to_reference`` and the noise terms): turn each world's start state about the
    vertical through the reference's first root position by a yaw from U(yaw_range) [rad] and shift it by
    U(offset_range) [m] in x and y. The same transform is applied to that world's reference motion for
    the whole episode (``RootFrame``), so the robot tracks a reference turned with it: joint angles,
    heights and uprightness are unchanged, and so are the tracking rewards of an exactly tracking robot."""
    frame = getattr(env, "root_frame", None)
    if frame is None:
        frame = env.root_frame = RootFrame(env, env.motion_qpos[0, :2].clone())
        env.reference_transforms.append(frame)
    frame.yaw = torch.where(mask, _uniform(env, *yaw_range), frame.yaw)
    frame.offset = torch.where(mask.unsqueeze(-1), _uniform_like(env, (2,), *offset_range), frame.offset)
    env.reset_qpos[:], env.reset_qvel[:] = frame.apply(env.reset_qpos, env.reset_qvel)


# -- pushes -----------------------------------------------------------------------------------------
def in_phase_window(env, phase_range) -> torch.Tensor:
    """(N,) bool: the world's reference phase lies in [phase_range[0], phase_range[1]] (None: always)."""
    if phase_range is None:
        return torch.ones(env.num_envs, dtype=torch.bool, device=env.device)
    lo, hi = phase_range
    return (env.phase >= lo) & (env.phase <= hi)


@register("event")
def push_horizontal(env, mask: torch.Tensor, speed_range: tuple[float, float] = (0.0, 0.5),
                    phase_range: tuple[float, float] | None = None):
    """Interval: add to the root a horizontal velocity [m/s] of size U(speed_range) in a direction drawn
    uniformly on the circle, in the worlds in ``mask`` whose reference phase lies in ``phase_range``
    (e.g. [0.2, 0.8]: during the rise; None: at any time)."""
    due = mask & in_phase_window(env, phase_range)
    speed = _uniform(env, *speed_range)
    angle = _uniform(env, 0.0, 2.0 * math.pi)
    dv = torch.stack((speed * torch.cos(angle), speed * torch.sin(angle)), dim=-1)
    env.qvel[:, 0:2] += torch.where(due.unsqueeze(-1), dv, torch.zeros_like(dv))
