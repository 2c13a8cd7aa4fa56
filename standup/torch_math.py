"""Small batched rotation helpers (torch, quaternions as w, x, y, z)."""

from __future__ import annotations

import torch


def quat_z_axis(q: torch.Tensor) -> torch.Tensor:
    """World-frame z-axis of the body with orientation ``q`` (..., 4) -> (..., 3)."""
    w, x, y, z = q.unbind(-1)
    return torch.stack((2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)), dim=-1)


def quat_angle_between(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """Rotation angle [rad] between two orientations: 2 acos |<q1, q2>| (normalised), in [0, pi]."""
    q1 = q1 / q1.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    q2 = q2 / q2.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    dot = (q1 * q2).sum(-1).abs().clamp(max=1.0)
    return 2.0 * torch.acos(dot)
