"""Robustness of stand-up policies (issue #24): success over many worlds, one cell per setting varied from a
nominal one, for any number of policies side by side; a Markdown table and a softness x friction heat map.

Nominal: the soft floor (solref time constant 0.1 s, solimp tied to it as in training), friction 1.0, the
reference's heading, no push, nominal masses, no latency. Cells (``default_cells``): the floor grid time
constant {0.02, 0.05, 0.1, 0.15, 0.2} s x friction {0.4, 0.7, 1.0}; a random heading (full circle); one
horizontal push of ``push_speed`` m/s in a random direction at ``push_phase`` of the motion; every mass
x0.9 and x1.1; a latency of 1 and 2 policy steps. Success is ``standup.eval.metrics``' (reached the end
without a failure, stood at >= 90 % of the standing height, uprightness >= 0.95), with a Wilson 95 % CI.

Each policy gets one env whose events are the evaluation's own (``eval_events``, the randomisation terms of
``standup.mdp.randomization`` at degenerate ranges); a cell only changes their parameters before the
rollout's reset, so the env (and its CUDA graph) is built once per policy.

``sim2sim_softness`` adds the policies' plain-MuJoCo sim-to-sim (``standup.deploy``: float64, onnxruntime, one
deterministic rollout from frame 0 without noise) on the floors of ``SIM2SIM_TIMECONSTS``, built with the
grid's own softness mapping (``standup.mdp.randomization.floor_params_for_timeconst``).
"""

from __future__ import annotations

import copy
import json
import math
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from standup.jobs.partial import load_partial, save_partial

GRID_KEYS = ("run", "results")  # the partial grid file's keys: its settings, the cells done
TIMECONSTS = (0.02, 0.05, 0.1, 0.15, 0.2)
FRICTIONS = (0.4, 0.7, 1.0)
SIM2SIM_TIMECONSTS = (0.02, 0.1, 0.2)  # the hard preset, the soft one, twice as soft
NOMINAL = {"timeconst": 0.1, "friction": 1.0, "yaw": False, "push": 0.0, "mass": 1.0, "latency": 0}


@dataclass(frozen=True)
class Cell:
    name: str
    settings: dict = field(default_factory=dict)  # the keys of NOMINAL that differ from it

    def full(self) -> dict:
        return {**NOMINAL, **self.settings}


def default_cells(push_speed: float = 0.5) -> list[Cell]:
    cells = [Cell("nominal")]
    for tc in TIMECONSTS:
        for mu in FRICTIONS:
            if (tc, mu) != (NOMINAL["timeconst"], NOMINAL["friction"]):
                cells.append(Cell(f"floor tc={tc:g} s, mu={mu:g}", {"timeconst": tc, "friction": mu}))
    cells += [
        Cell("random yaw", {"yaw": True}),
        Cell(f"push {push_speed:g} m/s", {"push": push_speed}),
        Cell("mass x0.9", {"mass": 0.9}),
        Cell("mass x1.1", {"mass": 1.1}),
        Cell("latency 1 step", {"latency": 1}),
        Cell("latency 2 steps", {"latency": 2}),
    ]
    return cells


def cell_seed(seed: int, cell: Cell) -> int:
    """The torch seed of ``cell``'s draws (worlds' noise, push directions, ...): ``seed`` + the cell's place in the
    full grid (``default_cells``, its push cell of any size), so that a cell draws the same whether it is run in
    the whole grid, alone (``--cells``) or after a resume; a cell outside the grid gets a place from its name."""
    names = [c.name for c in default_cells(cell.full()["push"] or 0.5)]
    if cell.name in names:
        return seed + names.index(cell.name)
    return seed + 1000 + zlib.crc32(cell.name.encode()) % 100_000


def eval_events(noise_q: float = 0.030, noise_qd: float = 0.100, start_frames: int = 6) -> dict:
    """The evaluation env's events: the paper's start (reset noise as play's noise=train) and every varied
    setting at its nominal value (``set_cell`` changes them)."""
    from standup.managers.terms import EventTermCfg as E

    return {
        "start_frame": E("reset_to_reference", {"start_frames": start_frames}),
        "joint_noise": E("joint_position_noise", {"std": noise_q}),
        "velocity_noise": E("velocity_noise", {"std": noise_qd}),
        "floor_softness": E("floor_softness", {"timeconst_range": [0.1, 0.1]}),
        "floor_friction": E("floor_friction", {"friction_range": [1.0, 1.0]}),
        "mass": E("body_mass_scale", {"scale_range": [1.0, 1.0]}),
        "latency": E("action_latency", {"delay_range": [0, 0], "max_delay": 2}),
        "heading": E("random_root_yaw", {"yaw_range": [0.0, 0.0], "offset_range": [0.0, 0.0]}),
        "push": E("push_horizontal", {"speed_range": [0.0, 0.0], "phase_range": [0.25, 0.55]}, mode="interval",
                  interval_range_s=[1.0, 1.0]),
    }


def set_cell(env, cell: Cell, push_phase: float = 0.4):
    """Set the evaluation env's event parameters for ``cell`` (the next reset applies them)."""
    import dataclasses

    s = cell.full()
    mgr = env.event_manager
    t_push = max(push_phase * env.motion.duration, env.dt)  # one push: the next would come at 2 t_push
    params = {
        "floor_softness": {"timeconst_range": [s["timeconst"]] * 2},
        "floor_friction": {"friction_range": [s["friction"]] * 2},
        "mass": {"scale_range": [s["mass"]] * 2},
        "latency": {"delay_range": [s["latency"]] * 2, "max_delay": 2},
        "heading": {"yaw_range": [-math.pi, math.pi] if s["yaw"] else [0.0, 0.0], "offset_range": [0.0, 0.0]},
        "push": {"speed_range": [s["push"]] * 2, "phase_range": [push_phase - 0.15, push_phase + 0.15]},
    }
    for name, p in params.items():
        cfg = mgr.get_term_cfg(name)
        extra = {"interval_range_s": [t_push, t_push]} if name == "push" else {}
        mgr.set_term_cfg(name, dataclasses.replace(cfg, params=p, **extra))


def build_policy_env(checkpoint: str, num_envs: int, device: str = "auto", obs_noise: bool = True, **event_kw):
    """(env, policy, task) for a checkpoint (its training config: task, motion, observation), with the
    evaluation's events and no curriculum."""
    from standup.checkpoint import load_checkpoint
    from standup.envs.standup_env import StandUpEnv
    from standup.jobs.play import build_task, checkpoint_and_config, load_policy

    ckpt, cfg_path = checkpoint_and_config(checkpoint)
    saved = load_checkpoint(ckpt)
    task = build_task(cfg_path, {})
    task.env.events = eval_events(**event_kw)
    task.env.curriculum = {}
    if not obs_noise:
        for group in task.env.observations.values():
            group.noise = {}
    env = StandUpEnv(task.env, num_envs=int(num_envs), device=device)
    return env, load_policy(env, task, saved), task


def success_of(env, policy, steps: int | None = None) -> tuple[int, int]:
    """(successes, worlds) of one rollout from a reset."""
    import torch

    from standup.eval.metrics import per_world_metrics
    from standup.jobs.play import rollout

    with torch.inference_mode():  # the env's tensors from an earlier rollout are inference tensors: reset in it too
        r = rollout(env, policy, label="robustness", progress_every=0, steps=steps)
    ok = per_world_metrics(r)["success"]
    return int(np.sum(ok)), int(ok.size)


def evaluate(policies: dict[str, str], cells: list[Cell] | None = None, num_envs: int = 1000, device: str = "auto",
             steps: int | None = None, push_phase: float = 0.4, seed: int = 0, obs_noise: bool = True,
             log=print, progress=None, **event_kw) -> dict:
    """{policy label: {cell name: {"successes", "worlds", "rate", "ci95"}}} over ``cells`` (default all).

    ``progress`` (a path, e.g. <out>/robustness.partial.json): each cell's result is written there as soon as it
    is done, and a later call with the same settings takes the cells found there instead of evaluating them
    again (each cell draws from its own seed, ``cell_seed``, so a resumed grid, or a subset of its cells, equals
    one run through). A file written with other settings is an error that names them; it is never mixed in."""
    import torch

    from standup.eval.metrics import wilson_interval

    cells = default_cells() if cells is None else cells
    run = grid_run_settings(policies, num_envs, steps, push_phase, seed, obs_noise, event_kw)
    done = load_progress(progress, run) if progress is not None else {}
    if done and log:
        log(f"[robustness] resumed from {progress}: "
            f"{sum(c.name in done.get(lab, {}) for lab in policies for c in cells)} of {len(policies) * len(cells)} cells done")
    results: dict[str, dict] = {}
    saved = {lab: dict(c) for lab, c in done.items()}  # what the progress file holds: every cell done, any list
    for label, checkpoint in policies.items():
        results[label], have = {}, done.get(label, {})
        env = policy = None
        if any(c.name not in have for c in cells):
            env, policy, _ = build_policy_env(checkpoint, num_envs, device, obs_noise=obs_noise, **event_kw)
        for cell in cells:
            if cell.name in have:
                results[label][cell.name] = have[cell.name]
                continue
            torch.manual_seed(cell_seed(seed, cell))  # the same draws for every policy in a cell
            set_cell(env, cell, push_phase)
            k, n = success_of(env, policy, steps)
            settings = cell.full()
            if settings["push"]:  # when the push comes: the cell's name says only its size
                settings["push_phase"] = float(push_phase)
            results[label][cell.name] = saved.setdefault(label, {})[cell.name] = {
                "successes": k, "worlds": n, "rate": k / n, "ci95": list(wilson_interval(k, n)), "settings": settings}
            if progress is not None:
                save_progress(progress, run, saved)
            if log:
                log(f"[robustness] {label:24s} {cell.name:28s} {k:5d}/{n} = {100 * k / n:5.1f} %")
        del env, policy
    return results


def grid_run_settings(policies: dict[str, str], num_envs: int, steps, push_phase: float, seed: int, obs_noise: bool,
                      event_kw: dict) -> dict:
    """What a grid's results depend on, beside the cell: each policy's checkpoint file (a run folder resolved to
    its newest model_<iter>.pt, with its size, so that a run trained further is not mixed with its old cells;
    the path as given, so that a copy of the repository elsewhere continues the same grid),
    worlds, horizon, push phase, seed, sensor noise and the start's noise."""
    from standup.jobs.play import checkpoint_and_config

    files = {}
    for label, checkpoint in policies.items():
        path, _ = checkpoint_and_config(checkpoint)
        files[label] = {"checkpoint": str(path), "bytes": Path(path).stat().st_size}
    return {"policies": files, "num_envs": int(num_envs), "steps": steps, "push_phase": float(push_phase),
            "seed": int(seed), "obs_noise": bool(obs_noise), "events": {k: event_kw[k] for k in sorted(event_kw)}}


def load_progress(path, run: dict) -> dict:
    """The cells done so far by a grid run with the same ``run`` settings ({} if ``path`` does not exist)."""
    results = load_partial(path, run, "a partial grid of tools/robustness.py", keys=GRID_KEYS)
    return {} if results is None else {lab: cells for lab, cells in results.items() if lab in run["policies"]}


def progress_within(path, results: dict) -> bool:
    """Whether every cell of the partial grid at ``path`` is in ``results`` (then it can go)."""
    saved = json.loads(Path(path).read_text())["results"]
    return all(cell in results.get(lab, {}) for lab, cells in saved.items() for cell in cells)


def save_progress(path, run: dict, results: dict) -> None:
    """Write the cells done so far (``standup.jobs.partial``: a kill mid-write leaves the old file)."""
    save_partial(path, run, results, keys=GRID_KEYS)


def softness_floor(base, timeconst: float, friction: float = NOMINAL["friction"]):
    """``base`` (a FloorCfg) with the solref time constant ``timeconst`` [s], solimp dmin and width tied to it
    as the ``floor_softness`` term ties them, and sliding friction ``friction``; the rest is ``base``'s."""
    import torch

    from standup.mdp.randomization import floor_params_for_timeconst
    from standup.sim.floor import FloorCfg

    dmin, width = (float(x) for x in floor_params_for_timeconst(torch.tensor(float(timeconst), dtype=torch.float64)))
    solimp = list(base.solimp)
    solimp[0], solimp[2] = dmin, width
    return FloorCfg(name=f"tc={timeconst:g}s", solref=[float(timeconst), base.solref[1]], solimp=solimp,
                    friction=[float(friction), *base.friction[1:]], priority=base.priority)


def exported_policy(checkpoint: str, out: Path) -> Path:
    """An export folder for ``checkpoint``: the folder itself if it holds a policy.json, else a fresh export
    into ``out`` (needs the ``export`` extra)."""
    from standup.deploy.export import export

    path = Path(checkpoint)
    if path.is_dir() and (path / "policy.json").is_file():
        return path
    export(checkpoint, out)
    return out


def sim2sim_softness(policies: dict[str, str], out, timeconsts=SIM2SIM_TIMECONSTS, log=print) -> dict:
    """{policy label: {"floor tc=<tc> s": {"success", "final_pelvis_height_m", "final_uprightness",
    "reached_end", "floor"}}}: each policy exported (into ``out``/exported/<label>) and rolled out once in plain
    MuJoCo on each floor of ``timeconsts`` (friction nominal)."""
    from standup.deploy import sim2sim as S
    from standup.deploy.spec import load_spec
    from standup.eval.metrics import per_world_metrics
    from standup.sim.floor import FloorCfg

    results: dict[str, dict] = {}
    for label, checkpoint in policies.items():
        folder = exported_policy(checkpoint, Path(out) / "exported" / label)
        base = FloorCfg(**load_spec(folder)["task"]["floor"])
        results[label] = {}
        for tc in timeconsts:
            floor = softness_floor(base, tc)
            pw = per_world_metrics(S.rollout(S.load(folder, floor=floor), label=f"{label}+sim2sim"))
            row = {k: float(pw[k][0]) for k in ("final_pelvis_height_m", "final_uprightness")}
            row.update(success=bool(pw["success"][0]), reached_end=bool(pw["reached_end"][0]),
                       floor={"solref": floor.solref, "solimp": floor.solimp, "friction": floor.friction})
            results[label][f"floor tc={tc:g} s"] = row
            if log:
                log(f"[robustness] {label:24s} sim2sim tc={tc:g} s: {'stands' if row['success'] else 'fails'}, "
                    f"pelvis {row['final_pelvis_height_m']:.3f} m, uprightness {row['final_uprightness']:.3f}")
    return results


def _table(results: dict, first: str, fmt, align: str = "---:") -> str:
    """{policy label: {row name: result}} -> a Markdown table, one column per policy, ``fmt(result)`` in each cell."""
    labels = list(results)
    cells = list(next(iter(results.values()))) if results else []
    rows = [f"| {first} | " + " | ".join(labels) + " |", "|---|" + f"{align}|" * len(labels)]
    rows += [f"| {c} | " + " | ".join(fmt(results[lab][c]) for lab in labels) + " |" for c in cells]
    return "\n".join(rows)


def sim2sim_table(results: dict) -> str:
    return _table(results, "sim-to-sim, plain MuJoCo (one deterministic rollout)",
                  lambda r: f"{'stands' if r['success'] else 'fails'}: pelvis {r['final_pelvis_height_m']:.3f} m, "
                            f"uprightness {r['final_uprightness']:.3f}", align="---")


def markdown_table(results: dict) -> str:
    def rate(r):
        lo, hi = r["ci95"]
        return f"{100 * r['rate']:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}] ({r['worlds']})"

    return _table(results, "cell", rate)


def floor_grid(result: dict) -> np.ndarray:
    """(len(TIMECONSTS), len(FRICTIONS)) success rates of one policy's floor cells (NaN where not evaluated)."""
    grid = np.full((len(TIMECONSTS), len(FRICTIONS)), np.nan)
    for r in result.values():
        s = r["settings"]
        if (s["yaw"], s["push"], s["mass"], s["latency"]) != (NOMINAL["yaw"], NOMINAL["push"], NOMINAL["mass"], NOMINAL["latency"]):
            continue
        for i, tc in enumerate(TIMECONSTS):
            for j, mu in enumerate(FRICTIONS):
                if math.isclose(s["timeconst"], tc) and math.isclose(s["friction"], mu):
                    grid[i, j] = r["rate"]
    return grid


def heatmap(results: dict, path) -> Path:
    """Softness x friction success heat map, one panel per policy (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = list(results)
    fig, axes = plt.subplots(1, len(labels), figsize=(3.2 * len(labels) + 1, 3.6), squeeze=False)
    for k, (ax, lab) in enumerate(zip(axes[0], labels)):
        grid = floor_grid(results[lab])
        im = ax.imshow(100 * grid, vmin=0, vmax=100, cmap="viridis", origin="lower", aspect="auto")
        for i in range(grid.shape[0]):
            for j in range(grid.shape[1]):
                if np.isfinite(grid[i, j]):
                    ax.text(j, i, f"{100 * grid[i, j]:.0f}", ha="center", va="center",
                            color="white" if grid[i, j] < 0.6 else "black", fontsize=8)
        ax.set_xticks(range(len(FRICTIONS)), [f"{m:g}" for m in FRICTIONS])
        ax.set_yticks(range(len(TIMECONSTS)), [f"{t:g}" for t in TIMECONSTS])
        ax.set_xlabel("floor friction")
        if k == 0:  # one y label for the row: beside the next panel's ticks it would overlap them
            ax.set_ylabel("floor time constant [s]")
        ax.set_title(lab, fontsize=9)
    fig.colorbar(im, ax=axes[0].tolist(), label="success [%]")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120, bbox_inches="tight")  # the y label inside the image
    plt.close(fig)
    return path


def load_results(paths, labels: list[str]) -> dict:
    """The grid of ``labels`` from robustness.json files written before (``write_outputs``), e.g. on a GPU, so that
    ``--sim2sim`` can be added on another machine, or two policies' grids put side by side. Clear errors for a
    missing file, bad JSON, a label in none or in two of the files, or a cell without its counts; the results
    are returned as read, nothing recomputed."""
    found: dict[str, tuple[Path, dict]] = {}
    for path in map(Path, [paths] if isinstance(paths, (str, Path)) else paths):
        if not path.is_file():
            raise FileNotFoundError(f"--grid-from {path}: no such file (a robustness.json of tools/robustness.py)")
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as e:
            raise ValueError(f"--grid-from {path}: not valid JSON ({e.msg} at line {e.lineno})") from None
        if not isinstance(data, dict) or not data:
            raise ValueError(f"--grid-from {path}: expected {{policy label: {{cell: result}}}}, got "
                             f"{type(data).__name__}")
        for lab, cells in data.items():
            if lab in found:
                raise ValueError(f"--grid-from: policy {lab!r} is in both {found[lab][0]} and {path}")
            found[lab] = (path, cells)
    missing = [lab for lab in labels if lab not in found]
    if missing:
        raise ValueError(f"--grid-from holds the policies {sorted(found)}, not {missing}: "
                         "label each --policy as in those files")
    for lab in labels:
        path, cells = found[lab]
        for cell, r in cells.items():
            if not isinstance(r, dict) or not {"successes", "worlds", "rate", "ci95"} <= set(r):
                raise ValueError(f"--grid-from {path}: {lab} / {cell!r} lacks successes, worlds, rate or ci95")
    return {lab: found[lab][1] for lab in labels}


def write_outputs(results: dict, out, sim2sim: dict | None = None) -> list[Path]:
    """robustness.md (with the sim-to-sim table below the grid's, if given), robustness.json, sim2sim.json, the heat map."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = out / "robustness.md"
    table.write_text(markdown_table(results) + "\n" + (f"\n{sim2sim_table(sim2sim)}\n" if sim2sim else ""))
    js = out / "robustness.json"
    js.write_text(json.dumps(copy.deepcopy(results), indent=1))
    written = [table, js]
    if sim2sim:
        written.append(out / "sim2sim.json")
        written[-1].write_text(json.dumps(sim2sim, indent=1))
    return written + [heatmap(results, out / "robustness_floor.png")]
