"""Hands kept on the floor while the body moves: the key-pose option ``hands`` (see synth.py).

Without the option the arm joints are interpolated like every other joint, so a hand that is down at
both ends of a segment can swing through the air, or through the floor (``lift_body`` then raises the
whole body onto it), in between. The option on the key pose that ends a segment:
- ``slide``: the pose's arms are as configured; in between each hand moves along the floor on a straight
  line from the previous pose's spot to this pose's;
- ``hold``: the pose's arms are solved so that each hand stays on the previous pose's spot, and every
  frame in between keeps it there;
- ``release``: the hands stay on the previous pose's spots up to the fraction ``hands_by`` (default 0.5)
  of the segment, then the arms blend smoothly into their interpolated angles (the hands lift off).

A hand's *spot* is the floor projection (x, y) [m] of the centre of its ``hand_collision`` capsule; the
hand is *on* its spot when that centre is over it and the lowest point of its hand and wrist geoms is on
the floor (z = 0). In a frame the body is placed by everything but the arms, then each arm's shoulder
pitch, shoulder roll and elbow are solved by Gauss-Newton for the least change from the interpolated
angles that puts the hand on its spot, height first (``WEIGHTS``); where the spot is out of reach the
hand stays on the floor as near to it as it gets (``synthesize`` reports the largest miss per segment).
"""

from __future__ import annotations

import mujoco
import numpy as np

from standup.motion.authoring.keyposes import Ctx, smootherstep

SIDES = ("left", "right")
ARM_JOINTS = ("shoulder_pitch", "shoulder_roll", "elbow")
MODES = ("hold", "slide", "release")
ELBOW_MAX = np.radians(90.0)  # [rad] the solve's bound: the arm reaches farthest at ~82.5 deg; the G1's range goes on
                              # to 120 deg, bending it backwards
WEIGHTS = np.array([1.0, 1.0, 10.0])  # spot x, y, height: on the floor first, over the spot as near as it reaches
DAMPING = 0.1  # [m per rad]: weight of the change from the interpolated angles against the spot error


def _geom_cols(ctx: Ctx, side: str, parts) -> list[int]:
    """Columns of ``ctx.geoms`` of one side's ``<side>_<part>_collision`` geoms (kept in ``ctx.cols``)."""
    key = f"{side}:{'+'.join(parts)}"
    if key not in ctx.cols:
        names = [mujoco.mj_id2name(ctx.m, mujoco.mjtObj.mjOBJ_GEOM, int(g)) for g in ctx.geoms]
        ctx.cols[key] = [i for i, n in enumerate(names) if n in {f"{side}_{p}_collision" for p in parts}]
    return ctx.cols[key]


def _arm_qadr(ctx: Ctx, side: str) -> np.ndarray:
    return np.array([7 + ctx.names.index(f"{side}_{j}_joint") for j in ARM_JOINTS])


def _spot(ctx: Ctx, side: str) -> np.ndarray:
    """(x, y) [m] of one side's hand capsule centre in the pose ``ctx.d`` holds."""
    return ctx.d.geom_xpos[ctx.geoms[_geom_cols(ctx, side, ("hand",))[0]], :2]


def spots(ctx: Ctx, q: np.ndarray) -> np.ndarray:
    """(2, 2): the floor spot (x, y) [m] of the left and the right hand in pose ``q``."""
    ctx.fk(q)
    return np.stack([_spot(ctx, s) for s in SIDES])


def hand_error(ctx: Ctx, q: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(2, 3): per hand, its spot minus the target (x, y) and its lowest point's height [m]."""
    low = ctx.lowest(q)  # also the forward kinematics that _spot reads
    return np.array([np.r_[_spot(ctx, s) - targets[k], low[_geom_cols(ctx, s, ("hand", "wrist"))].min()]
                     for k, s in enumerate(SIDES)])


def hands_by(spec: dict) -> float:
    """A ``hands`` key pose's ``hands_by``: the fraction of its segment by which the hands reach their spots
    (``hold``, ``slide``; default 1) or up to which they stay on the first ones (``release``; default 0.5)."""
    by = float(spec.get("hands_by", 0.5 if spec.get("hands") == "release" else 1.0))
    if not 0.0 < by <= 1.0:
        raise ValueError(f"key pose {spec['name']!r}: hands_by: {by:g}, expected a fraction in (0, 1]")
    return by


def segment_spots(spec: dict, spots_a: np.ndarray, spots_b: np.ndarray, u: float) -> np.ndarray | None:
    """The spots (2, 2) [m] the hands are held on at the fraction ``u`` of the segment that ends at key pose
    ``spec``, or None where the arms follow their interpolated angles. ``hold``/``slide``: from the first
    pose's spots to this pose's, reached by the fraction ``hands_by`` (default 1) of the segment;
    ``release``: on the first pose's spots up to ``hands_by`` (default 0.5), then free (:func:`release`)."""
    mode = spec.get("hands")
    if mode is None:
        return None
    by = hands_by(spec)
    if mode == "release":
        return spots_a if u <= by else None
    w = float(smootherstep(u / by))
    return (1.0 - w) * spots_a + w * spots_b


def release(ctx: Ctx, held: np.ndarray, q: np.ndarray, spec: dict, u: float) -> np.ndarray:
    """``q`` with its arms blended from ``held``'s (the last frame on the spots) to its own angles, smoothly
    over the rest of a ``release`` segment after ``hands_by``."""
    by = hands_by(spec)
    w = float(smootherstep((u - by) / (1.0 - by))) if by < 1.0 else 1.0
    q = q.copy()
    for side in SIDES:
        adr = _arm_qadr(ctx, side)
        q[adr] = (1.0 - w) * held[adr] + w * q[adr]
    return q


def starts(ctx: Ctx, q: np.ndarray, prev: np.ndarray) -> list[np.ndarray]:
    """Start poses for solving a key pose's arms once (:func:`place_hands` finds the nearest solution, which
    from one start can be a dead end): ``q``'s and ``prev``'s arms, and shoulder pitch every 30 deg."""
    out = [q, prev]
    for pitch in np.radians(np.arange(-165.0, 60.0, 30.0)):
        s = q.copy()
        s[[_arm_qadr(ctx, side)[0] for side in SIDES]] = pitch
        out.append(s)
    return out


def place_hands(ctx: Ctx, q: np.ndarray, targets: np.ndarray, start: np.ndarray | None = None,
                damping: float = DAMPING) -> tuple[np.ndarray, float]:
    """``q`` with each arm's shoulder pitch, roll and elbow solved so that its hand is on ``targets`` (2, 2)
    [m] (within the joint ranges), the least change from ``q``'s angles; the search starts from ``start``'s
    arm angles (the previous frame: the arm moves continuously) or ``q``'s. Returns it and the largest
    remaining error [m]."""
    q = q.copy()
    for k, side in enumerate(SIDES):
        adr = _arm_qadr(ctx, side)
        jid = [ctx.m.actuator_trnid[a - 7, 0] for a in adr]
        lo, hi = ctx.m.jnt_range[jid, 0], ctx.m.jnt_range[jid, 1].copy()
        hi[2] = min(hi[2], ELBOW_MAX)
        prior = q[adr].copy()

        def resid(x, adr=adr, prior=prior, k=k, lo=lo, hi=hi):
            q[adr] = np.clip(x, lo, hi)
            return np.r_[hand_error(ctx, q, targets)[k] * WEIGHTS, damping * (x - prior)]

        x0 = prior if start is None else start[adr]
        q[adr] = np.clip(_least_squares(resid, x0), lo, hi)
    return q, float(np.abs(hand_error(ctx, q, targets)).max())


def _least_squares(fun, x0: np.ndarray, max_step: float = np.radians(10.0), iters: int = 40,
                   eps: float = 1e-6) -> np.ndarray:
    """Minimise |fun(x)|^2 by Gauss-Newton with a forward-difference Jacobian; a step longer than
    ``max_step`` [rad] is shortened as a whole (clipping each angle alone would turn the step's direction)."""
    x = np.array(x0, dtype=np.float64)
    for _ in range(iters):
        r = fun(x)
        jac = np.stack([(fun(x + eps * e) - r) / eps for e in np.eye(len(x))], axis=1)
        step = np.linalg.solve(jac.T @ jac + 1e-9 * np.eye(len(x)), -jac.T @ r)
        step *= min(1.0, max_step / max(float(np.abs(step).max()), 1e-12))
        x = x + step
        if np.abs(step).max() < 1e-7:
            break
    return x
