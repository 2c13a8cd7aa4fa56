"""CUDA MPS (Multi-Process Service) for several trainings side by side on one GPU.

Without MPS, the CUDA contexts of separate processes take turns on the GPU (time-slicing): one training's
small kernels leave most of the card idle, and a second process only fills the gaps between them. Under MPS
the processes' kernels run on the card at the same time. Measured on one NVIDIA H200, four ``g1_hard``
trainings at 4096 worlds, 40 iterations each, one call (README, "Several trainings on one card"):
50.7-51.5 k policy steps/s each without MPS (1.31x one training alone), 76.5-80.3 k each with it (2.01x).

``mps_daemon(mode)`` is a context manager: ``"on"`` starts the MPS control daemon unless one is running,
``"auto"`` does so only where ``nvidia-cuda-mps-control`` is on PATH, ``"off"`` does nothing. A daemon it
started is told to quit on exit; one that was already running is left alone. ``python -m
standup.jobs.mps start|stop`` does the same from a shell (tools/study.sh): ``start`` prints ``started``
or ``running`` (a daemon was already there), ``stop`` quits it.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from contextlib import contextmanager

CONTROL = "nvidia-cuda-mps-control"
MODES = ("auto", "on", "off")


def control() -> str | None:
    """The path of the MPS control program, or None where it is not installed."""
    return shutil.which(CONTROL)


def running(exe: str) -> bool:
    """Whether an MPS control daemon answers (where none runs, the client fails: "Cannot find MPS control
    daemon process")."""
    p = subprocess.run([exe], input="get_server_list\n", capture_output=True, text=True, timeout=30, check=False)
    return p.returncode == 0 and "cannot find" not in (p.stdout + p.stderr).lower()


def start(exe: str) -> bool:
    """Start the daemon unless one runs; True if this call started it. A daemon that another process started
    a moment before may not answer yet while ``-d`` already refuses a second one ("An instance of this daemon
    is already running": three studies started together, 2026-12-22): it is in use, not started here."""
    if running(exe):
        return False
    p = subprocess.run([exe, "-d"], capture_output=True, text=True, timeout=30, check=False)
    if p.returncode != 0:
        why = (p.stderr or p.stdout).strip()
        if "already running" in why.lower():
            return False
        raise RuntimeError(f"{CONTROL} -d failed (rc {p.returncode}): {why}")
    return True


def stop(exe: str) -> None:
    subprocess.run([exe], input="quit\n", capture_output=True, text=True, timeout=30, check=False)


@contextmanager
def mps_daemon(mode: str = "auto"):
    """Run the body with an MPS daemon (see the module doc); yields whether MPS is in use."""
    if mode not in MODES:
        raise ValueError(f"mps mode {mode!r}: expected one of {MODES}")
    exe = control() if mode != "off" else None
    if mode == "on" and exe is None:
        raise RuntimeError(f"mps=on: {CONTROL} is not on PATH (it comes with the NVIDIA driver's CUDA "
                           "utilities); use mps=auto or off")
    started = start(exe) if exe else False
    try:
        yield exe is not None
    finally:
        if started:
            stop(exe)


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args not in (["start"], ["stop"]):
        print("usage: python -m standup.jobs.mps start|stop", file=sys.stderr)
        return 2
    exe = control()
    if exe is None:
        print(f"[mps] {CONTROL} is not on PATH: trainings share the GPU by time-slicing", file=sys.stderr)
        return 1
    if args == ["start"]:
        print("started" if start(exe) else "running")
    else:
        stop(exe)
    return 0


if __name__ == "__main__":
    sys.exit(main())
