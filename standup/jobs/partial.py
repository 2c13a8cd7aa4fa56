"""A job's partial results on disk (tools/robustness.py's grid, tools/success_curve.py's points): written after each
piece of work, through a temporary file so that a kill mid-write leaves the last whole one, and read back by the
same command after a kill. The file keeps the settings its results depend on; a file of other settings is an error
that names them, never mixed in."""

from __future__ import annotations

import json
from pathlib import Path


def load_partial(path, settings: dict, what: str, keys: tuple[str, str] = ("settings", "results")):
    """The results saved at ``path`` by a run with the same ``settings`` (None if there is no file); ``what`` names
    the file in errors (e.g. "a partial grid of tools/robustness.py"); ``keys``: the file's two keys."""
    path = Path(path)
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
        saved, results = data[keys[0]], data[keys[1]]
    except (json.JSONDecodeError, KeyError, TypeError) as e:
        raise ValueError(f"{path}: not {what} ({e}); delete it or give another --out") from None
    if saved != settings:
        diff = sorted(k for k in set(saved) | set(settings) if saved.get(k) != settings.get(k))
        raise ValueError(f"{path} holds {what} with other settings ({', '.join(diff)}: "
                         f"{ {k: saved.get(k) for k in diff} } there, { {k: settings.get(k) for k in diff} } now); "
                         "delete it to start again or give another --out")
    return results


def save_partial(path, settings: dict, results, keys: tuple[str, str] = ("settings", "results")) -> None:
    write_json_atomic(path, {keys[0]: settings, keys[1]: results})


def write_json_atomic(path, data: dict) -> None:
    """``data`` as JSON at ``path``, through a temporary file: a kill mid-write leaves the old file whole."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)
