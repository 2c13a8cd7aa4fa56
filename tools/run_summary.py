"""Print a training run's progress as a table, from its TensorBoard logs (the default logger) or its
metrics.jsonl (`logger=jsonl`).

  python tools/run_summary.py logs/g1_hard [--every 25] [--keys Episode/final_pelvis_height ...]
  python tools/run_summary.py logs/g1_hard logs/g1_soft --plot curves.png   # stages one after another
  python tools/run_summary.py logs/g1_hard logs/track_hard --overlay --plot ablation.png  # runs side by side
  python tools/run_summary.py logs/study/*/g1_hard --segments   # the rate of each command of a resumed jsonl run

Rows: every N-th iteration and the last one; columns: mean reward and episode length, the final
pelvis height of finished episodes, the standing-reward terms and the termination rates.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from standup.eval import training_log  # noqa: E402

DEFAULT_KEYS = (
    "Train/mean_reward",
    "Train/mean_episode_length",
    "Episode/final_pelvis_height",
    "Episode_Reward/stand_height",
    "Episode_Reward/upright",
    "Episode_Reward/pose",
    "Episode_Termination/pelvis_height",
    "Policy/mean_std",
    "Perf/total_fps",
)


def read_metrics(path: Path, raw: bool = False) -> list[dict]:
    """``standup.eval.training_log.read_metrics``, its errors as this tool's exit message."""
    try:
        return training_log.read_metrics(path, raw=raw)
    except training_log.TrainingLogError as e:
        raise SystemExit(f"run_summary: {e}") from None


def segments(rows: list[dict]) -> list[dict]:
    """Split raw jsonl rows at each resume (an iteration not above the one before it: the command that
    continued a run) and give each command's iterations and its median rate, its first iteration left out
    (kernel compilation, graph capture): rsl_rl's policy steps/s and the seconds of collection + update."""
    parts: list[list[dict]] = []
    for r in rows:
        it = r.get("iteration")
        if not parts or (it is not None and parts[-1][-1].get("iteration") is not None and it <= parts[-1][-1]["iteration"]):
            parts.append([])
        parts[-1].append(r)
    out = []
    for rs in parts:
        steady = rs[1:]
        fps = [r["Perf/total_fps"] for r in steady if "Perf/total_fps" in r]
        sec = [r["Perf/collection_time"] + r["Perf/learning_time"] for r in steady
               if "Perf/collection_time" in r and "Perf/learning_time" in r]
        out.append({"first": rs[0].get("iteration"), "last": rs[-1].get("iteration"),
                    "fps": statistics.median(fps) if fps else None, "s_per_iter": statistics.median(sec) if sec else None})
    return out


def segments_table(segs: list[dict]) -> str:
    out = ["| command | iterations | median policy steps/s | median s per iteration |", "|---:|---|---:|---:|"]
    for n, s in enumerate(segs, 1):
        fps = "-" if s["fps"] is None else f"{s['fps']:,.0f}"
        sec = "-" if s["s_per_iter"] is None else f"{s['s_per_iter']:.3f}"
        out.append(f"| {n} | {s['first']}-{s['last']} | {fps} | {sec} |")
    return "\n".join(out)


def table(rows: list[dict], keys, every: int) -> str:
    keep = [r for i, r in enumerate(rows) if i % every == 0 or i == len(rows) - 1]
    short = [k.split("/", 1)[-1][:14] for k in keys]
    out = ["| iter | " + " | ".join(short) + " |", "|---" * (len(keys) + 1) + "|"]
    for r in keep:
        cells = []
        for k in keys:
            v = r.get(k)
            cells.append("-" if v is None else f"{v:.4g}")
        out.append(f"| {r.get('iteration', '?')} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def x_axes(runs: list[tuple[str, list[dict]]], overlay: bool) -> list[list[int]]:
    """Each run's iterations on the plot's x axis: one after another (stages of one training), or
    all from their own iteration numbers (``overlay``: an ablation beside its baseline, seeds)."""
    axes, offset = [], 0
    for _, rows in runs:
        its = [offset + r.get("iteration", i) for i, r in enumerate(rows)]
        axes.append(its)
        if not overlay:
            offset = its[-1] + 1
    return axes


def plot(runs: list[tuple[str, list[dict]]], keys, path: Path, overlay: bool = False) -> None:
    """One panel per key against the iteration (see ``x_axes``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(keys), 1, figsize=(8, 1.9 * len(keys)), sharex=True, squeeze=False)
    for (name, rows), its in zip(runs, x_axes(runs, overlay)):
        for ax, k in zip(axes[:, 0], keys):
            pts = [(x, r[k]) for x, r in zip(its, rows) if k in r]
            if pts:
                ax.plot(*zip(*pts), label=name, lw=1.2)
    for ax, k in zip(axes[:, 0], keys):
        ax.set_ylabel(k.split("/", 1)[-1], fontsize=8)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("PPO iteration" + ("" if overlay else " (stages one after another)"))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_names(paths: list[Path]) -> list[str]:
    """Each run's folder name, with as many parent folders as it takes to tell the runs apart
    (two seeds' ``.../seed1/g1_hard`` and ``.../seed2/g1_hard`` -> ``seed1/g1_hard``, ``seed2/g1_hard``)."""
    parts = [(p if p.is_dir() else p.parent).resolve().parts for p in paths]
    for k in range(1, max(len(q) for q in parts) + 1):
        names = ["/".join(q[-k:]) for q in parts]
        if len(set(names)) == len(names):
            return names
    return names  # the same folder given twice: the same name


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("runs", type=Path, nargs="+", help="run folders (TensorBoard events or metrics.jsonl), or a metrics.jsonl")
    p.add_argument("--every", type=int, default=25)
    p.add_argument("--keys", nargs="+", default=list(DEFAULT_KEYS))
    p.add_argument("--plot", type=Path, help="also write the curves of --keys to this image")
    p.add_argument("--overlay", action="store_true",
                   help="plot the runs on one iteration axis (compare runs) instead of one after another (stages)")
    p.add_argument("--segments", action="store_true",
                   help="instead of the table: each command of a resumed run (jsonl) with its median rate")
    a = p.parse_args(argv)
    if a.every < 1:
        raise SystemExit("run_summary: --every must be >= 1")
    if a.overlay and not a.plot:
        raise SystemExit("run_summary: --overlay only changes the plot; add --plot <file.png>")
    if a.segments:
        for name, path in zip(run_names(a.runs), a.runs):
            print(f"\n{name}\n" + segments_table(segments(read_metrics(path, raw=True))))
        return 0
    runs = list(zip(run_names(a.runs), (read_metrics(r) for r in a.runs)))
    for name, rows in runs:
        if len(runs) > 1:
            print(f"\n{name}")
        print(table(rows, a.keys, a.every))
        fps = [r["Perf/total_fps"] for r in rows if "Perf/total_fps" in r]
        if fps:
            print(f"{len(rows)} iterations, mean {sum(fps) / len(fps):,.0f} policy steps/s")
    if a.plot:
        plot(runs, a.keys, a.plot, overlay=a.overlay)
        print(f"wrote {a.plot}")


if __name__ == "__main__":
    sys.exit(main())
