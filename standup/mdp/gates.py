"""The paper's phase gates (Sec. II-B): per-world factors that reward terms name in their ``gate``."""

from __future__ import annotations

import torch


def phase_gates(phase: torch.Tensor, start: float, span: float, track_drop: float) -> dict[str, torch.Tensor]:
    """w_t = clip((phi - start) / span, 0, 1) ("stand"), w_track = 1 - track_drop w_t ("track");
    the paper: start 0.65, span 0.35, track_drop 0.5."""
    w = ((phase - start) / span).clamp(0.0, 1.0)
    return {"stand": w, "track": 1.0 - track_drop * w}
