"""Floor contact presets and MuJoCo's soft-contact arithmetic (for analytic checks).

MuJoCo mixes contact parameters by geom priority: the geom with the higher ``priority`` wins,
at equal priority solref/solimp are averaged. The floor is added with a priority above every
robot geom (see ``standup.sim.scene``), so the preset below governs *every* robot-floor
contact, the feet included.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class FloorCfg:
    """MuJoCo contact parameters of the floor plane."""

    name: str = "hard"
    solref: list[float] = field(default_factory=lambda: [0.02, 1.0])  # (timeconst [s], dampratio)
    solimp: list[float] = field(default_factory=lambda: [0.9, 0.95, 0.001, 0.5, 2.0])  # dmin dmax width mid power
    friction: list[float] = field(default_factory=lambda: [1.0, 0.005, 0.0001])
    priority: int = 10  # must exceed every robot geom's priority

    def __post_init__(self):
        if len(self.solref) != 2:
            raise ValueError(f"floor.solref needs 2 values (timeconst, dampratio), got {list(self.solref)}")
        if len(self.solimp) == 3:  # MuJoCo's defaults for midpoint and power
            self.solimp = [*self.solimp, 0.5, 2.0]
        if len(self.solimp) != 5:
            raise ValueError(f"floor.solimp needs 3 or 5 values (dmin, dmax, width[, mid, power]), got {list(self.solimp)}")
        dmin, dmax, width = self.solimp[:3]
        if not (0.0 <= dmin <= dmax < 1.0) or width <= 0:
            raise ValueError(f"floor.solimp must satisfy 0 <= dmin <= dmax < 1 and width > 0, got {list(self.solimp)}")
        if self.solref[0] <= 0 or self.solref[1] <= 0:
            raise ValueError(f"floor.solref must be positive (timeconst, dampratio), got {list(self.solref)}")


def hard() -> FloorCfg:
    """MuJoCo's default contact: solref (0.02, 1), solimp (0.9, 0.95, 0.001) (paper, Method)."""
    return FloorCfg(name="hard", solref=[0.02, 1.0], solimp=[0.9, 0.95, 0.001, 0.5, 2.0])


def soft() -> FloorCfg:
    """The paper's compliant floor: solref (0.1, 1), solimp (0.0, 0.95, 0.02)."""
    return FloorCfg(name="soft", solref=[0.1, 1.0], solimp=[0.0, 0.95, 0.02, 0.5, 2.0])


PRESETS = {"hard": hard, "soft": soft}


def preset(name: str) -> FloorCfg:
    if name not in PRESETS:
        raise KeyError(f"unknown floor preset {name!r}; known: {sorted(PRESETS)} (or give solref/solimp)")
    return PRESETS[name]()


def impedance(depth, solimp) -> np.ndarray:
    """MuJoCo's solver impedance d(r) for penetration depth ``depth`` >= 0 (engine_core_constraint.c)."""
    dmin, dmax, width, mid, power = solimp
    x = np.clip(np.asarray(depth, dtype=np.float64) / width, 0.0, 1.0)
    if power == 1:
        y = x
    else:
        y = np.where(x <= mid, x**power / mid ** (power - 1), 1 - (1 - x) ** power / (1 - mid) ** (power - 1))
    return dmin + y * (dmax - dmin)


def resting_penetration(solref, solimp, gravity: float = 9.81) -> float:
    """Penetration [m] at rest of a single frictionless point contact under ``gravity``.

    At rest the constraint acceleration cancels gravity, A f = g. MuJoCo's regularised
    solution f = (a_ref - a0) / (A + R) with R = A (1 - d) / d and a_ref = -b v - k d(r) r,
    k = 1 / (dmax^2 timeconst^2 dampratio^2), gives k d(r)^2 |r| = g (1 - d(r)).
    Solved by bisection (the left side grows and the right side shrinks with |r|).
    """
    timeconst, dampratio = solref
    dmax = solimp[1]
    k = 1.0 / (dmax**2 * timeconst**2 * dampratio**2)

    def residual(r):
        d = float(impedance(r, solimp))
        return k * d * d * r - gravity * (1.0 - d)

    lo, hi = 0.0, 1.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if residual(mid) > 0:
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)
