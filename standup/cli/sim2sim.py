"""Sim-to-sim: run an exported policy (standup-export) in plain CPU MuJoCo, float64, no Warp, no torch.

  standup-sim2sim                                        # shipped g1_soft policy, its training (soft) floor
  standup-sim2sim policies/exported/g1_hard_default --floor soft
  standup-sim2sim <export dir> --solref 0.05 1 --solimp 0 0.95 0.02   # a custom floor
  standup-sim2sim <export dir> --viewer                  # MuJoCo's interactive viewer, real time
  standup-sim2sim <export dir> --out out/ --no-video     # headless: metrics.json, plots, snapshots, mp4

Reset as in evaluation (reference frame 0, no noise); the observation is rebuilt from policy.json's layout.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path


def parse(argv):
    p = argparse.ArgumentParser(prog="standup-sim2sim", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("policy", nargs="?", default=None,
                   help="an export folder (policy.json + policy.onnx); default: the shipped g1_soft_default")
    p.add_argument("--floor", default=None, help="hard | soft (default: the floor the policy was trained on)")
    p.add_argument("--solref", type=float, nargs=2, default=None, help="custom floor: timeconst dampratio")
    p.add_argument("--solimp", type=float, nargs="+", default=None, help="custom floor: dmin dmax width [mid power]")
    p.add_argument("--motion", default=None, help="another reference motion (name or .csv/.npz) than the trained one")
    p.add_argument("--latency", type=int, default=0, metavar="K",
                   help="the PD targets reach the motors K policy steps late (reference and residual alike, as "
                        "the training env's action_latency term)")
    p.add_argument("--steps", type=int, default=None, help="policy steps (default: the whole episode)")
    p.add_argument("--viewer", action="store_true", help="MuJoCo's interactive viewer in real time (loops until closed)")
    p.add_argument("--out", type=Path, default=None, help="headless output folder (default: logs/sim2sim/<policy>_<floor>_<time>)")
    p.add_argument("--no-video", dest="video", action="store_false", help="no mp4")
    p.add_argument("--snapshots", type=int, default=6, help="frames in the snapshot strip (0: none)")
    p.add_argument("--no-plots", dest="plots", action="store_false", help="no plots")
    return p.parse_args(argv)


def floor_cfg(spec: dict, name: str | None, solref, solimp):
    from standup.sim import floor as F

    base = F.preset(name) if name else F.FloorCfg(**spec["task"]["floor"])
    if solref is None and solimp is None:
        return base
    return F.FloorCfg(name="custom", solref=list(solref or base.solref), solimp=list(solimp or base.solimp),
                      friction=list(base.friction), priority=base.priority)


def view(sim, steps):
    """Play in MuJoCo's passive viewer at real time, from the start again after each episode."""
    import mujoco.viewer

    with mujoco.viewer.launch_passive(sim.model, sim.data) as v:
        while v.is_running():
            obs = sim.reset()
            for _ in range(sim.max_steps if steps is None else steps):
                t0 = time.perf_counter()
                with v.lock():
                    obs = sim.step(sim.policy(obs))
                v.sync()
                if not v.is_running():
                    return
                time.sleep(max(0.0, sim.dt - (time.perf_counter() - t0)))


def main(argv=None):
    a = parse(sys.argv[1:] if argv is None else argv)
    from standup.deploy import sim2sim as S
    from standup.deploy.spec import load_spec
    from standup.paths import EXPORTED

    policy = Path(a.policy) if a.policy else EXPORTED / "g1_soft_default"
    if policy.suffix == ".pt" and policy.is_file():
        raise SystemExit(f"standup-sim2sim: {policy} is a checkpoint; export it first: standup-export {policy} --out <dir>")
    try:
        spec = load_spec(policy)
        sim = S.load(policy, floor=floor_cfg(spec, a.floor, a.solref, a.solimp), motion=a.motion, latency=a.latency)
    except (FileNotFoundError, ValueError, KeyError) as e:
        raise SystemExit(f"standup-sim2sim: {e}") from None
    label = f"{spec['task']['name']}@{sim.floor.name}+sim2sim"
    late = f"latency={sim.latency} " if sim.latency else ""
    print(f"[sim2sim] {policy} task={spec['task']['name']} floor={sim.floor.name} motion={sim.motion_path.name} "
          f"{late}steps={a.steps or sim.max_steps} of {sim.dt * 1000:.0f} ms (plain MuJoCo {sim.model.opt.timestep * 1000:.0f} ms "
          f"x {sim.frame_skip})", flush=True)
    if a.viewer:
        view(sim, a.steps)
        return 0
    from standup.eval.outputs import write_outputs

    t0 = time.time()
    r = S.rollout(sim, a.steps, label=label)
    out = a.out or Path("logs") / "sim2sim" / f"{policy.name}_{sim.floor.name}_{time.strftime('%Y%m%d_%H%M%S')}"
    met, written = write_outputs(sim.model, r, out, video=a.video, snapshots=a.snapshots, plots=a.plots)
    print(f"[sim2sim] {r.num_steps - 1} steps in {time.time() - t0:.1f} s")
    print(json.dumps({"metrics": met.get("metrics"), "summary": met.get("summary")}, indent=1, default=str))
    print("[sim2sim] wrote " + ", ".join(str(p) for p in written), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
