"""The body of tools/success_curve.py: how a training's success grows with its wall-clock.

Each point is one checkpoint of a stage, played as ``tools/play.py`` plays it, on the floor the stage trained on:
``num_envs`` worlds with the strongest training reset noise (``noise=train``: the success rate and its Wilson 95 %
interval) and one world without noise, with the mean action (the final pelvis height and uprightness). Its x values
come from the stage's training log (``standup.eval.training_log``): the process wall-clock from the start of the
pipeline's first training process (start-up, kernel compilation and resumes included; the plays between stages
not), the training loop's own seconds, and the samples. Stages of one pipeline (the folders given that share a
parent, e.g. ``logs/study/<cell>_seed1/g1_hard`` and ``.../g1_soft``) are chained in the order given. A point
*stands* where it meets every ``StandingTargets`` value; the pipeline's time to standing is its last stage's
first point that stands.

Each point is written to ``<out>/success_curve.json`` as soon as it is played; the same command again (after a
kill or a ``deadline``) plays only the points not there yet, and one with other settings is an error that names
them.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

from standup.checkpoint import CKPT_RE, checkpoints
from standup.eval import training_log as L
from standup.jobs.partial import load_partial, save_partial

RESULT = "success_curve.json"
POINT_KEYS = ("settings", "points")  # the file's keys: what the points depend on, the points played


@dataclass(frozen=True)
class StandingTargets:
    """What a standing policy meets (the speed and human-demonstration issues' targets)."""

    height_tol_m: float = 0.02  # deterministic final pelvis height within this of the motion's standing height
    min_uprightness: float = 0.98  # deterministic final uprightness
    min_success: float = 0.99  # share of the noisy worlds that stand (tools/play.py noise=train)


def stage_checkpoints(stage: Path, iterations=None) -> list[tuple[int, Path]]:
    """(iteration, file) of the stage's checkpoints, ascending: all of them (``iterations`` None), or those that
    ``iterations`` names for this stage: ``IT`` or ``last`` (its newest) for every stage, ``<stage>:IT`` or
    ``<stage>:last`` for the stages of that folder name only (``g1_hard:300``). A named iteration without a
    checkpoint is an error that lists the ones there."""
    have = {int(CKPT_RE.search(str(f)).group(1)): Path(f) for f in checkpoints(stage)}
    if not have:
        raise FileNotFoundError(f"{stage}: no model_<iteration>.pt checkpoints")
    if iterations is None:
        return sorted(have.items())
    mine = []
    for spec in map(str, iterations):
        name, _, it = spec.rpartition(":")
        if name in ("", stage.name):
            mine.append(max(have) if it == "last" else int(it))
    missing = sorted({i for i in mine if i not in have})
    if missing:
        raise FileNotFoundError(f"{stage}: no checkpoint for iteration(s) {missing}; it has {sorted(have)}")
    return [(i, have[i]) for i in sorted(set(mine))]


def samples_per_iteration(stage: Path) -> int:
    from omegaconf import OmegaConf

    cfg = stage / "config.yaml"
    if not cfg.exists():
        raise FileNotFoundError(f"{stage}: no config.yaml (the run's config: its worlds, steps and floor)")
    agent = OmegaConf.load(cfg).agent
    return int(agent.num_envs) * int(agent.num_steps_per_env)


def pipeline_timelines(stages: list[Path]) -> dict[Path, dict[int, dict]]:
    """{stage: {iteration: {"wall_s", "loop_s", "samples"}}}, each stage starting where the one before it in its
    pipeline ended (its last logged iteration). ``wall_s`` is None where a log lacks the process scalars (a run of
    an older version), in that stage and after it."""
    out: dict[Path, dict[int, dict]] = {}
    ends: dict[Path, dict] = {}  # pipeline folder -> where its last stage ended
    for stage in stages:
        try:
            raw = L.read_metrics(stage, raw=stage.joinpath("metrics.jsonl").exists())
        except L.TrainingLogError as e:
            raise FileNotFoundError(f"{stage}: no training log to time the checkpoints by ({e})") from None
        kept = L.drop_redone(raw)
        wall, loop, n = L.process_seconds(raw), L.loop_seconds(raw), samples_per_iteration(stage)
        start = ends.get(stage.parent, {"wall_s": 0.0, "loop_s": 0.0, "samples": 0})
        t, count = {}, 0
        for r in kept:
            it = int(r["iteration"])
            count += 1
            t[it] = {"wall_s": None if wall is None or start["wall_s"] is None else start["wall_s"] + wall[it],
                     "loop_s": start["loop_s"] + loop[it], "samples": start["samples"] + count * n}
        out[stage] = t
        ends[stage.parent] = t[max(t)]
    return out


def play_settings(stages: list[Path], num_envs: int, seed: int, floor, steps, device: str,
                  expected: bool = False) -> dict:
    return {"stages": [str(s) for s in stages], "num_envs": int(num_envs), "seed": int(seed), "floor": floor,
            "steps": steps, "device": device, "noise": "train", **({"actions": "expected"} if expected else {})}


class Seeded:
    """An env with the random state tools/play.py has after building it from ``seed`` (the env's build draws too):
    each rollout restores it, so every checkpoint meets the draws play.py gives it."""

    def __init__(self, make, seed: int):
        import torch

        torch.manual_seed(int(seed))
        self.env = make()
        self.cpu = torch.get_rng_state()
        self.cuda = torch.cuda.get_rng_state_all() if torch.cuda.is_initialized() else None

    def restore(self) -> None:
        import torch

        torch.set_rng_state(self.cpu)
        if self.cuda is not None:
            torch.cuda.set_rng_state_all(self.cuda)


def build_envs(ckpt: Path, num_envs: int, device: str, seed: int, floor=None):
    """(task, noisy env, one-world noise-free env) for the stage of ``ckpt``, as tools/play.py builds them."""
    from standup.envs.standup_env import StandUpEnv
    from standup.jobs.play import build_task, checkpoint_and_config, set_reset_noise
    from standup.tasks.mdp_tables import RESET_NOISE_STD_END

    _, cfg_path = checkpoint_and_config(str(ckpt))
    overrides = {"floor": floor} if floor else {}
    noisy, clean = build_task(cfg_path, overrides), build_task(cfg_path, overrides)
    set_reset_noise(noisy, RESET_NOISE_STD_END["joint"], RESET_NOISE_STD_END["velocity"], 6)
    set_reset_noise(clean, 0.0, 0.0, 1)
    return (noisy, Seeded(lambda: StandUpEnv(noisy.env, num_envs=int(num_envs), device=device), seed),
            Seeded(lambda: StandUpEnv(clean.env, num_envs=1, device=device), seed))


def play_point(ckpt: Path, task, noisy: Seeded, clean: Seeded, steps=None, expected: bool = False) -> dict:
    """The noisy worlds' success and the noise-free world's final state of one checkpoint (tools/play.py's draws:
    the seed, the env's build, the policy's build, then the rollout); ``expected``: with the expected clipped
    action (tools/play.py expected=true) instead of the mean."""
    import numpy as np
    import torch

    from standup.checkpoint import load_checkpoint
    from standup.eval.metrics import per_world_metrics, wilson_interval
    from standup.jobs.play import load_policy, rollout

    saved = load_checkpoint(ckpt)
    out = {}
    for name, seeded in (("noisy", noisy), ("deterministic", clean)):
        seeded.restore()
        with contextlib.redirect_stdout(io.StringIO()):  # rsl_rl prints the models at each build
            policy = load_policy(seeded.env, task, saved, expected=expected)
        with torch.inference_mode():  # the env's tensors from an earlier rollout are inference tensors
            r = rollout(seeded.env, policy, label=name, progress_every=0, steps=steps)
        pw = per_world_metrics(r)
        if name == "noisy":
            k, n = int(pw["success"].sum()), int(pw["success"].size)
            out[name] = {"successes": k, "worlds": n, "rate": k / n, "ci95": list(wilson_interval(k, n)),
                         "mean_final_pelvis_height_m": _finite(np.nanmean(pw["final_pelvis_height_m"]))}
        else:
            out[name] = {"final_pelvis_height_m": _finite(pw["final_pelvis_height_m"][0]),
                         "stand_height_m": float(r.stand_height),
                         "final_uprightness": _finite(pw["final_uprightness"][0])}
    return out


def _finite(x) -> float | None:
    """A float for the JSON file; None where a rollout left no value (NaN: no valid step)."""
    x = float(x)
    return x if math.isfinite(x) else None


def _fmt(v, spec: str) -> str:
    return "-" if v is None else format(v, spec)


def _mega(v):
    return None if v is None else v / 1e6


def stands(point: dict, targets: StandingTargets) -> bool:
    """Whether a point meets every target: the noise-free world's final pelvis within ``height_tol_m`` of the
    standing height and its uprightness at least ``min_uprightness``, and ``min_success`` of the noisy worlds."""
    d, s = point["deterministic"], point["noisy"]
    h, up = d["final_pelvis_height_m"], d["final_uprightness"]
    return (h is not None and up is not None and abs(h - d["stand_height_m"]) <= targets.height_tol_m
            and up >= targets.min_uprightness and s["rate"] >= targets.min_success)


def curve(stages: list[Path], iterations=None, num_envs: int = 1000, device: str = "auto", seed: int = 0, floor=None,
          steps=None, out: Path | None = None, deadline: float | None = None, targets=StandingTargets(),
          log=print, expected: bool = False) -> dict:
    """Play the checkpoints of ``stages`` (see the module docstring) and return {"settings", "targets", "points",
    "time_to_standing"}. ``deadline``: seconds of this process's age after which no new point starts."""
    from standup.profiling import process_age

    stages = [Path(s) for s in stages]
    parents = {}
    for s in stages:  # a pipeline is named by its folder: two folders of one name would mix in the table
        if parents.setdefault(s.parent.name, s.parent.resolve()) != s.parent.resolve():
            raise ValueError(f"two runs are both named {s.parent.name!r} ({parents[s.parent.name]}, "
                             f"{s.parent.resolve()}): give them in two calls (--out apart) or rename one folder")
    plan = {s: stage_checkpoints(s, iterations) for s in stages}  # every error before any work
    times = pipeline_timelines(stages)
    settings = play_settings(stages, num_envs, seed, floor, steps, device, expected)
    path = None if out is None else Path(out) / RESULT
    done = load_points(path, settings) if path is not None else {}
    points, skipped = [], []
    for stage in stages:
        envs = None
        for it, ckpt in plan[stage]:
            key = f"{ckpt}:{ckpt.stat().st_size}"
            if key in done:
                points.append(done[key])
                continue
            age = process_age()
            if deadline is not None and age is not None and age > deadline:
                skipped.append(str(ckpt))
                continue
            if envs is None:
                envs = build_envs(ckpt, num_envs, device, seed, floor)
            result = play_point(ckpt, *envs, steps=steps, expected=expected)
            t = times[stage].get(it, {"wall_s": None, "loop_s": None, "samples": None})
            p = {"pipeline": stage.parent.name, "stage": stage.name, "iteration": it, "checkpoint": key, **t,
                 "floor": envs[0].env.floor.name, **result}
            p["stands"] = stands(p, targets)
            points.append(p)
            if path is not None:
                save_points(path, settings, points)
            if log:
                s, d = p["noisy"], p["deterministic"]
                wall = "-" if p["wall_s"] is None else f"{p['wall_s']:.0f} s"
                log(f"[curve] {p['pipeline']}/{p['stage']} model_{it}: {wall}, {s['successes']}/{s['worlds']} stand "
                    f"on {p['floor']}, deterministic {_fmt(d['final_pelvis_height_m'], '.3f')} m / "
                    f"{_fmt(d['final_uprightness'], '.3f')}"
                    + (" (stands)" if p["stands"] else ""))
        del envs
    if skipped and log:
        log(f"[curve] deadline {deadline} s passed: not played {skipped}; the same command plays them")
    return {"settings": settings, "targets": asdict(targets), "points": points, "not_played": skipped,
            "time_to_standing": time_to_standing(points, stages)}


def time_to_standing(points: list[dict], stages: list[Path]) -> dict:
    """{pipeline: its last stage's first standing point (by iteration), or None}."""
    last = {}
    for s in stages:
        last[s.parent.name] = s.name
    out = {}
    for pipe, stage in last.items():
        ok = sorted((p for p in points if p["pipeline"] == pipe and p["stage"] == stage and p["stands"]),
                    key=lambda p: p["iteration"])
        out[pipe] = None if not ok else {k: ok[0][k] for k in ("stage", "iteration", "wall_s", "loop_s", "samples")}
    return out


def read_result(path: Path) -> dict:
    """A finished curve (``success_curve.json``: the tool writes it after its last point)."""
    try:
        data = json.loads(Path(path).read_text())
        data["points"], data["time_to_standing"], data["targets"]  # noqa: B018 - the keys a table needs
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise ValueError(f"{path}: not a finished curve of tools/success_curve.py ({type(e).__name__}: {e}); "
                         "a partial one becomes finished when its command is run again") from None
    return data


def merge(results: list[dict]) -> dict:
    """One table of several curves (other runs, other calls) with the same targets; a run in two of them is an
    error (which one would count?)."""
    targets = {json.dumps(r["targets"], sort_keys=True) for r in results}
    if len(targets) > 1:
        raise ValueError(f"the curves were judged by different targets: {sorted(targets)}")
    seen: dict[str, int] = {}
    for n, r in enumerate(results):
        for pipe in r["time_to_standing"]:
            if pipe in seen:
                raise ValueError(f"run {pipe!r} is in curve {seen[pipe] + 1} and curve {n + 1}: give it once")
            seen[pipe] = n
    return {"settings": [r["settings"] for r in results], "targets": results[0]["targets"],
            "points": [p for r in results for p in r["points"]],
            "not_played": [x for r in results for x in r.get("not_played", [])],
            "time_to_standing": {k: v for r in results for k, v in r["time_to_standing"].items()}}


def load_points(path: Path, settings: dict) -> dict:
    """{checkpoint key: point} of the points saved at ``path`` by a curve with the same settings."""
    points = load_partial(path, settings, "a curve of tools/success_curve.py", keys=POINT_KEYS)
    return {} if points is None else {p["checkpoint"]: p for p in points}


def save_points(path: Path, settings: dict, points: list[dict]) -> None:
    save_partial(path, settings, points, keys=POINT_KEYS)


def markdown_table(result: dict) -> str:
    """The points as a Markdown table, then each run's time to standing."""
    rows = ["| run | stage | iteration | samples (M) | process wall-clock (s) | training loop (s) | noisy worlds "
            "standing [95 % CI] | deterministic final pelvis / standing / uprightness | stands |",
            "|---|---|---:|---:|---:|---:|---|---|---|"]
    for p in result["points"]:
        s, d = p["noisy"], p["deterministic"]
        lo, hi = s["ci95"]
        noisy = f"{s['successes']}/{s['worlds']} = {100 * s['rate']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"
        det = (f"{_fmt(d['final_pelvis_height_m'], '.3f')} / {d['stand_height_m']:.3f} m / "
               f"{_fmt(d['final_uprightness'], '.3f')}")
        rows.append(f"| {p['pipeline']} | {p['stage']} ({p['floor']}) | {p['iteration']} | "
                    f"{_fmt(_mega(p['samples']), '.1f')} | {_fmt(p['wall_s'], '.0f')} | {_fmt(p['loop_s'], '.0f')} | "
                    f"{noisy} | {det} | {'yes' if p['stands'] else 'no'} |")
    lines = []
    for pipe, t in result["time_to_standing"].items():
        if t is None:
            lines.append(f"- {pipe}: does not stand at any point played")
            continue
        wall = ("process wall-clock unknown (an older log)" if t["wall_s"] is None
                else f"{t['wall_s']:.0f} s of process wall-clock")
        lines.append(f"- {pipe}: {t['stage']} iteration {t['iteration']}, {wall}, "
                     f"{_fmt(_mega(t['samples']), '.1f')} M samples")
    return ("\n".join(rows) + "\n\nTime to standing (the last stage's first point that meets every target):\n"
            + "\n".join(lines))


def plot(result: dict, path: Path) -> Path:
    """Noisy-world success against process wall-clock (the training loop's seconds where a log has no process
    times), one line per pipeline; filled markers where a point stands."""
    from standup.eval.plots import save_figure  # first: it sets matplotlib's Agg backend

    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.2))
    wall = all(p["wall_s"] is not None for p in result["points"])
    key = "wall_s" if wall else "loop_s"
    for pipe in dict.fromkeys(p["pipeline"] for p in result["points"]):
        pts = sorted((p for p in result["points"] if p["pipeline"] == pipe and p[key] is not None),
                     key=lambda p: p[key])
        if not pts:
            continue
        x = [p[key] / 60 for p in pts]
        y = [100 * p["noisy"]["rate"] for p in pts]
        # clipped at 0: curves saved before wilson_interval's exact ends hold a lower bound of 2e-19 at 0 successes
        err = [[100 * max(0.0, p["noisy"]["rate"] - p["noisy"]["ci95"][0]) for p in pts],
               [100 * max(0.0, p["noisy"]["ci95"][1] - p["noisy"]["rate"]) for p in pts]]
        line = ax.errorbar(x, y, yerr=err, marker="o", ms=4, mfc="white", capsize=2, lw=1.2, label=pipe)[0]
        ok = [(a, b) for a, b, p in zip(x, y, pts) if p["stands"]]
        if ok:
            ax.plot(*zip(*ok), "o", ms=6, color=line.get_color())
    ax.axhline(100 * result["targets"]["min_success"], color="grey", ls="--", lw=0.8)
    ax.axvline(5, color="grey", ls=":", lw=0.8)
    ax.set_xlabel("process wall-clock [min] (start-up and compilation included)" if wall
                  else "training loop [min] (no start-up: an older log)")
    ax.set_ylabel("noisy worlds standing [%]")
    ax.set_ylim(-2, 102)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)
