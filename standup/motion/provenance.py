"""Which reference a policy was trained on: a small record kept in its checkpoint, and the check that a
reference built later (play, export, a fine-tune) is the same one.

A policy tracks its reference frame by frame, so it is only as reproducible as the reference. A clip's
reference depends on how it was preprocessed (``env.motion_height``, ``env.motion_hand_carry``, the
converter's options), and a default that changes later changes the reference silently: the clip policy
trained on the authors' clip with the arm fix solved frame by frame falls (0.066 m) on the same clip with the
fix carried over 0.1 s. The record holds the source's name and preprocessing (exact) and the mean of every
qpos column over ``WINDOWS`` equal stretches of frames (compared with a tolerance: the same file converted
on another CPU may differ in the last bits).
"""

from __future__ import annotations

import numpy as np

from standup.motion.motion import Motion

WINDOWS = 32  # stretches of frames whose mean qpos is recorded (~0.26 s each for the authors' 8.4 s clip)
TOLERANCE = 1e-3  # [m, rad, quaternion units] the largest difference of a window's mean counted as the same


def signature(motion: Motion, windows: int = WINDOWS) -> dict:
    """The record of ``motion`` kept with a policy: plain Python values (a weights-only checkpoint reads them)."""
    parts = np.array_split(np.arange(motion.num_frames), min(windows, motion.num_frames))
    means = np.stack([motion.qpos[p].mean(axis=0) for p in parts])
    return {"source": motion.source, "frames": motion.num_frames, "fps": motion.fps,
            "preprocessing": dict(motion.preprocessing), "window_mean_qpos": means.tolist()}


def differences(recorded: dict, motion: Motion, tolerance: float = TOLERANCE) -> list[str]:
    """How ``motion`` differs from the ``recorded`` signature, one phrase each (empty: the same reference)."""
    out = []
    if int(recorded.get("frames", -1)) != motion.num_frames:
        out.append(f"{recorded.get('frames')} frames there, {motion.num_frames} here")
    if abs(float(recorded.get("fps", 0.0)) - motion.fps) > 1e-9:
        out.append(f"{recorded.get('fps')} fps there, {motion.fps:g} here")
    there, here = dict(recorded.get("preprocessing", {})), motion.preprocessing
    for key in sorted(set(there) | set(here)) if there and here else ():  # an .npz from before it was kept has
        if key != "from" and there.get(key) != here.get(key):  # none: its qpos alone; the file's name may change
            out.append(f"{key}: {there.get(key)!r} there, {here.get(key)!r} here")
    if not out:
        sig = signature(motion, windows=len(recorded.get("window_mean_qpos", [])) or WINDOWS)
        a, b = np.asarray(recorded.get("window_mean_qpos", [])), np.asarray(sig["window_mean_qpos"])
        if a.shape != b.shape:
            out.append(f"qpos windows {a.shape} there, {b.shape} here")
        else:
            gap = np.abs(a - b)
            if gap.max() > tolerance:
                w, c = np.unravel_index(int(gap.argmax()), gap.shape)
                t = (w + 0.5) * motion.duration / len(a)
                out.append(f"qpos column {c} differs by {gap.max():.4f} around {t:.2f} s (the largest of {len(a)} "
                           f"window means; tolerance {tolerance:g})")
    return out


def recorded(saved: dict) -> dict | None:
    """The reference record in a checkpoint dict (None: trained before it was kept)."""
    infos = saved.get("infos") if isinstance(saved, dict) else None
    state = infos.get("env_state") if isinstance(infos, dict) else None
    record = state.get("motion") if isinstance(state, dict) else None
    return record if isinstance(record, dict) else None


def check(saved: dict, motion: Motion) -> list[str] | None:
    """How ``motion`` differs from the reference the checkpoint ``saved`` was trained on ([]: the same one;
    None: the checkpoint keeps no record)."""
    record = recorded(saved)
    return None if record is None else differences(record, motion)


def verdict(saved: dict | None, motion: Motion) -> str:
    """One word or line for a result file (play's metrics.json, export's policy.json): "same",
    "differs: <what>", "not recorded" (a checkpoint from before the record was kept) or "no policy"."""
    if saved is None:
        return "no policy"
    diffs = check(saved, motion)
    return "not recorded" if diffs is None else ("differs: " + "; ".join(diffs) if diffs else "same")
