"""Checkpoint files: weights-only loading, atomic writes, and finding the newest readable one.

Every checkpoint is read with ``torch.load(weights_only=True)``: tensors and plain containers only,
so a file cannot run code when it is loaded. A file that needs more is refused, not executed.
"""

from __future__ import annotations

import glob
import os
import pickle
import re
from pathlib import Path

import torch

CKPT_RE = re.compile(r"model_(\d+)\.pt$")


class CheckpointError(ValueError):
    """A checkpoint cannot be used; the message names the file and why."""


class NotWeightsOnlyError(CheckpointError):
    """The file holds Python objects beyond tensors and plain containers (loading them could run code)."""


class UnreadableCheckpointError(CheckpointError):
    """The file is truncated, damaged or not a torch file."""


def load_checkpoint(path: str | Path, map_location: str | None = "cpu") -> dict:
    """The dict saved in ``path``, loaded weights-only; never unpickles arbitrary objects."""
    try:
        saved = torch.load(str(path), map_location=map_location, weights_only=True)
    except pickle.UnpicklingError:
        raise NotWeightsOnlyError(
            f"{path} is not a weights-only checkpoint: it holds Python objects beyond tensors and plain containers, "
            "and loading those could run code; refusing to load it (re-save it with the tensors only, as "
            "tools/ship_policy.py writes)") from None
    except FileNotFoundError:
        raise
    except Exception as e:  # noqa: BLE001 - torch raises RuntimeError, EOFError, ... for a damaged file
        raise UnreadableCheckpointError(f"{path} is not a readable checkpoint (truncated or damaged: "
                                        f"{type(e).__name__})") from None
    if not isinstance(saved, dict):
        raise CheckpointError(f"{path} is not an rsl_rl checkpoint (a {type(saved).__name__}, not a dict)")
    return saved


def atomic_save(obj, path: str | Path) -> None:
    """torch.save through a temporary file: a killed process never leaves a half-written checkpoint."""
    tmp = f"{path}.tmp{os.getpid()}"
    torch.save(obj, tmp)
    os.replace(tmp, path)


def checkpoints(run_dir: str | Path) -> list[Path]:
    """The run's ``model_<iter>.pt`` files, newest iteration first."""
    files = [f for f in glob.glob(os.path.join(str(run_dir), "model_*.pt")) if CKPT_RE.search(f)]
    return [Path(f) for f in sorted(files, key=lambda f: -int(CKPT_RE.search(f).group(1)))]


def config_beside(checkpoint: str | Path) -> Path | None:
    """The config a checkpoint was trained with: ``<name>.yaml`` beside a shipped policy (tools/ship_policy.py)
    or its run's ``config.yaml``; None if neither is there."""
    from standup.run_dir import RUN_CONFIG

    path = Path(checkpoint)
    return next((c for c in (path.with_suffix(".yaml"), path.parent / RUN_CONFIG) if c.exists()), None)


def latest_checkpoint(run_dir: str | Path) -> Path:
    files = checkpoints(run_dir)
    if not files:
        raise FileNotFoundError(f"no checkpoint model_<iter>.pt in {run_dir}")
    return files[0]


def latest_readable_checkpoint(run_dir: str | Path) -> Path:
    """The newest checkpoint that loads; truncated newer ones are skipped with a printed note.
    A file that is not weights-only is refused, never skipped past."""
    skipped = []
    for path in checkpoints(run_dir):
        try:
            load_checkpoint(path)
        except UnreadableCheckpointError as e:
            print(f"[standup] skipping {path}: {e}", flush=True)
            skipped.append(path.name)
            continue
        return path
    raise FileNotFoundError(f"no readable checkpoint model_<iter>.pt in {run_dir}"
                            + (f" (unreadable: {', '.join(skipped)})" if skipped else ""))


def remove_stale_temporaries(run_dir: str | Path) -> list[Path]:
    """Delete ``model_<iter>.pt.tmp<pid>`` left by a write that was killed; returns what was removed."""
    stale = [Path(f) for f in glob.glob(os.path.join(str(run_dir), "model_*.pt.tmp*"))]
    for f in stale:
        f.unlink()
        print(f"[standup] removed {f} (a checkpoint write that was killed)", flush=True)
    return stale


def widen_actor_history(actor: dict, inputs: int) -> dict:
    """An actor state dict trained on a d-element observation, for an actor that takes ``inputs`` = H x d (the
    same observation with a history of H steps, newest first: ``ObservationGroupCfg.history``). The normaliser's
    statistics repeat for every step and the first layer reads the newest step only (zero weights on the older
    ones), so the widened actor starts with the same actions; the fine-tune learns to use the history. An actor
    of ``inputs`` already is returned as it is."""
    mean = actor.get("obs_normalizer._mean")
    weight = actor.get("mlp.0.weight")
    if mean is None or weight is None:
        raise ValueError("widen_actor_history: expected an rsl_rl MLP actor (obs_normalizer._mean, mlp.0.weight)")
    d = int(mean.shape[-1])
    if inputs == d:
        return actor
    if inputs % d or inputs < d:
        raise ValueError(f"the checkpoint's actor takes {d} observation elements, this task's {inputs}: not a "
                         f"history of whole steps of it (train the task from scratch: init_checkpoint=null)")
    h = inputs // d
    out = dict(actor)
    for k in ("obs_normalizer._mean", "obs_normalizer._var", "obs_normalizer._std"):
        if k in out:
            out[k] = out[k].repeat(*([1] * (out[k].ndim - 1)), h)
    out["mlp.0.weight"] = torch.cat([weight, weight.new_zeros(weight.shape[0], (h - 1) * d)], dim=1)
    return out
