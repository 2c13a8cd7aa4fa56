"""A training run's log as rows, one per PPO iteration: read from its ``metrics.jsonl`` (``logger=jsonl``) or its
TensorBoard event files (the default logger), and the wall-clock of each iteration counted from the start of the
run's first process (``process_seconds``), resumes included. No torch: tools/run_summary.py and
tools/success_curve.py read logs with it.

The trainer logs two scalars for the wall-clock (``standup.jobs.training.EpisodeLogger``): ``Perf/process_age``, the
seconds since the process started (interpreter start, imports, env build and kernel compilation count) when the
iteration was logged, and ``Perf/process_iteration``, how many iterations that process has logged (1 at its first),
which restarts in a process that resumes the run.
"""

from __future__ import annotations

import json
from pathlib import Path

PROCESS_AGE = "Perf/process_age"
PROCESS_ITERATION = "Perf/process_iteration"


class TrainingLogError(ValueError):
    """A run folder without a readable log (names the file and what is wrong)."""


def read_metrics(path: Path, raw: bool = False) -> list[dict]:
    """One dict per iteration: from ``metrics.jsonl`` (or the file given), else the folder's TensorBoard event files.
    ``raw``: the jsonl rows as written, a resumed run's repeated iterations included."""
    path = Path(path)
    f = path / "metrics.jsonl" if path.is_dir() else path
    events = sorted(path.glob("events.out.tfevents.*")) if path.is_dir() else []
    if path.is_dir() and not f.exists() and events:
        if raw:
            raise TrainingLogError(f"{path} has TensorBoard logs only; --segments needs metrics.jsonl (logger=jsonl)")
        return read_tensorboard(events)
    if path.name.startswith("events.out.tfevents."):
        return read_tensorboard([path])
    if not f.exists():
        raise TrainingLogError(f"no metrics file at {f} and no TensorBoard events.out.tfevents.* in {path}")
    rows = []
    for n, line in enumerate(f.read_text().splitlines(), 1):
        if line.strip():
            try:
                rows.append(json.loads(line))
            except json.JSONDecodeError as e:
                raise TrainingLogError(f"{f}:{n} is not JSON ({e})") from None
    if not rows:
        raise TrainingLogError(f"{f} is empty")
    return rows if raw else drop_redone(rows)


def read_tensorboard(files: list[Path]) -> list[dict]:
    """The scalars of TensorBoard event files, one dict per step (= PPO iteration). A resumed run writes a
    new file that repeats the steps after its last checkpoint: the later file's values win."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    by_step: dict[int, dict] = {}
    for f in sorted(files, key=lambda p: p.stat().st_mtime):
        acc = EventAccumulator(str(f), size_guidance={"scalars": 0})
        acc.Reload()
        for tag in acc.Tags()["scalars"]:
            for e in acc.Scalars(tag):
                by_step.setdefault(int(e.step), {"iteration": int(e.step)})[tag] = float(e.value)
    if not by_step:
        raise TrainingLogError(f"no scalars in {', '.join(str(f) for f in files)}")
    return [by_step[k] for k in sorted(by_step)]


def drop_redone(rows: list[dict]) -> list[dict]:
    """A resumed run repeats the iterations after its last checkpoint (a run killed at 316 and
    resumed from model_310.pt logs 311-316 twice): keep the rows of the run that continued."""
    kept: list[dict] = []
    for r in rows:
        it = r.get("iteration")
        if it is not None:
            while kept and kept[-1].get("iteration") is not None and kept[-1]["iteration"] >= it:
                kept.pop()
        kept.append(r)
    return kept


def process_seconds(rows: list[dict]) -> dict[int, float] | None:
    """{iteration: seconds of process wall-clock from the start of the run's first process to that iteration's
    log}: each earlier process counts up to its last logged iteration, the iteration's own process up to it.
    ``rows`` as logged (``read_metrics(raw=True)``: iterations a killed process did and its successor redid count
    twice, since both took time; merged TensorBoard rows count them once). An iteration logged twice takes the later
    time (its checkpoint is the later one). None where a row lacks the two process scalars (a run of an older
    version): then only the iterations' own time is known (``loop_seconds``). Between processes nothing counts (a
    machine that waited for the next call)."""
    out: dict[int, float] = {}
    done = 0.0  # the seconds of the processes before the current one
    last_age = last_n = None
    for r in rows:
        if "iteration" not in r:
            continue
        age, n = r.get(PROCESS_AGE), r.get(PROCESS_ITERATION)
        if age is None or n is None:
            return None
        if last_n is not None and n <= last_n:  # the count restarted: a new process resumed the run
            done += last_age
        last_age, last_n = float(age), n
        out[int(r["iteration"])] = done + last_age
    return out or None


def loop_seconds(rows: list[dict]) -> dict[int, float]:
    """{iteration: seconds of collection + update of the iterations up to it} (rsl_rl's ``Perf/collection_time`` and
    ``Perf/learning_time``; ``rows`` without the redone ones): the training loop alone, no start-up."""
    out, total = {}, 0.0
    for r in drop_redone(rows):
        if "iteration" in r:
            total += r.get("Perf/collection_time", 0.0) + r.get("Perf/learning_time", 0.0)
            out[int(r["iteration"])] = total
    return out
