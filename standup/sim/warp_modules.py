"""MuJoCo Warp's step modules compiled before the first step, several at once (opt-in: ``sim.preload_workers``).

Warp compiles a module (one compilation unit of kernels) when one of its kernels is first launched, one module
after another, so a process with an empty kernel cache spends its first step compiling. ``mujoco_warp``'s step
uses two kinds: a few static modules, whose kernels exist once ``mujoco_warp`` is imported, and many kernels its
functions build on first call (``module="unique"``), which exist only then. The static ones can be compiled side
by side up front (``wp.force_load(max_workers=...)``); the others still compile lazily, one at a time.

``STEP_MODULES`` are the static modules a step of this project's G1 loads. ``tests/test_sim.py`` checks the list
against what a CPU step loads, so a ``mujoco_warp`` upgrade that changes them fails there, not silently here.
"""

from __future__ import annotations

import warp as wp

STEP_MODULES = tuple(f"mujoco_warp._src.{name}" for name in
                     ("constraint", "derivative", "forward", "passive", "smooth", "solver", "support"))


def _registered_modules() -> dict:
    from warp._src.context import user_modules  # Warp's registry of the modules defined at import

    return user_modules


def loaded_static_modules(device) -> set[str]:
    """The names of ``mujoco_warp``'s static modules loaded on ``device`` in this process."""
    context = wp.get_device(device).context
    return {name for name, module in _registered_modules().items()
            if name.startswith("mujoco_warp._src.") and any(ctx == context for ctx, _ in module.execs)}


def preload_step_modules(device, workers: int) -> None:
    """Compile (or load from the kernel cache) ``STEP_MODULES`` on ``device`` with ``workers`` threads."""
    import mujoco_warp  # noqa: F401  (registers the static modules)

    if workers < 1:
        raise ValueError(f"sim.preload_workers={workers}: need >= 1 to preload (0 leaves compilation to Warp)")
    modules = _registered_modules()
    missing = [name for name in STEP_MODULES if name not in modules]
    if missing:
        raise RuntimeError(f"mujoco_warp defines no module {missing}: update standup/sim/warp_modules.py "
                           "STEP_MODULES (tests/test_sim.py lists what a step loads)")
    wp.force_load(device=wp.get_device(device), modules=[modules[name] for name in STEP_MODULES],
                  max_workers=workers)
