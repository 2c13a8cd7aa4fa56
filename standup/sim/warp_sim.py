"""Batched MuJoCo Warp worlds with zero-copy torch views.

One ``WarpSim`` holds ``num_worlds`` copies of one ``MjModel`` on a Warp device ("cuda:N" or
"cpu"). ``step()`` advances every world by ``substeps`` physics steps; on CUDA the substeps are
captured once into a CUDA graph and replayed.

Graph-safety rules (CUDA):
  * The graph records device *pointers*. Every array the physics reads or writes must keep its
    address after capture: write state through the torch views in place (``qpos[ids] = ...``),
    never rebind ``self.data.qpos`` or a model field after ``capture()``.
  * Per-world model fields (``expand_model_fields``) are expanded *before* capture, for the same
    reason; their values may then change in place at any time.
  * torch and Warp must run on one CUDA stream, or a torch op on a view may race a physics
    kernel: the constructor makes Warp's stream torch's current stream on that device.
  * Host syncs (``.item()``, ``.cpu()``) do not belong in the per-step path; overflow is
    accumulated on the device and checked when ``check_overflow()`` is called.
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch
import warp as wp

wp.config.quiet = True  # before mujoco_warp initialises Warp: no banner
if hasattr(wp, "LOG_WARNING"):
    wp.config.log_level = wp.LOG_WARNING  # no per-module load lines (we print one line instead)

import mujoco_warp as mjw  # noqa: E402

from standup.sim.warp_modules import preload_step_modules  # noqa: E402

OVERFLOW_NAMES = {int(f): f.name for f in mjw.OverflowType if f.name not in ("NONE", "ALL")}
# Overflows that drop contacts or constraints (wrong physics). Hitting the solver's iteration
# limit (ITERATIONS, LS_ITERATIONS) only means a less converged step and is not fatal.
_T = mjw.OverflowType
FATAL_OVERFLOW = int(_T.NEFC | _T.NJMAX_NNZ | _T.BROADPHASE | _T.NARROWPHASE | _T.CCD | _T.HFIELD | _T.NVMAX)


class ContactOverflowError(RuntimeError):
    """MuJoCo Warp dropped contacts or constraints: the physics of those steps is wrong."""


def resolve_device(device: str | None = None) -> str:
    """'auto'/None -> 'cuda:0' when a CUDA device is visible to Warp, else 'cpu'."""
    wp.init()
    if device in (None, "auto"):
        return "cuda:0" if wp.is_cuda_available() else "cpu"
    if device == "cuda":
        device = "cuda:0"
    if device.startswith("cuda") and not wp.is_cuda_available():
        raise RuntimeError(f"device {device!r} requested but Warp sees no CUDA device; use device=cpu")
    return device


class WarpSim:
    def __init__(
        self,
        mjm: mujoco.MjModel,
        num_worlds: int,
        device: str | None = None,
        substeps: int = 1,
        nconmax: int = 64,
        njmax: int = 400,
        per_world_fields: tuple[str, ...] = (),
        use_graph: bool | None = None,
        preload_workers: int = 0,
    ):
        self.mj_model = mjm
        self.num_worlds = int(num_worlds)
        self.substeps = int(substeps)
        self.device = resolve_device(device)
        self.wp_device = wp.get_device(self.device)
        self.torch_device = torch.device(self.device)
        self.nconmax, self.njmax = int(nconmax), int(njmax)
        mjd = mujoco.MjData(mjm)
        mujoco.mj_forward(mjm, mjd)
        if not self.wp_device.is_cuda:
            print(f"[standup] MuJoCo Warp on {self.device}: {self.num_worlds} worlds; kernels compile on first use "
                  "(~40 s on CPU, then cached in ~/.cache/warp)", flush=True)
        if preload_workers:  # before anything launches: the step's static modules compile side by side
            preload_step_modules(self.wp_device, preload_workers)
        with wp.ScopedDevice(self.wp_device):
            self.model = mjw.put_model(mjm)
            try:
                self.data = mjw.put_data(mjm, mjd, nworld=self.num_worlds, nconmax=self.nconmax, njmax=self.njmax)
            except ValueError as e:  # the model's initial state alone needs more rows or contacts than given
                if "overflow" not in str(e):
                    raise
                raise ContactOverflowError(f"MuJoCo Warp: {e} for the initial state (mj_forward of qpos0); "
                                           f"nconmax/world={self.nconmax} njmax={self.njmax}: raise sim.nconmax / "
                                           "sim.njmax.") from e
        self.model.opt.warn_overflow = 0  # we raise ContactOverflowError ourselves
        if self.wp_device.is_cuda:
            stream = wp.get_stream(self.wp_device)
            torch.cuda.set_stream(torch.cuda.ExternalStream(stream.cuda_stream, device=self.torch_device))
        self.expand_model_fields(per_world_fields)
        self._views()
        self.use_graph = self.wp_device.is_cuda if use_graph is None else bool(use_graph)
        self._body_indices: dict[tuple[int, ...], tuple[torch.Tensor, int]] = {}  # see _body_index
        self._step_graph = None
        self._fwd_graph = None

    # -- views -------------------------------------------------------------------------------
    def _views(self):
        t = wp.to_torch
        d = self.data
        self.qpos = t(d.qpos)
        self.qvel = t(d.qvel)
        self.ctrl = t(d.ctrl)
        self.qacc_warmstart = t(d.qacc_warmstart)
        self.xpos = t(d.xpos)  # (N, nbody, 3)
        self.xmat = t(d.xmat).view(self.num_worlds, -1, 3, 3)
        self.cvel = t(d.cvel)  # (N, nbody, 6) rot:lin about subtree com
        self.subtree_com = t(d.subtree_com)
        self.nacon = t(d.nacon)
        self.nefc = t(d.nefc)  # (N,) constraint rows of each world in the last step (capacity: njmax)
        self.overflow = t(d.overflow)
        c = d.contact
        self.contact_dist = t(c.dist)
        self.contact_geom = t(c.geom)
        self.contact_world = t(c.worldid)

    def model_field(self, name: str) -> torch.Tensor:
        """Zero-copy view of a model field; (num_worlds, ...) once expanded (write it in place)."""
        return wp.to_torch(getattr(self.model, name))

    def expand_model_fields(self, names: tuple[str, ...]):
        """Give each world its own copy of model fields (e.g. ``geom_solref`` for per-world floors)."""
        if self._captured():
            raise RuntimeError("expand_model_fields must run before the CUDA graph is captured")
        for name in names:
            arr = getattr(self.model, name)
            host = arr.numpy()
            if host.shape[0] == self.num_worlds:
                continue
            tiled = np.tile(host[:1], (self.num_worlds,) + (1,) * (host.ndim - 1))
            setattr(self.model, name, wp.array(tiled, dtype=arr.dtype, device=self.wp_device))

    def _captured(self) -> bool:
        return getattr(self, "_step_graph", None) is not None

    # -- stepping ------------------------------------------------------------------------------
    def _step_eager(self):
        for _ in range(self.substeps):
            mjw.step(self.model, self.data)

    def _forward_eager(self):
        mjw.forward(self.model, self.data)

    def capture(self):
        """Capture the substep loop and forward() into CUDA graphs (no-op on CPU)."""
        if not self.use_graph or self._captured():
            return
        with wp.ScopedDevice(self.wp_device):
            # warm up: compiles and loads every kernel before capture
            self._step_eager()
            self._forward_eager()
            with wp.ScopedCapture() as cap:
                self._step_eager()
            self._step_graph = cap.graph
            with wp.ScopedCapture() as cap:
                self._forward_eager()
            self._fwd_graph = cap.graph

    def step(self):
        with wp.ScopedDevice(self.wp_device):
            if self.use_graph:
                self.capture()
                wp.capture_launch(self._step_graph)
            else:
                self._step_eager()

    def forward(self):
        """Recompute derived quantities (kinematics, contacts) from the current qpos/qvel."""
        with wp.ScopedDevice(self.wp_device):
            if self.use_graph:
                self.capture()
                wp.capture_launch(self._fwd_graph)
            else:
                self._forward_eager()

    def set_state(self, ids: torch.Tensor, qpos: torch.Tensor, qvel: torch.Tensor, ctrl: torch.Tensor | None = None):
        """Write the state of worlds ``ids`` in place (call ``forward()`` afterwards)."""
        self.qpos[ids] = qpos.to(self.qpos.dtype)
        self.qvel[ids] = qvel.to(self.qvel.dtype)
        self.qacc_warmstart[ids] = 0.0
        if ctrl is not None:
            self.ctrl[ids] = ctrl.to(self.ctrl.dtype)

    def body_lin_vel(self, bodies) -> torch.Tensor:
        """World linear velocity of the body frame origins ``bodies`` (ids of bodies of one kinematic
        tree), (N, len, 3).

        ``cvel`` is (rotation, translation) about the subtree com of each body's root, so the
        velocity of a point p is lin + w x (p - subtree_com[root]) (MuJoCo's mj_objectVelocity).
        """
        idx, root = self._body_index(bodies)
        cv = self.cvel[:, idx]
        arm = self.xpos[:, idx] - self.subtree_com[:, root : root + 1]
        return cv[..., 3:] + torch.cross(cv[..., :3], arm, dim=-1)

    def _body_index(self, bodies) -> tuple[torch.Tensor, int]:
        """(device index tensor, root body) of ``bodies``, made once per distinct list: indexing a CUDA
        tensor with a Python list copies the list to the device and waits for it, a host sync each call."""
        key = tuple(int(b) for b in bodies)
        hit = self._body_indices.get(key)
        if hit is None:
            roots = sorted({int(self.mj_model.body_rootid[b]) for b in key})
            if len(roots) != 1:
                raise ValueError(f"body_lin_vel: bodies {list(key)} must belong to one kinematic tree, "
                                 f"got {len(roots)} (root bodies {roots})")
            hit = self._body_indices[key] = (torch.tensor(key, dtype=torch.long, device=self.torch_device), roots[0])
        return hit

    # -- contacts ------------------------------------------------------------------------------
    def active_contacts(self) -> torch.Tensor:
        """Boolean mask over the contact buffer: slots filled in the last collision pass."""
        n = self.contact_dist.shape[0]
        return torch.arange(n, device=self.torch_device) < self.nacon.clamp(max=n)

    def contacts_per_world(self, geom: int | None = None) -> torch.Tensor:
        """Active contact count per world (optionally only those involving ``geom``)."""
        mask = self.active_contacts()
        if geom is not None:
            mask = mask & ((self.contact_geom[:, 0] == geom) | (self.contact_geom[:, 1] == geom))
        counts = torch.zeros(self.num_worlds, dtype=torch.int64, device=self.torch_device)
        counts.index_add_(0, self.contact_world.long().clamp(0, self.num_worlds - 1), mask.long())
        return counts

    def check_overflow(self):
        """Raise ContactOverflowError if any world dropped contacts/constraints since creation.

        The overflow bits are sticky (only ``mjw.reset_data`` clears them; this class never
        calls it), so a periodic check catches every overflow at the cost of one host sync.
        """
        flags = self.overflow & FATAL_OVERFLOW
        if bool((flags != 0).any()):
            worlds = torch.nonzero(flags).flatten()
            bits = _or_all(flags[worlds])
            kinds = [n for b, n in OVERFLOW_NAMES.items() if bits & b]
            raise ContactOverflowError(
                f"MuJoCo Warp overflow {kinds} in {worlds.numel()} of {self.num_worlds} worlds "
                f"(first: {worlds[:5].tolist()}); nacon={int(self.nacon[0])} naconmax={self.data.naconmax} "
                f"nconmax/world={self.nconmax} njmax={self.njmax}. Contacts or constraints were dropped: "
                "raise sim.nconmax / sim.njmax."
            )


def _or_all(flags: torch.Tensor) -> int:
    out = 0
    for v in flags.unique().tolist():
        out |= int(v)
    return out
