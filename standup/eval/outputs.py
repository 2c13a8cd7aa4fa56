"""What a rollout leaves behind: metrics.json, rollout.npz, plots, a snapshot strip and a video
(shared by tools/play.py on Warp and tools/sim2sim.py on plain MuJoCo; no torch)."""

from __future__ import annotations

from pathlib import Path


def write_outputs(mj_model, r, out: Path, video: bool, snapshots: int, save_rollout: bool = True, plots: bool = True,
                  actions: str = "deterministic", extra: dict | None = None):
    from standup.eval import metrics as M

    out.mkdir(parents=True, exist_ok=True)
    met = {**M.compute_metrics(r), "actions": actions, **(extra or {})}
    M.write_metrics_json(met, out / "metrics.json")
    written = [out / "metrics.json"]
    if save_rollout:
        written.append(r.save(out))
    if plots:
        try:
            from standup.eval import plots as P
        except ImportError as e:  # e.g. a GPU image without matplotlib: metrics still count
            print(f"[play] no plots ({e}); re-plot later with: python tools/replot.py {out}", flush=True)
        else:
            written += P.plot_all(r, out)
    if video or snapshots:
        from standup.eval.render import RenderUnavailable, render_snapshots, render_video

        q = r.qpos[:, 0]
        try:
            if snapshots:
                times = [r.t[-1] * k / (snapshots - 1) for k in range(snapshots)]
                written.append(render_snapshots(mj_model, q, times, out / "snapshots.png", dt=r.dt))
            if video:
                written.append(render_video(mj_model, q, out / "standup.mp4", dt=r.dt))
        except RenderUnavailable as e:
            print(f"[play] no video/snapshots: {e}", flush=True)
        except ImportError as e:  # imageio is the optional [video] extra
            print(f"[play] no video ({e}): pip install 'standup[video]'", flush=True)
    return met, written
