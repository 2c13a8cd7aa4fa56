"""Robustness table: success of stand-up policies over a grid of floors, headings, pushes, masses and latencies
(logic: standup/jobs/robustness.py).

  python tools/robustness.py                                             # the shipped g1_soft_default, 1000 worlds a cell
  python tools/robustness.py --policy paper=policies/g1_soft_default.pt --policy robust=logs/g1_robust/<run>
  python tools/robustness.py --num-envs 2 --cells nominal "random yaw" --steps 5 --device cpu   # a smoke run
  python tools/robustness.py --policy paper=policies/g1_soft_default.pt --sim2sim   # + plain MuJoCo on 3 floors
  python tools/robustness.py --policy paper=policies/g1_soft_default.pt --sim2sim \
      --grid-from policies/results/robustness_g1_soft_default_h100.json   # the GPU's grid + sim-to-sim here

Each cell is saved to <out>/robustness.partial.json as it is done: the same command after a kill (a time limit)
continues with the cells not yet done; with other settings it stops and names them.
"""

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main(argv=None) -> int:
    from standup.jobs import robustness as R

    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", action="append", default=[], metavar="LABEL=CHECKPOINT",
                   help="a policy (run folder, model_<iter>.pt or policies/<name>.pt); repeat for several")
    p.add_argument("--num-envs", type=int, default=1000, help="worlds per cell (default 1000)")
    p.add_argument("--cells", nargs="*", default=None, help="cell names to run (default: all; see --list)")
    p.add_argument("--list", action="store_true", help="list the cells and exit")
    p.add_argument("--push-speed", type=float, default=0.5, help="push size [m/s] of the push cell")
    p.add_argument("--push-phase", type=float, default=0.4, help="when the push comes, as a phase of the motion")
    p.add_argument("--steps", type=int, default=None, help="policy steps per rollout (default: the whole episode)")
    p.add_argument("--no-obs-noise", action="store_true", help="drop the policies' sensor noise")
    p.add_argument("--device", default="auto")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--sim2sim", action="store_true",
                   help="also export each policy and roll it out once in plain MuJoCo on the floors of time constant "
                        "--sim2sim-timeconsts (needs the export extra)")
    p.add_argument("--sim2sim-timeconsts", type=float, nargs="+", default=None, metavar="S",
                   help="floor time constants [s] for --sim2sim (default 0.02 0.1 0.2)")
    p.add_argument("--grid-from", metavar="JSON", nargs="+", default=None,
                   help="take the grid from robustness.json files written before (e.g. on a GPU) instead of "
                        "evaluating it; --policy labels as in those files (with --sim2sim: plain MuJoCo runs here)")
    p.add_argument("--out", default="logs/robustness", help="folder for robustness.md, .json and the heat map")
    a = p.parse_args(argv)

    cells = R.default_cells(a.push_speed)
    if a.list:
        print("\n".join(c.name for c in cells))
        return 0
    if a.cells:
        known = {c.name: c for c in cells}
        missing = [c for c in a.cells if c not in known]
        if missing:
            p.error(f"unknown cell(s) {missing}; --list shows them")
        cells = [known[c] for c in a.cells]
    policies = {}
    for spec in a.policy or ["g1_soft_default=policies/g1_soft_default.pt"]:
        label, sep, path = spec.partition("=")
        if not sep:
            label, path = Path(spec).stem, spec
        policies[label] = path
    if a.grid_from and a.cells:
        p.error("--cells with --grid-from: the grid is read whole from the file")
    progress = Path(a.out) / "robustness.partial.json"  # each cell as it is done: a killed run continues there
    if a.grid_from:
        try:
            results = R.load_results(a.grid_from, list(policies))
        except (OSError, ValueError) as e:
            p.error(str(e))
    else:
        try:
            results = R.evaluate(policies, cells, num_envs=a.num_envs, device=a.device, steps=a.steps,
                                 push_phase=a.push_phase, seed=a.seed, obs_noise=not a.no_obs_noise, progress=progress)
        except ValueError as e:
            if not str(e).startswith(str(progress)):
                raise
            p.error(str(e))
    print(R.markdown_table(results))
    s2s = None
    if a.sim2sim or a.sim2sim_timeconsts:
        s2s = R.sim2sim_softness(policies, a.out, a.sim2sim_timeconsts or R.SIM2SIM_TIMECONSTS)
        print(R.sim2sim_table(s2s))
    print("[robustness] wrote " + ", ".join(str(x) for x in R.write_outputs(results, a.out, s2s)))
    if progress.is_file() and R.progress_within(progress, results):
        progress.unlink()  # every cell it held is in robustness.json now
    return 0


if __name__ == "__main__":
    sys.exit(main())
