"""Small batched math helpers (torch): rotations (quaternions as w, x, y, z), a clipped Gaussian's mean."""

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


def quat_mul(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """Hamilton product q1 q2 (..., 4): the rotation q2 followed by q1."""
    w1, x1, y1, z1 = q1.unbind(-1)
    w2, x2, y2, z2 = q2.unbind(-1)
    return torch.stack((w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
                        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
                        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2), dim=-1)


def quat_rotate_inverse(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """R(q)^T v: a world-frame vector v (..., 3) in the body frame of orientation q (..., 4)."""
    w, u = q[..., :1], -q[..., 1:]  # the conjugate rotates the other way
    t = 2.0 * torch.cross(u, v, dim=-1)
    return v + w * t + torch.cross(u, t, dim=-1)


def yaw_quat(yaw: torch.Tensor) -> torch.Tensor:
    """Quaternion (..., 4) of a rotation by ``yaw`` [rad] about the world z axis."""
    h = 0.5 * yaw
    z = torch.zeros_like(h)
    return torch.stack((torch.cos(h), z, z, torch.sin(h)), dim=-1)


def expected_clipped_gaussian(mu: torch.Tensor, sigma: torch.Tensor, clip: float = 1.0) -> torch.Tensor:
    """E[clip(mu + sigma * eps, -clip, clip)], eps ~ N(0, 1), elementwise (closed form; sigma > 0): the mean of the
    action a Gaussian policy's env executes where the env clips its actions, which differs from clip(mu) as sigma
    grows (mu = 1, sigma = 0.8, clip 1: 0.682). Plain ops (erf, exp): TorchScript and ONNX export it."""
    a = (-clip - mu) / sigma
    b = (clip - mu) / sigma
    cdf_a = 0.5 * (1.0 + torch.erf(a * 0.7071067811865476))  # Phi(x) = (1 + erf(x / sqrt 2)) / 2
    cdf_b = 0.5 * (1.0 + torch.erf(b * 0.7071067811865476))
    pdf_a = torch.exp(-0.5 * a * a) * 0.3989422804014327  # phi(x) = exp(-x^2 / 2) / sqrt(2 pi)
    pdf_b = torch.exp(-0.5 * b * b) * 0.3989422804014327
    return clip * (1.0 - cdf_b - cdf_a) + mu * (cdf_b - cdf_a) + sigma * (pdf_a - pdf_b)
