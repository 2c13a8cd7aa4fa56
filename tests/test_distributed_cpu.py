"""torchrun with 2 CPU ranks on gloo: both ranks step, parameters stay identical, only rank 0 writes."""

import os
import re
import subprocess
import sys
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parent.parent


def test_torchrun_two_cpu_ranks(tmp_path):
    run = tmp_path / "ddp"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--master_port=29533",
           str(ROOT / "tools" / "train.py"), "device=cpu", "logger=jsonl", "agent.num_envs=3",
           "agent.num_steps_per_env=6", "agent.max_iterations=2", "agent.save_interval=1", f"checkpoint_dir={run}"]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900, env=dict(os.environ, OMP_NUM_THREADS="1"))
    out = p.stdout + p.stderr
    assert p.returncode == 0, out[-4000:]
    for r in (0, 1):
        assert f"rank {r}/2: trained 2 iterations" in out
    sums = dict(re.findall(r"rank (\d)/2: actor parameter checksum (\S+)", out))
    assert set(sums) == {"0", "1"} and sums["0"] == sums["1"], sums
    assert "rank 1/2: stepping its own worlds; rank 0 logs and writes checkpoints" in out
    # one writer: one config, one metrics row per iteration, the two checkpoints
    assert sorted(f.name for f in run.glob("model_*.pt")) == ["model_0.pt", "model_1.pt"]
    assert len((run / "metrics.jsonl").read_text().splitlines()) == 2
    a = torch.load(run / "model_0.pt", weights_only=False)["actor_state_dict"]
    b = torch.load(run / "model_1.pt", weights_only=False)["actor_state_dict"]
    assert any(not torch.equal(a[k], b[k]) for k in a if "mlp" in k)  # an update really happened
