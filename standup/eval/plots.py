"""Figures of the paper from a ``Rollout`` (matplotlib Agg backend, PNG files).

* ``plot_height_uprightness`` — Fig. 2: pelvis height [m] and uprightness vs time [s].
* ``plot_contacts`` — Fig. 4: max floor penetration [mm] and active floor-contact count vs time.
* ``plot_tracking_error`` — RMS joint error [rad] vs time and per joint.
* ``plot_distribution`` — statistical mode: histograms of final height and uprightness over worlds.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from standup.eval import metrics as M  # noqa: E402
from standup.eval.record import Rollout, uprightness_from_quat  # noqa: E402


def save_figure(fig, path, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` (its folder made) and close it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def _title(r: Rollout, what: str, world: int | None = None) -> str:
    bits = [what]
    if r.label:
        bits.append(r.label)
    if r.floor_name:
        bits.append(f"{r.floor_name} floor")
    if world is not None and r.num_worlds > 1:
        bits.append(f"world {world}")
    return " — ".join(bits)


def _mark_events(ax, r: Rollout, world: int):
    """Dashed line at the end of the reference motion, red line at a termination."""
    if np.isfinite(r.motion_duration) and r.motion_duration <= r.t[-1]:
        ax.axvline(r.motion_duration, color="0.5", ls=":", lw=1, label="end of reference")
    term = np.flatnonzero(r.terminated[:, world])
    if term.size:
        ax.axvline(r.t[term[0]], color="tab:red", lw=1, label="terminated")


def plot_height_uprightness(r: Rollout, path, world: int = 0) -> Path:
    """Fig. 2: pelvis height [m] (with h_stand and the reference) and uprightness vs time."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    a1.plot(r.t, r.pelvis_height[:, world], color="tab:blue", lw=1.8, label="simulated")
    ref = r.ref_qpos[:, world]
    if np.isfinite(ref[:, 2]).any():
        a1.plot(r.t, ref[:, 2], color="tab:orange", ls="--", lw=1.2, label="reference")
        a2.plot(r.t, uprightness_from_quat(ref[:, 3:7]), color="tab:orange", ls="--", lw=1.2, label="reference")
    a1.axhline(r.stand_height, color="k", ls="--", lw=0.8, label=f"target $h_{{stand}}$ = {r.stand_height:.3f} m")
    a1.set_ylabel("pelvis height [m]")
    a1.set_title(_title(r, "Pelvis height and uprightness", world))
    _mark_events(a1, r, world)
    a1.legend(loc="upper left", fontsize=8)
    a1.grid(alpha=0.3)
    a2.plot(r.t, r.uprightness[:, world], color="tab:green", lw=1.8, label="simulated")
    a2.axhline(1.0, color="k", ls="--", lw=0.8, label="upright (1.0)")
    a2.set_ylim(-0.02, 1.05)
    a2.set_ylabel("uprightness [-]")
    a2.set_xlabel("time [s]")
    _mark_events(a2, r, world)
    a2.legend(loc="lower right", fontsize=8)
    a2.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_contacts(r: Rollout, path, world: int = 0) -> Path:
    """Fig. 4: largest floor-contact penetration [mm] and number of active floor contacts vs time."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    pen = r.max_penetration[:, world].astype(float) * 1e3
    a1.plot(r.t, pen, color="tab:purple", lw=1.5)
    k = int(np.argmax(pen))
    a1.plot(r.t[k], pen[k], "o", color="tab:red")
    a1.annotate(f"$\\delta_{{max}}$ = {pen[k]:.1f} mm at t = {r.t[k]:.2f} s", (r.t[k], pen[k]),
                xytext=(10, -14), textcoords="offset points", fontsize=9, color="tab:red",
                ha="left" if r.t[k] < 0.7 * r.t[-1] else "right")
    a1.set_ylim(0, max(1.0, pen[k]) * 1.15)
    a1.set_ylabel("max penetration depth [mm]")
    a1.set_title(_title(r, "Active floor contacts", world))
    a1.grid(alpha=0.3)
    a2.step(r.t, r.contact_count[:, world], where="post", color="tab:brown", lw=1.5)
    a2.set_ylabel("active floor contacts [-]")
    a2.set_xlabel("time [s]")
    a2.set_ylim(bottom=0)
    a2.grid(alpha=0.3)
    for a in (a1, a2):
        _mark_events(a, r, world)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_tracking_error(r: Rollout, path, world: int = 0) -> Path:
    """RMS joint-position error [rad] over the 29 joints vs time, and per-joint RMS over the rollout."""
    per_step = M.rms_error_per_step(r)[:, world]
    per_joint = M.rms_error_per_joint(r, world)
    agg = M.rms_joint_error(r.world(world))[0]
    names = list(np.asarray(r.joint_names).tolist()) or [str(j) for j in range(per_joint.size)]
    names = [n.replace("_joint", "") for n in names]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(9, 7), gridspec_kw=dict(height_ratios=[1, 1.3]))
    a1.plot(r.t, per_step, color="tab:blue", lw=1.5)
    a1.axhline(agg, color="k", ls="--", lw=0.8, label=f"aggregate RMS = {agg:.4f} rad")
    _mark_events(a1, r, world)
    a1.set_xlabel("time [s]")
    a1.set_ylabel("RMS joint error [rad]")
    a1.set_title(_title(r, "Reference tracking error", world))
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    x = np.arange(per_joint.size)
    a2.bar(x, per_joint, color="tab:blue")
    a2.set_xticks(x, names, rotation=70, ha="right", fontsize=7)
    a2.set_ylabel("RMS error [rad]")
    a2.set_title("per joint, over the rollout", fontsize=10)
    a2.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_distribution(r: Rollout, path, criteria: M.SuccessCriteria = M.SuccessCriteria()) -> Path:
    """Histograms over worlds of final pelvis height [m] and final uprightness, with success thresholds."""
    pw = M.per_world_metrics(r, criteria)
    fh, fu = pw["final_pelvis_height_m"], pw["final_uprightness"]
    k, n = int(pw["success"].sum()), r.num_worlds
    lo, hi = M.wilson_interval(k, n)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4))
    bins = 40  # fixed ranges: identical worlds still give a visible bar
    top = max(1.15 * r.stand_height, float(np.nanmax(fh)) if np.isfinite(fh).any() else 0.0)
    a1.hist(fh[np.isfinite(fh)], bins=bins, range=(0.0, top), color="tab:blue", alpha=0.8)
    a1.axvline(r.stand_height, color="k", ls="--", lw=1, label=f"target {r.stand_height:.3f} m")
    a1.axvline(criteria.height_frac * r.stand_height, color="tab:red", ls=":", lw=1,
               label=f"success ≥ {criteria.height_frac:.2f}·target")
    a1.set_xlabel("final pelvis height [m]")
    a1.set_ylabel("worlds [-]")
    a1.legend(fontsize=8)
    a2.hist(fu[np.isfinite(fu)], bins=bins, range=(0.0, 1.0), color="tab:green", alpha=0.8)
    a2.axvline(criteria.min_uprightness, color="tab:red", ls=":", lw=1, label=f"success ≥ {criteria.min_uprightness:.2f}")
    a2.set_xlabel("final uprightness [-]")
    a2.legend(fontsize=8)
    fig.suptitle(_title(r, f"Final state over {n} worlds: success {k}/{n} = {k / n:.1%} (95 % CI {lo:.1%}–{hi:.1%})"),
                 fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_all(r: Rollout, out_dir, world: int = 0) -> list[Path]:
    """Every rollout figure into ``out_dir`` (distribution only when N > 1)."""
    out = Path(out_dir)
    paths = [plot_height_uprightness(r, out / "height_uprightness.png", world),
             plot_contacts(r, out / "contacts.png", world),
             plot_tracking_error(r, out / "tracking_error.png", world)]
    if r.num_worlds > 1:
        paths.append(plot_distribution(r, out / "distribution.png"))
    return paths
