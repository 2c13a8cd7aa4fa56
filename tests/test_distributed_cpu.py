"""torchrun with 2 CPU ranks on gloo: both ranks step, parameters stay identical, only rank 0 writes."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("sync_free,port", [(False, 29533), (True, 29535)])
def test_torchrun_two_cpu_ranks(tmp_path, sync_free, port):
    """(sync_free: SyncFreePPO, whose ranks all-reduce the KL and each compute the same learning rate.)"""
    run = tmp_path / "ddp"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", f"--master_port={port}",
           str(ROOT / "tools" / "train.py"), "device=cpu", "logger=jsonl", "agent.num_envs=3",
           "agent.num_steps_per_env=6", "agent.max_iterations=2", "agent.save_interval=1", f"checkpoint_dir={run}",
           f"agent.sync_free_update={str(sync_free).lower()}"]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=900, env=dict(os.environ, OMP_NUM_THREADS="1"))
    out = p.stdout + p.stderr
    assert p.returncode == 0, out[-4000:]
    for r in (0, 1):
        assert f"rank {r}/2: trained 2 iterations" in out
    # the number only: the two ranks share one pipe, so rank 0's console block can follow rank 1's line unbroken
    sums = dict(re.findall(r"rank (\d)/2: actor parameter checksum ([-+]?\d\.\d{12}e[-+]\d+)", out))
    assert set(sums) == {"0", "1"} and sums["0"] == sums["1"], sums
    assert "rank 1/2: stepping its own worlds; rank 0 logs and writes checkpoints" in out
    # one writer: one config, one metrics row per iteration, the two checkpoints
    assert sorted(f.name for f in run.glob("model_*.pt")) == ["model_0.pt", "model_1.pt"]
    assert len((run / "metrics.jsonl").read_text().splitlines()) == 2
    a = torch.load(run / "model_0.pt", weights_only=False)["actor_state_dict"]
    b = torch.load(run / "model_1.pt", weights_only=False)["actor_state_dict"]
    assert any(not torch.equal(a[k], b[k]) for k in a if "mlp" in k)  # an update really happened


NAN_ON_ONE_RANK = '''
import os, torch
from tensordict import TensorDict
from standup.config import AgentCfg
from standup.jobs.training import StandUpRunner, rsl_rl_cfg

class Env:  # 3 observations, 2 actions; rank 1's world 1 gets a NaN reward at step 7 (iteration 1)
    def __init__(self, n=4):
        self.num_envs, self.num_actions, self.max_episode_length = n, 2, 50
        self.episode_length_buf = torch.zeros(n, dtype=torch.long)
        self.device, self.cfg, self.steps = "cpu", {}, 0
    def get_observations(self):
        return TensorDict({"policy": torch.randn(self.num_envs, 3)}, batch_size=[self.num_envs])
    def step(self, actions):
        self.steps += 1
        reward = torch.ones(self.num_envs)
        if self.steps == 7 and os.environ["RANK"] == "1":
            reward[1] = float("nan")
        return self.get_observations(), reward, torch.zeros(self.num_envs, dtype=torch.long), {}

agent = AgentCfg(num_envs=4, num_steps_per_env=4, hidden_dims=[8], num_mini_batches=2)
runner = StandUpRunner(Env(), rsl_rl_cfg(agent, logger="jsonl"), log_dir=None, device="cpu")
try:
    runner.learn(num_learning_iterations=5)
except RuntimeError as err:
    print(f"rank {os.environ['RANK']} stopped: {err}", flush=True)
    torch.distributed.destroy_process_group()
'''


def test_a_nan_on_one_rank_stops_every_rank_at_the_same_iteration_naming_it(tmp_path):
    """The per-iteration finiteness flags are summed over ranks: rank 0, whose own worlds stay finite, stops
    with rank 1 and names rank 1's cause (not a NaN policy std one iteration later, or a hang)."""
    script = tmp_path / "nan_one_rank.py"
    script.write_text(NAN_ON_ONE_RANK)
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc_per_node=2", "--master_port=29534", str(script)]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, OMP_NUM_THREADS="1", PYTHONPATH=str(ROOT)))
    out = p.stdout + p.stderr
    assert p.returncode == 0, out[-4000:]
    for r in (0, 1):
        assert (f"rank {r} stopped: training stopped at iteration 1: non-finite rewards from the env in the rollout "
                "on 1 of 2 ranks (NaN/inf); the last finite iteration was 0") in out, out[-4000:]
