"""Success against wall-clock: each checkpoint of one or more trainings played like tools/play.py (1000 noisy worlds
and one noise-free world on the stage's own floor), timed by the training log (process start, compilation and
resumes included), as a table, a plot and the time to standing (logic: standup/jobs/success_curve.py).

  python tools/success_curve.py logs/study/default_seed1/g1_hard logs/study/default_seed1/g1_soft \\
      logs/study/fast_ssc_8k_sf_seed1/g1_hard logs/study/fast_ssc_8k_sf_seed1/g1_soft --out logs/curve
  python tools/success_curve.py <run>/g1_hard <run>/g1_soft --iterations g1_hard:300 last --deadline 500
  python tools/success_curve.py <run>/g1_hard --num-envs 2 --steps 10 --device cpu --out /tmp/c   # a smoke run
  python tools/success_curve.py --from-json old/success_curve.json new/success_curve.json --out both  # one table

Stage folders that share a parent are one pipeline, chained in the order given (the soft stage's clock starts
where the hard stage's ended). Each point is saved to <out>/success_curve.json as it is played: the same command
after a kill continues; <out>/success_curve.md and .png are written at the end.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("stages", type=Path, nargs="*", help="stage folders (model_<iteration>.pt, config.yaml, the log)")
    p.add_argument("--from-json", type=Path, nargs="+", default=None, metavar="JSON",
                   help="play nothing: one table and plot from these success_curve.json files (runs of other calls)")
    p.add_argument("--iterations", nargs="+", default=None, metavar="IT",
                   help="the iterations to play: IT or last (each stage's newest) in every stage, STAGE:IT or "
                        "STAGE:last in the stages of that folder name (g1_hard:300); default: every checkpoint")
    p.add_argument("--num-envs", type=int, default=1000, help="noisy worlds a point (default 1000)")
    p.add_argument("--floor", default=None, help="play every stage on this floor preset (default: its own)")
    p.add_argument("--steps", type=int, default=None, help="policy steps a rollout (default: the whole episode)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--device", default="auto")
    p.add_argument("--deadline", type=float, default=None, metavar="S",
                   help="start no point after this many seconds of this process (the rest: the same command again)")
    p.add_argument("--expected", action="store_true",
                   help="play the expected clipped action E[clip(mu + sigma eps)] (play.py expected=true), not the mean")
    p.add_argument("--out", type=Path, default=Path("logs/success_curve"))
    a = p.parse_args(argv)
    for spec in a.iterations or []:
        it = spec.rpartition(":")[2]
        if it != "last" and not it.isdigit():
            p.error(f"--iterations takes iteration numbers or 'last', each optionally after '<stage>:', got {spec!r}")
    if a.num_envs < 1:
        p.error("--num-envs must be >= 1")
    if bool(a.stages) == bool(a.from_json):
        p.error("give stage folders to play, or --from-json files to tabulate, not both" if a.stages
                else "give stage folders to play (or --from-json files to tabulate)")
    missing = [str(s) for s in a.stages + (a.from_json or []) if not (s.is_file() if a.from_json else s.is_dir())]
    if missing:
        p.error(f"not a {'file' if a.from_json else 'folder'}: {', '.join(missing)}")

    from standup.jobs import success_curve as C
    from standup.jobs.partial import write_json_atomic

    try:
        if a.from_json:
            result = C.merge([C.read_result(f) for f in a.from_json])
        else:
            result = C.curve(a.stages, a.iterations, num_envs=a.num_envs, device=a.device, seed=a.seed,
                             floor=a.floor, steps=a.steps, out=a.out, deadline=a.deadline, expected=a.expected)
    except (FileNotFoundError, ValueError) as e:
        raise SystemExit(f"success_curve: {e}") from None
    a.out.mkdir(parents=True, exist_ok=True)
    if not a.from_json:
        write_json_atomic(a.out / C.RESULT, result)  # the finished curve replaces its partial file (same keys)
    table = C.markdown_table(result)
    (a.out / "success_curve.md").write_text(table + "\n")
    print(table)
    written = ([] if a.from_json else [a.out / C.RESULT]) + [a.out / "success_curve.md"]
    try:
        written.append(C.plot(result, a.out / "success_curve.png"))
    except ImportError as e:  # matplotlib missing on a bare GPU image: the table and json still count
        print(f"[curve] no plot ({e})")
    print("[curve] wrote " + ", ".join(str(w) for w in written))
    return 0


if __name__ == "__main__":
    sys.exit(main())
