"""Floor-contact statistics of a batched WarpSim or of plain MuJoCo data (penetration, contact count)."""

from __future__ import annotations

import mujoco
import numpy as np


def contact_stats_from_warp(sim, floor_geom: int):
    """(max_penetration [N] m >= 0, count [N] int64) of the active floor contacts of a WarpSim.

    Torch scatter ops over the whole contact buffer: a slot counts when its index < nacon and one
    of its geoms is ``floor_geom``; penetration = max(0, -dist). Stays on the sim's device.
    """
    import torch

    n = sim.num_worlds
    geom = sim.contact_geom
    mask = sim.active_contacts() & ((geom[:, 0] == floor_geom) | (geom[:, 1] == floor_geom))
    world = sim.contact_world.long().clamp(0, n - 1)
    pen = torch.where(mask, (-sim.contact_dist).clamp(min=0.0), torch.zeros_like(sim.contact_dist))
    max_pen = torch.zeros(n, dtype=pen.dtype, device=pen.device).scatter_reduce_(0, world, pen, "amax", include_self=True)
    count = torch.zeros(n, dtype=torch.int64, device=pen.device).index_add_(0, world, mask.long())
    return max_pen, count


def contact_stats_from_mjdata(m: mujoco.MjModel, d: mujoco.MjData, floor_geom: int):
    """(max_penetration [1] m >= 0, count [1]) of the floor contacts of plain MuJoCo data."""
    pens = [max(0.0, -d.contact[i].dist) for i in range(d.ncon) if floor_geom in d.contact[i].geom]
    return np.array([max(pens, default=0.0)]), np.array([len(pens)], dtype=np.int64)
