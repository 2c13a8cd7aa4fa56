"""The paper's evaluation metrics, computed from a ``Rollout``, per world and aggregated.

Every per-world metric uses only the *valid* steps of a world: all steps up to and including its
first failure termination (later steps may belong to an auto-reset episode).

Units: s, m, m/s, rad, J; penetration is reported in mm in ``metrics.json``
(``max_penetration_mm``) and in metres in the array helpers.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from standup.eval.record import Rollout


@dataclass(frozen=True)
class SuccessCriteria:
    """reached_end = the rollout ran to the reference's end + stand interval without a failure termination;
    completed = reached_end AND final pelvis height >= height_frac * h_stand (it stood at the end);
    success = completed AND final uprightness >= min_uprightness."""

    height_frac: float = 0.9
    min_uprightness: float = 0.95


@dataclass(frozen=True)
class StandCriteria:
    """Time to stand: first time h >= up_height [m] after which h never drops below down_height [m]."""

    up_height: float = 0.7
    down_height: float = 0.5


DEFINITIONS = {
    "reached_end_rate": "fraction of worlds that ran to the end of the reference + stand interval without a "
                        "failure termination (what 'completion' meant before: true also for a world lying on the floor)",
    "completion_rate": "fraction of worlds that reached the end AND ended with pelvis height >= "
                       "criteria.height_frac * stand_height_m (they stood at the end)",
    "success_rate": "fraction of worlds that completed AND ended with uprightness >= criteria.min_uprightness",
}

FOOT_LOW_Z = 0.06  # m: a foot (ankle-roll origin) below this counts as on the ground for slip


# -- small array helpers ----------------------------------------------------------------------------
def valid_mask(terminated: np.ndarray) -> np.ndarray:
    """(T, N) bool: steps up to and including each world's first termination."""
    term = np.asarray(terminated, bool)
    before = np.cumsum(term, axis=0) - term  # terminations strictly before step k
    return before == 0


def last_valid_index(valid: np.ndarray) -> np.ndarray:
    """(N,) index of each world's last valid step."""
    return valid.shape[0] - 1 - np.argmax(valid[::-1], axis=0)


def final_value(x: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(N,) value of x (T, N) at each world's last valid step."""
    return x[last_valid_index(valid), np.arange(x.shape[1])]


def masked_max(x: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """(N,) max of x (T, N) over valid steps."""
    return np.where(valid, x, -np.inf).max(axis=0)


def joint_errors(r: Rollout) -> np.ndarray:
    """(T, N, 29) q_sim - q_ref [rad] over the actuated joints."""
    adr = np.asarray(r.qpos_adr)
    return r.qpos[..., adr].astype(np.float64) - r.ref_qpos[..., adr].astype(np.float64)


def rms_joint_error(r: Rollout, valid: np.ndarray | None = None) -> tuple[float, np.ndarray]:
    """Aggregate RMS joint error [rad] (paper: sqrt of the mean over steps and joints of (q - q_ref)^2),
    pooled over all valid steps of all worlds, and per world (N,)."""
    valid = valid_mask(r.terminated) if valid is None else valid
    sq = joint_errors(r) ** 2  # (T, N, J)
    w = valid[..., None] * np.ones_like(sq)
    per_world = np.sqrt((sq * w).sum(axis=(0, 2)) / w.sum(axis=(0, 2)))
    pooled = float(np.sqrt((sq * w).sum() / w.sum()))
    return pooled, per_world


def rms_error_per_step(r: Rollout) -> np.ndarray:
    """(T, N) RMS over the 29 joints at each step [rad]."""
    return np.sqrt((joint_errors(r) ** 2).mean(axis=-1))


def rms_error_per_joint(r: Rollout, world: int | None = None) -> np.ndarray:
    """(29,) RMS over valid steps (of one world, or pooled over all) for each joint [rad]."""
    valid = valid_mask(r.terminated)
    sq = joint_errors(r) ** 2
    if world is not None:
        sq, valid = sq[:, world : world + 1], valid[:, world : world + 1]
    return np.sqrt((sq * valid[..., None]).sum(axis=(0, 1)) / valid.sum())


def reached_end(r: Rollout, valid: np.ndarray | None = None) -> np.ndarray:
    """(N,) bool: no termination, the reference end was reached (phase >= 1 when recorded) and the
    rollout covers motion_duration + stand_interval (when motion_duration is known), within one step."""
    term = np.asarray(r.terminated, bool).any(axis=0)
    ok = ~term
    phase = np.asarray(r.phase, float)
    if np.isfinite(phase).any():
        ok &= np.nanmax(np.where(np.isfinite(phase), phase, -np.inf), axis=0) >= 1.0 - 1e-6
    if np.isfinite(r.motion_duration):
        ok &= bool(r.t[-1] >= r.motion_duration + r.stand_interval - r.dt * 1.001)
    return ok


def time_to_stand(t: np.ndarray, h: np.ndarray, valid: np.ndarray, c: StandCriteria = StandCriteria()) -> np.ndarray:
    """(N,) first time [s] with h >= up_height after which h (valid steps) never drops below
    down_height; NaN if never."""
    hv = np.where(valid, h, np.inf)  # invalid steps do not break the "never drops" condition
    # stays[k] = h >= down for every step >= k
    stays = np.flip(np.logical_and.accumulate(np.flip(hv >= c.down_height, 0), axis=0), 0)
    ok = (h >= c.up_height) & valid & stays
    out = np.full(h.shape[1], np.nan)
    has = ok.any(axis=0)
    out[has] = t[np.argmax(ok, axis=0)[has]]
    return out


def foot_slip(r: Rollout, t_stand: np.ndarray, valid: np.ndarray, low_z: float = FOOT_LOW_Z) -> np.ndarray:
    """(N,) mean horizontal foot speed [m/s] over (valid step, foot) samples with t >= t_stand and
    foot z < low_z; NaN if the world never stood or no foot was low."""
    speed = np.linalg.norm(r.foot_vel[..., :2].astype(np.float64), axis=-1)  # (T, N, 2)
    after = (r.t[:, None] >= np.where(np.isnan(t_stand), np.inf, t_stand)[None]) & valid  # (T, N)
    sel = after[..., None] & (r.foot_pos[..., 2] < low_z)
    n = sel.sum(axis=(0, 2))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, (speed * sel).sum(axis=(0, 2)) / n, np.nan)


def mechanical_energy(r: Rollout, valid: np.ndarray) -> np.ndarray:
    """(N,) sum over valid steps and joints of |tau * qdot| * dt [J] (sampled at the policy rate)."""
    qd = r.qvel[..., np.asarray(r.dof_adr)].astype(np.float64)
    p = np.abs(r.torque.astype(np.float64) * qd).sum(axis=-1)  # (T, N) W
    return (p * valid).sum(axis=0) * r.dt


def peak_torque_ratio(r: Rollout, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,) max over joints of peak |tau| / torque limit, and (N,) index of that joint."""
    peak = np.where(valid[..., None], np.abs(r.torque.astype(np.float64)), 0.0).max(axis=0)  # (N, J)
    ratio = peak / np.asarray(r.torque_limit, float)[None]
    return ratio.max(axis=1), ratio.argmax(axis=1)


def max_penetration(r: Rollout, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N,) maximum floor penetration [m] over valid steps and (N,) its time [s]."""
    x = np.where(valid, r.max_penetration.astype(np.float64), -np.inf)
    k = x.argmax(axis=0)
    return x[k, np.arange(x.shape[1])], r.t[k]


def completed(reached: np.ndarray, final_height: np.ndarray, stand_height: float,
              c: SuccessCriteria = SuccessCriteria()) -> np.ndarray:
    """(N,) bool: motion completion = reached the reference's end (``reached_end``) AND stood there
    (final pelvis height >= c.height_frac * stand_height). A world lying on the floor at the end has
    reached the end of the reference but has not completed the motion."""
    return np.asarray(reached, bool) & (np.asarray(final_height) >= c.height_frac * stand_height)


def success(done: np.ndarray, final_height: np.ndarray, final_uprightness: np.ndarray, stand_height: float,
            c: SuccessCriteria = SuccessCriteria()) -> np.ndarray:
    """(N,) bool: completed AND final height >= c.height_frac * stand_height AND uprightness >= c.min_uprightness."""
    return np.asarray(done, bool) & (np.asarray(final_height) >= c.height_frac * stand_height) & (
        np.asarray(final_uprightness) >= c.min_uprightness)


# -- statistics ------------------------------------------------------------------------------------
def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95 % (default z) Wilson score interval for k successes out of n trials. Its lower bound at k = 0 and its
    upper bound at k = n are exactly 0 and 1 (the formula's, which rounding leaves at e.g. 2e-19 for 0 of 1000)."""
    if n <= 0:
        return (float("nan"), float("nan"))
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (0.0 if k <= 0 else max(0.0, centre - half), 1.0 if k >= n else min(1.0, centre + half))


def distribution(x) -> dict:
    """mean, std, p5, p50, p95, min, max of the finite values of x."""
    x = np.asarray(x, float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return dict(mean=None, std=None, p5=None, p50=None, p95=None, min=None, max=None, n=0)
    p5, p50, p95 = np.percentile(x, [5, 50, 95])
    return dict(mean=x.mean(), std=x.std(), p5=p5, p50=p50, p95=p95, min=x.min(), max=x.max(), n=int(x.size))


def _nanmean(x) -> float:
    x = np.asarray(x, float)
    return float(np.nanmean(x)) if np.isfinite(x).any() else float("nan")


# -- entry point -----------------------------------------------------------------------------------
def per_world_metrics(r: Rollout, criteria: SuccessCriteria = SuccessCriteria(),
                      stand: StandCriteria = StandCriteria()) -> dict[str, np.ndarray]:
    """Every metric as an (N,) array (see module docstring for units)."""
    valid = valid_mask(r.terminated)
    h, up = r.pelvis_height.astype(np.float64), r.uprightness.astype(np.float64)
    fh, fu = final_value(h, valid), final_value(up, valid)
    end = reached_end(r, valid)
    done = completed(end, fh, r.stand_height, criteria)
    t_stand = time_to_stand(r.t, h, valid, stand)
    pen, pen_t = max_penetration(r, valid)
    ratio, joint = peak_torque_ratio(r, valid)
    cnt = np.where(valid, r.contact_count, 0)
    return dict(
        rms_joint_error_rad=rms_joint_error(r, valid)[1],
        final_pelvis_height_m=fh, max_pelvis_height_m=masked_max(h, valid),
        final_uprightness=fu, max_uprightness=masked_max(up, valid),
        reached_end=end, completed=done, success=success(done, fh, fu, r.stand_height, criteria),
        max_penetration_mm=pen * 1e3, max_penetration_time_s=pen_t,
        contact_count_max=cnt.max(axis=0).astype(float), contact_count_mean=cnt.sum(axis=0) / valid.sum(axis=0),
        time_to_stand_s=t_stand, foot_slip_mps=foot_slip(r, t_stand, valid),
        energy_J=mechanical_energy(r, valid), peak_torque_ratio=ratio, peak_torque_joint=joint,
    )


def compute_metrics(r: Rollout, criteria: SuccessCriteria = SuccessCriteria(),
                    stand: StandCriteria = StandCriteria()) -> dict:
    """metrics.json content: ``metrics`` (aggregates over worlds), ``per_world`` lists, ``summary``
    (success rate + Wilson 95 % CI, distributions of final height / uprightness) and run metadata.

    Aggregates: RMS error pooled over every valid step of every world; max penetration, contact
    count max and peak torque ratio: max over worlds; completion / success: rates; others: mean
    over worlds (time to stand and foot slip over the worlds where they exist).
    """
    pw = per_world_metrics(r, criteria, stand)
    n = r.num_worlds
    k = int(pw["success"].sum())
    worst = int(np.argmax(pw["max_penetration_mm"]))
    names = list(np.asarray(r.joint_names).tolist())
    peak_w = int(np.argmax(pw["peak_torque_ratio"]))
    pj = int(pw["peak_torque_joint"][peak_w])
    agg = dict(
        rms_joint_error_rad=rms_joint_error(r)[0],
        final_pelvis_height_m=_nanmean(pw["final_pelvis_height_m"]),
        max_pelvis_height_m=_nanmean(pw["max_pelvis_height_m"]),
        stand_height_m=r.stand_height,
        final_uprightness=_nanmean(pw["final_uprightness"]),
        max_uprightness=_nanmean(pw["max_uprightness"]),
        reached_end_rate=float(pw["reached_end"].mean()),
        completion_rate=float(pw["completed"].mean()),
        success_rate=k / n,
        max_penetration_mm=float(pw["max_penetration_mm"][worst]),
        max_penetration_time_s=float(pw["max_penetration_time_s"][worst]),
        contact_count_max=float(pw["contact_count_max"].max()),
        contact_count_mean=_nanmean(pw["contact_count_mean"]),
        time_to_stand_s=_nanmean(pw["time_to_stand_s"]),
        stood_fraction=float(np.isfinite(pw["time_to_stand_s"]).mean()),
        foot_slip_mps=_nanmean(pw["foot_slip_mps"]),
        energy_J=_nanmean(pw["energy_J"]),
        peak_torque_ratio=float(pw["peak_torque_ratio"][peak_w]),
        peak_torque_joint=names[pj] if pj < len(names) else str(pj),
    )
    summary = dict(
        num_worlds=n, successes=k, success_rate=k / n, success_ci95=list(wilson_interval(k, n)),
        criteria=asdict(criteria), stand_criteria=asdict(stand), definitions=DEFINITIONS,
        final_pelvis_height_m=distribution(pw["final_pelvis_height_m"]),
        final_uprightness=distribution(pw["final_uprightness"]),
    )
    floor = dict(name=r.floor_name, solref=np.asarray(r.floor_solref).tolist(), solimp=np.asarray(r.floor_solimp).tolist())
    meta = dict(label=r.label, floor=floor, num_worlds=n, num_steps=r.num_steps, dt=r.dt,
                duration_s=float(r.t[-1]), motion_duration_s=r.motion_duration, num_ref_frames=r.num_ref_frames)
    per_world = {key: v.tolist() for key, v in pw.items()}
    return dict(**meta, metrics=agg, summary=summary, per_world=per_world)


# -- JSON ------------------------------------------------------------------------------------------
def to_jsonable(x):
    """Plain-JSON copy: numpy -> Python, NaN / inf -> None."""
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, np.ndarray):
        return to_jsonable(x.tolist())
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def write_metrics_json(metrics: dict, path) -> Path:
    """Write ``metrics`` as strict JSON (allow_nan=False) to ``path`` (a file, or a directory ->
    ``<dir>/metrics.json``); returns the file path."""
    path = Path(path)
    if path.suffix != ".json":
        path = path / "metrics.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(to_jsonable(metrics), indent=2, allow_nan=False) + "\n")
    return path


def read_metrics_json(path) -> dict:
    """Read a ``metrics.json`` (or the run directory holding one)."""
    path = Path(path)
    return json.loads((path / "metrics.json" if path.is_dir() else path).read_text())
