"""Where a training iteration's time goes: section timers wrapped around live objects' methods; and how old the
process is (``process_age``: the start-up a training pays before its first iteration).

For benchmarks only (``tools/bench.py``): nothing here runs unless a caller wraps methods, and
every wrap is undone on ``restore()`` / leaving the ``with`` block. Sections nest; each one's
*exclusive* time (its own, minus the sections running inside it) is accumulated, so the rows of
:meth:`Profiler.rows` are disjoint and add up to the outermost sections' wall time.

Clocks (``mode``):
  * ``wall``   -- ``time.perf_counter`` (the right clock on CPU, where every op is synchronous);
  * ``sync``   -- CUDA: ``torch.cuda.synchronize()`` at every section boundary, then wall clock.
                  Every section then owns its GPU work, but the CPU no longer runs ahead of the
                  GPU: a profiled iteration is slower than an unprofiled one;
  * ``events`` -- CUDA: a ``torch.cuda.Event`` on the current stream at every boundary (no added
                  syncs; the GPU column is GPU-timeline time between boundaries, idle gaps
                  included) next to the CPU wall time of the same section.

Host-sync points (``count_syncs()``): calls that make the host wait for the device --
``Tensor.item/tolist/cpu/numpy/nonzero``, ``bool()/float()/int()/format()`` of a tensor and
``torch.cuda.synchronize`` -- are counted per innermost section, with the wall time spent in them
(on CUDA: the wait). On CPU nothing waits, so every such call on any tensor (but the result of a
counted ``.cpu()``) is counted: what the same loop would do on a GPU, plus calls on tensors that
would stay on the host there (e.g. the optimiser's step counters).

Torch ops (``count_ops()``): every aten op that is not a view (on a GPU each one is at least one kernel launch
and its host-side dispatch), counted per innermost section by a ``TorchDispatchMode``. The mode adds Python work
to every op, so count in iterations that are not timed. Warp's kernels (the physics) are not torch ops and are
not counted, nor is the work inside a torch.compile'd region. Tensors made from Python data (``aten.lift_fresh``:
``torch.tensor(data)``, indexing with a list) are counted apart (``host_data``; not among the ops): on a GPU,
using one on the device is a blocking copy that waits for the device, a host sync that ``count_syncs()``
(which wraps tensor methods) does not see.
"""

from __future__ import annotations

import os
import time
from collections import defaultdict
from contextlib import contextmanager

import torch
from torch.utils._python_dispatch import TorchDispatchMode

OUTSIDE = "(outside any section)"
_MISSING = object()
SYNC_METHODS = ("item", "tolist", "cpu", "numpy", "nonzero", "__bool__", "__float__", "__int__", "__index__",
                "__format__")


_clock_restarted: float | None = None  # CLOCK_BOOTTIME of the last restart_process_clock(), None: never


def process_age() -> float | None:
    """Seconds since this process started (the kernel's start time in ``/proc/self/stat``, so the interpreter's
    start and every import count), or since :func:`restart_process_clock` where that was called; None where there
    is no ``/proc`` (not Linux)."""
    try:
        now = time.clock_gettime(time.CLOCK_BOOTTIME)
        if _clock_restarted is not None:
            return now - _clock_restarted
        with open("/proc/self/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()  # after "pid (comm)"; comm may hold spaces
        started = int(fields[19]) / os.sysconf("SC_CLK_TCK")  # field 22 of stat(5): starttime, ticks since boot
        return now - started
    except (OSError, ValueError, IndexError, AttributeError):
        return None


def restart_process_clock() -> None:
    """From now on :func:`process_age` counts from this moment: a second training stage run in the same process
    (``tools/train.py then=``) is timed from the end of the first, so the two stages' clocks add up to the
    process's wall-clock, as two processes' would."""
    global _clock_restarted
    try:
        _clock_restarted = time.clock_gettime(time.CLOCK_BOOTTIME)
    except AttributeError:  # no CLOCK_BOOTTIME (not Linux): process_age is None there anyway
        pass


class Profiler:
    def __init__(self, device: str | torch.device = "cpu", mode: str = "wall"):
        self.cuda = str(device).startswith("cuda")
        if mode not in ("wall", "sync", "events"):
            raise ValueError(f"mode must be 'wall', 'sync' or 'events', got {mode!r}")
        self.mode = mode if self.cuda else "wall"
        self._sync = torch.cuda.synchronize if self.cuda else (lambda: None)
        self.order: list[str] = []            # sections in first-wrapped order (the table's order)
        self.calls: dict[str, int] = defaultdict(int)
        self.syncs: dict[str, int] = defaultdict(int)
        self.sync_s: dict[str, float] = defaultdict(float)
        self.missing: list[str] = []         # sections whose method was not found
        self._log: list[tuple[bool, str, float, object]] = []  # (enter?, section, wall, cuda event)
        self._stack: list[str] = []
        self._patches: list[tuple[object, str, object]] = []
        self._in_sync = 0
        self.ops: dict[str, int] = defaultdict(int)
        self.host_data: dict[str, int] = defaultdict(int)  # tensors made from Python data (count_ops)
        self._op_mode: TorchDispatchMode | None = None

    # -- sections ---------------------------------------------------------------------------------
    def _mark(self, enter: bool, name: str):
        ev = None
        if self.mode == "sync":
            self._sync()
        elif self.mode == "events":
            ev = torch.cuda.Event(enable_timing=True)
            ev.record()
        self._log.append((enter, name, time.perf_counter(), ev))

    @contextmanager
    def section(self, name: str):
        if name not in self.order:
            self.order.append(name)
        self.calls[name] += 1
        self._stack.append(name)
        self._mark(True, name)
        try:
            yield
        finally:
            self._mark(False, name)
            self._stack.pop()

    def wrap(self, obj, attr: str, name: str, host_syncs: int = 0) -> bool:
        """Time every call of ``obj.attr`` (an instance, a class or a module) as section ``name``;
        ``host_syncs`` adds that many counted host-sync points per call (for syncs the torch hooks
        cannot see, e.g. a Warp array's ``.numpy()``). False (and listed in ``missing``) if absent."""
        if obj is None or not hasattr(obj, attr):
            self.missing.append(name)
            return False
        fn = getattr(obj, attr)  # bound method, module function, or a class's plain function (self passes through)
        prof = self

        def timed(*args, **kwargs):
            with prof.section(name):
                if host_syncs:
                    prof.syncs[name] += host_syncs
                return fn(*args, **kwargs)

        self._patches.append((obj, attr, vars(obj).get(attr, _MISSING)))
        setattr(obj, attr, timed)
        if name not in self.order:
            self.order.append(name)
        return True

    # -- host syncs -------------------------------------------------------------------------------
    def count_syncs(self):
        """Count (and time) host-sync calls on tensors until ``restore()``."""
        for m in SYNC_METHODS:
            self._patches.append((torch.Tensor, m, vars(torch.Tensor).get(m, _MISSING)))
            setattr(torch.Tensor, m, self._sync_hook(getattr(torch.Tensor, m)))
        if self.cuda:
            self._patches.append((torch.cuda, "synchronize", torch.cuda.synchronize))
            torch.cuda.synchronize = self._sync_hook(torch.cuda.synchronize, tensor_method=False)

    def _sync_hook(self, fn, tensor_method: bool = True):
        prof = self

        def hooked(*args, **kwargs):
            if prof._in_sync or (tensor_method and (getattr(args[0], "_profiling_host", False)
                                                     or (prof.cuda and not args[0].is_cuda))):
                return fn(*args, **kwargs)  # nested (format -> item), or a tensor that lives on the host
            prof._in_sync += 1
            t = time.perf_counter()
            try:
                out = fn(*args, **kwargs)
                if tensor_method and fn.__name__ == "cpu" and isinstance(out, torch.Tensor):
                    out._profiling_host = True  # on CPU, x.cpu().numpy() is one transfer, as on a GPU
                return out
            finally:
                where = prof._stack[-1] if prof._stack else OUTSIDE
                prof.syncs[where] += 1
                prof.sync_s[where] += time.perf_counter() - t
                prof._in_sync -= 1

        return hooked

    # -- torch ops --------------------------------------------------------------------------------
    def count_ops(self):
        """Count the non-view torch ops each section runs until ``restore()`` (see the module's docstring)."""
        if self._op_mode is None:
            self._op_mode = _OpCounter(self)
            self._op_mode.__enter__()

    def restore(self):
        """Undo every wrap and hook, last first."""
        if self._op_mode is not None:
            mode, self._op_mode = self._op_mode, None
            mode.__exit__(None, None, None)
        while self._patches:
            obj, attr, old = self._patches.pop()
            if old is _MISSING:
                delattr(obj, attr)
            else:
                setattr(obj, attr, old)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.restore()

    # -- results ----------------------------------------------------------------------------------
    def exclusive(self) -> tuple[dict[str, float], dict[str, float]]:
        """(CPU wall, GPU) exclusive seconds per section; GPU is empty unless mode is 'events'."""
        if self.mode == "events":
            torch.cuda.synchronize()
        ref = next((ev for _, _, _, ev in self._log if ev is not None), None)
        wall: dict[str, float] = defaultdict(float)
        gpu: dict[str, float] = defaultdict(float)
        for clock, out in (("wall", wall), ("gpu", gpu)):
            if clock == "gpu" and ref is None:
                continue
            stack: list[list] = []  # [name, start, time of the sections inside]
            for enter, name, t, ev in self._log:
                if clock == "gpu":
                    t = ref.elapsed_time(ev) / 1e3
                if enter:
                    stack.append([name, t, 0.0])
                    continue
                n, t0, inner = stack.pop()
                assert n == name, (n, name)
                out[name] += (t - t0) - inner
                if stack:
                    stack[-1][2] += t - t0
        return dict(wall), dict(gpu)

    def rows(self, iterations: int) -> list[dict]:
        """One dict per section (table order): ms per iteration (CPU wall, and GPU in 'events' mode),
        share of the total, calls, host-sync points and their wait per iteration."""
        wall, gpu = self.exclusive()
        total_w, total_g = sum(wall.values()), sum(gpu.values())
        names = [n for n in self.order if n in wall or self.syncs.get(n) or self.ops.get(n) or self.host_data.get(n)]
        if self.syncs.get(OUTSIDE) or self.ops.get(OUTSIDE) or self.host_data.get(OUTSIDE):
            names.append(OUTSIDE)
        it = max(1, iterations)
        out = []
        for n in names:
            w = wall.get(n, 0.0)
            row = {"section": n, "ms": 1e3 * w / it, "share": 100 * w / total_w if total_w else 0.0,
                   "calls": self.calls.get(n, 0) / it, "syncs": self.syncs.get(n, 0) / it,
                   "sync_ms": 1e3 * self.sync_s.get(n, 0.0) / it}
            if self.ops:
                row["ops"] = self.ops.get(n, 0) / it
                row["host_data"] = self.host_data.get(n, 0) / it
            if gpu:
                row["gpu_ms"] = 1e3 * gpu.get(n, 0.0) / it
                row["gpu_share"] = 100 * gpu.get(n, 0.0) / total_g if total_g else 0.0
            out.append(row)
        return out

    def table(self, iterations: int, labels: dict[str, str] | None = None,
              ops: dict[str, float] | None = None, host_data: dict[str, float] | None = None) -> str:
        """The Markdown table of :meth:`rows`, with a total row; a "torch ops / iteration" column where ``ops``
        (section -> ops an iteration, e.g. another Profiler's :meth:`ops_per_iteration`) is given, and a "tensors
        from host data / iteration" column where ``host_data`` is (:meth:`host_data_per_iteration`)."""
        rows, labels = self.rows(iterations), labels or {}
        gpu = bool(rows) and "gpu_ms" in rows[0]
        head = "| section | ms / iteration | share % |"
        rule = "|---|---:|---:|"
        if gpu:
            head += " GPU ms / iteration | GPU share % |"
            rule += "---:|---:|"
        head += " calls / iteration | host-sync points / iteration | host-sync wait ms / iteration |"
        rule += "---:|---:|---:|"
        extra = [(d, f) for d, f in ((ops, ",.0f"), (host_data, "g")) if d is not None]
        if ops is not None:
            head += " torch ops / iteration |"
            rule += "---:|"
        if host_data is not None:
            head += " tensors from host data / iteration |"
            rule += "---:|"
        lines = [head, rule]
        for r in rows:
            line = f"| {labels.get(r['section'], r['section'])} | {r['ms']:.2f} | {r['share']:.1f} |"
            if gpu:
                line += f" {r['gpu_ms']:.2f} | {r['gpu_share']:.1f} |"
            line += f" {r['calls']:g} | {r['syncs']:g} | {r['sync_ms']:.2f} |"
            for d, f in extra:
                line += f" {d.get(r['section'], 0):{f}} |"
            lines.append(line)
        tot = f"| **total** | {sum(r['ms'] for r in rows):.2f} | 100.0 |"
        if gpu:
            tot += f" {sum(r['gpu_ms'] for r in rows):.2f} | 100.0 |"
        tot += f" | {sum(r['syncs'] for r in rows):g} | {sum(r['sync_ms'] for r in rows):.2f} |"
        for d, f in extra:
            tot += f" {sum(d.get(r['section'], 0) for r in rows):{f}} |"
        lines.append(tot)
        return "\n".join(lines)

    def ops_per_iteration(self, iterations: int) -> dict[str, float]:
        """Section -> torch ops counted per iteration (``count_ops``), over ``iterations`` iterations."""
        return _per_iteration(self.ops, iterations)

    def host_data_per_iteration(self, iterations: int) -> dict[str, float]:
        """Section -> tensors made from Python data per iteration (``count_ops``), over ``iterations``."""
        return _per_iteration(self.host_data, iterations)


def _per_iteration(counts: dict[str, int], iterations: int) -> dict[str, float]:
    return {n: v / max(1, iterations) for n, v in counts.items()}


class _OpCounter(TorchDispatchMode):
    """Adds each non-view aten op to its profiler's innermost open section's ``ops`` (OUTSIDE when none is
    open), and each tensor made from Python data (``lift_fresh``, a view op) to its ``host_data``."""

    def __init__(self, prof: Profiler):
        super().__init__()
        self.prof = prof

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        if func is torch.ops.aten.lift_fresh.default or not func.is_view:
            stack = self.prof._stack
            where = stack[-1] if stack else OUTSIDE
            if func.is_view:  # lift_fresh (a tensor from Python data) aliases its input: not an op of its own
                self.prof.host_data[where] += 1
            else:
                self.prof.ops[where] += 1
        return func(*args, **(kwargs or {}))
