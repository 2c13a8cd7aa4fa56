"""A dependency-free rsl_rl log writer: one JSON line per iteration in ``<log_dir>/metrics.jsonl``
(``logger=jsonl``; for machines without TensorBoard, and for plotting training curves)."""

from __future__ import annotations

import json
import os

from rsl_rl.utils.log_writer import LogWriter


class JsonlLogWriter(LogWriter):
    def __init__(self, log_dir: str, **_):
        os.makedirs(log_dir, exist_ok=True)
        self.path = os.path.join(log_dir, "metrics.jsonl")
        self._it = None
        self._row: dict = {}

    def add_scalar(self, tag: str, scalar_value: float, global_step: int) -> None:
        if tag.endswith("/time"):  # rsl_rl repeats some curves against wall-clock seconds: keep one row per iteration
            self._row[tag.replace("/time", "/wall_time")] = float(global_step)
            return
        if self._it is not None and global_step != self._it:
            self._flush()
        self._it = global_step
        self._row[tag] = float(scalar_value)

    def _flush(self):
        if self._row:
            with open(self.path, "a") as f:
                f.write(json.dumps({"iteration": self._it, **self._row}) + "\n")
        self._row = {}

    def save_model(self, model_path: str, it: int) -> None:
        self._flush()  # a run killed after this checkpoint still has the checkpoint's row on disk

    def stop(self) -> None:
        self._flush()
