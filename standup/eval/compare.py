"""Side-by-side Markdown table of several runs' ``metrics.json`` (the paper's Table II ablation)."""

from __future__ import annotations

from pathlib import Path

from standup.eval.metrics import read_metrics_json

# (row label, key in metrics["metrics"], format); the first five rows are the paper's Table II
ROWS = (
    ("Aggregate RMS error [rad]", "rms_joint_error_rad", "{:.4f}"),
    ("Final pelvis height [m]", "final_pelvis_height_m", "{:.3f}"),
    ("Maximum pelvis height [m]", "max_pelvis_height_m", "{:.3f}"),
    ("Final uprightness", "final_uprightness", "{:.3f}"),
    ("Maximum uprightness", "max_uprightness", "{:.3f}"),
    ("Motion completion", "completion_rate", "{:.0%}"),
    ("Max penetration [mm]", "max_penetration_mm", "{:.1f}"),
    ("Time to stand [s]", "time_to_stand_s", "{:.2f}"),
    ("Success rate", "success_rate", "{:.1%}"),
)

PAPER = {  # Table II of the paper, one representative trajectory on compliant ground
    "Paper: tracking only": dict(rms_joint_error_rad=0.1571, final_pelvis_height_m=0.059, max_pelvis_height_m=0.130,
                                 final_uprightness=0.543, max_uprightness=0.917),
    "Paper: complete reward": dict(rms_joint_error_rad=0.1560, final_pelvis_height_m=0.792, max_pelvis_height_m=0.794,
                                   final_uprightness=0.991, max_uprightness=1.000),
}
MISSING = "–"


def run_label(path: Path, metrics: dict) -> str:
    """The ``label`` field of metrics.json, else the run folder's name."""
    label = metrics.get("label")
    return str(label) if label else (path.name if path.is_dir() else path.parent.name)


def load_runs(paths) -> list[tuple[str, dict]]:
    """[(column header, metrics["metrics"] plus the success CI when present)] for each run folder."""
    runs = []
    for p in map(Path, paths):
        m = read_metrics_json(p)
        values = dict(m.get("metrics", m))
        summary = m.get("summary", {})
        if summary.get("success_ci95"):
            values["_success_ci95"] = summary["success_ci95"]
        if summary.get("num_worlds"):
            values["_successes"] = (summary.get("successes"), summary["num_worlds"])
        runs.append((run_label(p, m), values))
    return runs


def _cell(values: dict, key: str, fmt: str) -> str:
    v = values.get(key)
    if v is None or isinstance(v, str):
        return MISSING if v is None else v
    text = fmt.format(v)
    if key != "success_rate":
        return text
    k, n = values.get("_successes", (None, None))
    if k is not None:
        text = f"{k}/{n} = {text}"
    ci = values.get("_success_ci95")
    if ci and None not in ci:  # one decimal: 0 of 1000 worlds is [0.0%, 0.4%], not [0%, 0%]
        text += f" [{ci[0]:.1%}, {ci[1]:.1%}]"
    return text


def comparison_table(runs: list[tuple[str, dict]], paper: bool = False) -> str:
    """Markdown table: one row per metric, one column per run (plus the paper's columns if asked).
    Rows that no column has are dropped; missing cells are "–"."""
    cols = list(runs) + (list(PAPER.items()) if paper else [])
    rows = [r for r in ROWS if any(v.get(r[1]) is not None for _, v in cols)]
    header = "| Metric | " + " | ".join(name.replace("|", "/") for name, _ in cols) + " |"
    lines = [header, "|---|" + "---:|" * len(cols)]
    for label, key, fmt in rows:
        lines.append(f"| {label} | " + " | ".join(_cell(v, key, fmt) for _, v in cols) + " |")
    return "\n".join(lines)


def compare(paths, paper: bool = False) -> str:
    """Table for the ``metrics.json`` of the given run folders (or files)."""
    return comparison_table(load_runs(paths), paper=paper)
