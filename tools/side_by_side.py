"""Run several trainings side by side on one GPU from one command, and print their aggregate throughput.

One 4096-world training leaves much of a GPU idle (its Python loop launches kernels; the card waits); K
processes on the same card fill those gaps. Each run is a plain ``tools/train.py`` with its own overrides,
its own folder and its own log; nothing is shared but the card.

  python tools/side_by_side.py "task=g1_hard seed=1" "task=g1_hard seed=2"            # two seeds
  python tools/side_by_side.py --seeds 1 2 3 4 -- task=g1_hard agent.max_iterations=50  # K = 4, same overrides
  python tools/side_by_side.py --out logs/sbs/k2 --seeds 1 2 -- task=g1_hard device=cpu agent.num_envs=2 agent.max_iterations=1

Every run writes to ``<out>/<k>_<overrides>`` (``checkpoint_dir=``; resumable with ``resume=`` like any run)
and its console to ``train.log`` there. The table: each run's iterations, samples, seconds and samples/s
(from train.py's closing line) and the aggregate samples/s = all samples / wall-clock of the whole command.
Exit status: 0 if every run succeeded, else 1 (failed runs are named with their log).

``--mps auto`` (the default) runs the trainings under CUDA MPS where ``nvidia-cuda-mps-control`` is on PATH
and no run is on the CPU (``standup/jobs/mps.py``: the kernels of the K processes then share the card
instead of taking turns; four 4096-world trainings on one H200: 2.01x one alone with MPS, 1.31x without).
``--mps on`` requires it, ``--mps off`` never uses it. A daemon the tool started is stopped at the end.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
from standup.jobs.mps import MODES, mps_daemon  # noqa: E402
TRAINED = re.compile(r"trained (\d+) iterations, (\d+) policy steps in ([\d.]+) s")


@dataclass
class Run:
    name: str
    overrides: list[str]
    folder: Path
    proc: subprocess.Popen | None = None
    rc: int | None = None


def slug(overrides: list[str]) -> str:
    s = "_".join(o.split(".")[-1] for o in overrides) or "run"
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", s)[:60]  # no '=': the folder is passed back as an override


def plan(specs: list[list[str]], out: Path) -> list[Run]:
    """One Run per override list, named by the overrides that tell it from the others; a run with its own
    checkpoint_dir=/resume= keeps it."""
    common = set.intersection(*(set(ov) for ov in specs)) if len(specs) > 1 else set()
    runs = []
    for k, ov in enumerate(specs):
        name = f"{k}_{slug([o for o in ov if o not in common])}"
        own = next((o.split("=", 1)[1] for o in ov if o.startswith(("checkpoint_dir=", "resume="))), None)
        folder = Path(own) if own else out / name
        extra = [] if own else [f"checkpoint_dir={folder}"]
        runs.append(Run(name, [*ov, *extra], folder))
    return runs


def parse_trained(log: str) -> tuple[int, int, float] | None:
    """(iterations, policy steps, seconds) from train.py's closing line, or None."""
    m = TRAINED.findall(log)
    return (int(m[-1][0]), int(m[-1][1]), float(m[-1][2])) if m else None


def launch(runs: list[Run], stagger: float) -> None:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    for i, r in enumerate(runs):
        if i and stagger > 0:
            time.sleep(stagger)  # the first run compiles the Warp kernels into the shared cache
        r.folder.mkdir(parents=True, exist_ok=True)
        log = open(r.folder / "train.log", "a")
        r.proc = subprocess.Popen([sys.executable, str(ROOT / "tools" / "train.py"), *r.overrides],
                                  cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT)


def table(runs: list[Run], wall: float) -> str:
    rows = ["| run | rc | iterations | samples | train s | samples/s |", "|---|---:|---:|---:|---:|---:|"]
    total = 0
    for r in runs:
        t = parse_trained((r.folder / "train.log").read_text(errors="replace"))
        it, steps, sec = t if t else (0, 0, float("nan"))
        total += steps
        rate = f"{steps / sec:,.0f}" if t and sec > 0 else "-"
        rows.append(f"| {r.name} | {r.rc} | {it} | {steps:,} | {sec:.1f} | {rate} |")
    rows.append(f"| **all {len(runs)}** | | | {total:,} | {wall:.1f} (wall) | **{total / max(wall, 1e-9):,.0f}** |")
    return "\n".join(rows)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", nargs="*", help="one quoted string of train.py overrides per run")
    p.add_argument("--seeds", type=int, nargs="+", help="one run per seed, each with the overrides after --")
    p.add_argument("--out", type=Path, default=None, help="parent folder of the runs (default logs/side_by_side/<time>)")
    p.add_argument("--stagger", type=float, default=5.0, help="seconds between starts (default 5)")
    p.add_argument("--mps", choices=MODES, default="auto",
                   help="CUDA MPS for the runs: auto (where available and no run is on the CPU), on, off")
    a, rest = p.parse_known_args(argv)
    if rest and rest[0] == "--":
        rest = rest[1:]
    if a.seeds:
        specs = [[*a.runs, *rest, f"seed={s}"] for s in a.seeds]
    else:
        specs = [r.split() for r in a.runs] + ([rest] if rest else [])
    if not specs:
        p.error("give one quoted override string per run, or --seeds S1 S2 ... -- <overrides>")
    out = a.out or ROOT / "logs" / "side_by_side" / time.strftime("%Y-%m-%d_%H-%M-%S")
    runs = plan(specs, out)
    clash = {str(r.folder) for r in runs}
    if len(clash) != len(runs):
        p.error("two runs would share one folder; give each its own checkpoint_dir=")
    on_cpu = any(o in ("device=cpu", "+device=cpu") for r in runs for o in r.overrides)
    mode = "off" if a.mps == "auto" and on_cpu else a.mps
    try:
        with mps_daemon(mode) as shared:
            print(f"[side_by_side] {len(runs)} runs, CUDA MPS {'on' if shared else 'off'}", flush=True)
            t0 = time.time()
            launch(runs, a.stagger)
            for r in runs:
                r.rc = r.proc.wait()
            wall = time.time() - t0
    except RuntimeError as e:
        p.error(str(e))
    print(table(runs, wall))
    bad = [r for r in runs if r.rc != 0]
    for r in bad:
        print(f"[side_by_side] {r.name} failed (rc {r.rc}): see {r.folder / 'train.log'}", file=sys.stderr)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
