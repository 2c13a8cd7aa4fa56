"""tools/robustness.py on Warp's CPU device: two worlds, two cells, a short horizon."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from standup.jobs import robustness as R

ROOT = Path(__file__).resolve().parent.parent


def test_cells_vary_one_setting_from_nominal():
    cells = R.default_cells(push_speed=0.7)
    names = [c.name for c in cells]
    assert names[0] == "nominal" and len(names) == len(set(names))
    assert sum(1 for c in cells if set(c.settings) <= {"timeconst", "friction"}) == 15  # the floor grid
    for c in cells:
        if not set(c.settings) <= {"timeconst", "friction"}:
            assert len(c.settings) == 1, c
    assert {"push": 0.7} in [c.settings for c in cells]


def test_set_cell_reaches_the_env_and_the_table_and_heatmap_are_written(tmp_path):
    out = tmp_path / "rob"
    cmd = [sys.executable, str(ROOT / "tools" / "robustness.py"), "--device", "cpu", "--num-envs", "2", "--steps", "3",
           "--cells", "floor tc=0.02 s, mu=0.4", "random yaw", "--policy", "paper=policies/g1_soft_default.pt",
           "--out", str(out)]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    assert "| cell | paper |" in p.stdout and "| random yaw |" in p.stdout
    res = json.loads((out / "robustness.json").read_text())["paper"]
    assert res["floor tc=0.02 s, mu=0.4"]["worlds"] == 2
    assert res["floor tc=0.02 s, mu=0.4"]["settings"]["friction"] == 0.4
    assert (out / "robustness_floor.png").stat().st_size > 1000 and (out / "robustness.md").exists()
    grid = R.floor_grid(res)
    assert np.isfinite(grid[0, 0]) and np.isnan(grid[2, 2])  # only the evaluated floor cell is filled


def test_cell_parameters_land_in_the_model(tmp_path):
    import torch

    env, policy, _ = R.build_policy_env("policies/g1_soft_default.pt", num_envs=2, device="cpu")
    cell = R.Cell("x", {"timeconst": 0.2, "friction": 0.4, "mass": 1.1, "latency": 2, "yaw": True})
    R.set_cell(env, cell)
    env.reset()
    f = env.robot.floor_geom
    torch.testing.assert_close(env.sim.model_field("geom_solref")[:, f, 0], torch.full((2,), 0.2))
    torch.testing.assert_close(env.sim.model_field("geom_friction")[:, f, 0], torch.full((2,), 0.4))
    ratio = env.sim.model_field("body_mass")[:, 1:] / torch.as_tensor(env.mj_model.body_mass[1:], dtype=torch.float32)
    torch.testing.assert_close(ratio, torch.full_like(ratio, 1.1))
    assert env.action_delay.delay.tolist() == [2, 2] and float(env.root_frame.yaw.abs().max()) > 0
    t_push = env.event_manager.get_term_cfg("push").interval_range_s[0]
    assert t_push == pytest.approx(0.4 * env.motion.duration)
    assert math.isclose(env.event_manager.get_term_cfg("push").params["speed_range"][0], 0.0)


def test_softness_floor_is_the_grids_mapping_through_the_presets():
    from standup.sim import floor as F

    soft, hard = F.soft(), F.hard()
    for tc, preset in ((0.02, hard), (0.1, soft)):
        f = R.softness_floor(soft, tc)
        np.testing.assert_allclose(f.solref, preset.solref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(f.solimp, preset.solimp, rtol=0, atol=1e-12)
        assert f.friction == soft.friction and f.priority == soft.priority
    f = R.softness_floor(soft, 0.2, friction=0.4)
    assert f.solref == [0.2, 1.0] and f.friction[0] == 0.4
    np.testing.assert_allclose(f.solimp, [0.0, 0.95, 0.04375, 0.5, 2.0], atol=1e-12)


def test_sim2sim_on_the_soft_preset_is_the_plain_sim2sim_run_and_softer_floors_differ(tmp_path):
    """--sim2sim's tc = 0.1 s row is standup-sim2sim on the soft floor, number for number; the shipped
    (paper-faithful) policy stands on the hard and soft presets."""
    from standup.deploy import sim2sim as S
    from standup.eval.metrics import per_world_metrics
    from standup.paths import EXPORTED
    from standup.sim import floor as F

    folder = EXPORTED / "g1_soft_default"
    res = R.sim2sim_softness({"paper": str(folder)}, tmp_path, timeconsts=(0.02, 0.1, 0.2), log=None)["paper"]
    plain = per_world_metrics(S.rollout(S.load(folder, floor=F.soft())))
    row = res["floor tc=0.1 s"]
    assert row["final_pelvis_height_m"] == pytest.approx(float(plain["final_pelvis_height_m"][0]), abs=1e-9)
    assert row["final_uprightness"] == pytest.approx(float(plain["final_uprightness"][0]), abs=1e-9)
    assert res["floor tc=0.02 s"]["success"] and row["success"]
    assert abs(res["floor tc=0.2 s"]["final_pelvis_height_m"] - row["final_pelvis_height_m"]) > 1e-3  # the floor reached the sim
    assert res["floor tc=0.2 s"]["floor"]["solimp"][2] == pytest.approx(0.04375)
    table = R.sim2sim_table({"paper": res})
    assert "| floor tc=0.2 s | fails: pelvis" in table
    written = R.write_outputs({"paper": {}}, tmp_path / "out", sim2sim={"paper": res})
    assert json.loads((tmp_path / "out" / "sim2sim.json").read_text())["paper"]["floor tc=0.1 s"]["success"] is True
    assert table in (tmp_path / "out" / "robustness.md").read_text() and len(written) == 4


def _grid(rate: float, worlds: int = 10) -> dict:
    n = round(rate * worlds)
    return {"nominal": {"successes": n, "worlds": worlds, "rate": n / worlds, "ci95": [0.0, 1.0],
                        "settings": dict(R.NOMINAL)}}


def test_grid_from_files_reads_them_as_written_and_names_what_is_wrong(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({"paper": _grid(0.3)}))
    b.write_text(json.dumps({"robust": _grid(0.9)}))
    both = R.load_results([a, b], ["robust", "paper"])
    assert list(both) == ["robust", "paper"] and both["paper"]["nominal"]["successes"] == 3
    assert both["robust"]["nominal"]["rate"] == 0.9
    with pytest.raises(FileNotFoundError, match="no such file"):
        R.load_results([tmp_path / "none.json"], ["paper"])
    (tmp_path / "bad.json").write_text("{nope")
    with pytest.raises(ValueError, match="not valid JSON"):
        R.load_results(tmp_path / "bad.json", ["paper"])
    with pytest.raises(ValueError, match=r"holds the policies \['paper', 'robust'\], not \['other'\]"):
        R.load_results([a, b], ["other"])
    with pytest.raises(ValueError, match="'paper' is in both"):
        R.load_results([a, a], ["paper"])
    (tmp_path / "short.json").write_text(json.dumps({"paper": {"nominal": {"rate": 1.0}}}))
    with pytest.raises(ValueError, match="paper / 'nominal' lacks"):
        R.load_results(tmp_path / "short.json", ["paper"])


def test_grid_from_cli_writes_the_tables_of_the_files_without_evaluating(tmp_path):
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({"paper": _grid(0.3)}))
    b.write_text(json.dumps({"robust": _grid(0.9)}))
    cmd = [sys.executable, str(ROOT / "tools" / "robustness.py"), "--grid-from", str(a), str(b), "--policy",
           "paper=policies/g1_soft_default.pt", "--policy", "robust=nowhere.pt", "--out", str(tmp_path / "out")]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    table = (tmp_path / "out" / "robustness.md").read_text()
    assert "| cell | paper | robust |" in table
    assert "| nominal | 30.0 % [0.0, 100.0] (10) | 90.0 % [0.0, 100.0] (10) |" in table
    bad = subprocess.run(cmd[:2] + ["--grid-from", str(a), "--cells", "nominal"], cwd=ROOT, capture_output=True,
                         text=True, timeout=120)
    assert bad.returncode == 2 and "--cells with --grid-from" in bad.stderr


def _fake_grid(monkeypatch, tmp_path, calls):
    """evaluate() with the physics replaced: a cell's 'successes' are drawn from the torch RNG the cell seeds, so a
    resumed grid equals one run through only if every cell is evaluated from its own seed."""
    import torch

    ckpt = tmp_path / "model_5.pt"
    ckpt.write_bytes(b"x" * 10)
    monkeypatch.setattr("standup.jobs.play.checkpoint_and_config", lambda c: (Path(c), Path(c).with_suffix(".yaml")))
    monkeypatch.setattr(R, "build_policy_env", lambda *a, **k: (object(), object(), None))
    monkeypatch.setattr(R, "set_cell", lambda env, cell, phase: calls.append(cell.name))
    monkeypatch.setattr(R, "success_of", lambda env, policy, steps: (int(torch.randint(0, 11, ()).item()), 10))
    return {"paper": str(ckpt)}


def test_a_killed_grid_continues_with_the_cells_not_done(monkeypatch, tmp_path):
    calls = []
    policies = _fake_grid(monkeypatch, tmp_path, calls)
    cells = R.default_cells()[:4]
    whole = R.evaluate(policies, cells, num_envs=10, log=None)
    calls.clear()
    progress = tmp_path / "out" / "robustness.partial.json"
    first = R.evaluate(policies, cells[:2], num_envs=10, log=None, progress=progress)  # "killed" after two cells
    assert calls == [c.name for c in cells[:2]] and progress.is_file()
    calls.clear()
    lines = []
    resumed = R.evaluate(policies, cells, num_envs=10, log=lines.append, progress=progress)
    assert calls == [c.name for c in cells[2:]]  # only the two not done
    assert "2 of 4 cells done" in lines[0]
    assert resumed == whole and resumed["paper"][cells[0].name] == first["paper"][cells[0].name]
    assert json.loads(progress.read_text())["results"] == whole
    push = R.evaluate(policies, [c for c in R.default_cells() if c.settings.get("push")], num_envs=10, log=None,
                      push_phase=0.6)["paper"]
    assert [r["settings"]["push_phase"] for r in push.values()] == [0.6]  # a push cell says when it pushed
    assert "push_phase" not in whole["paper"][cells[0].name]["settings"]


def test_a_cell_draws_alike_in_the_whole_grid_and_alone(monkeypatch, tmp_path):
    """--cells: a cell run alone (or in another order) draws what it draws in the whole grid; another push size
    takes the push cell's place; cells differ from each other."""
    calls = []
    policies = _fake_grid(monkeypatch, tmp_path, calls)
    grid = R.default_cells()
    whole = R.evaluate(policies, grid, num_envs=10, log=None)["paper"]
    for cell in (grid[16], grid[3], grid[-1]):
        assert R.evaluate(policies, [cell], num_envs=10, log=None)["paper"][cell.name] == whole[cell.name], cell.name
    backwards = R.evaluate(policies, grid[::-1], num_envs=10, log=None)["paper"]
    assert backwards == whole
    assert len({r["successes"] for r in whole.values()}) > 1
    push3 = R.default_cells(0.3)[16]
    assert push3.name == "push 0.3 m/s" and R.cell_seed(7, push3) == R.cell_seed(7, grid[16]) == 7 + 16
    assert R.cell_seed(0, R.Cell("my cell", {"mass": 1.2})) >= 1000


def test_a_partial_grid_of_other_settings_is_refused_by_name(monkeypatch, tmp_path):
    calls = []
    policies = _fake_grid(monkeypatch, tmp_path, calls)
    progress = tmp_path / "robustness.partial.json"
    R.evaluate(policies, R.default_cells()[:1], num_envs=10, log=None, progress=progress)
    before = progress.read_text()
    with pytest.raises(ValueError, match=r"other settings \(num_envs: .*'num_envs': 10.*'num_envs': 20"):
        R.evaluate(policies, R.default_cells()[:2], num_envs=20, log=None, progress=progress)
    Path(policies["paper"]).write_bytes(b"x" * 11)  # the run trained further: another checkpoint
    with pytest.raises(ValueError, match=r"other settings \(policies"):
        R.evaluate(policies, R.default_cells()[:2], num_envs=10, log=None, progress=progress)
    assert progress.read_text() == before  # nothing lost
    progress.write_text("{not json")
    with pytest.raises(ValueError, match="not a partial grid"):
        R.evaluate(policies, R.default_cells()[:2], num_envs=10, log=None, progress=progress)


def test_a_subset_of_cells_keeps_the_other_cells_of_the_partial_grid(monkeypatch, tmp_path):
    calls = []
    policies = _fake_grid(monkeypatch, tmp_path, calls)
    cells = R.default_cells()[:3]
    progress = tmp_path / "robustness.partial.json"
    R.evaluate(policies, cells[:2], num_envs=10, log=None, progress=progress)
    part = R.evaluate(policies, [cells[0], cells[2]], num_envs=10, log=None, progress=progress)
    saved = json.loads(progress.read_text())["results"]["paper"]
    assert list(part["paper"]) == [cells[0].name, cells[2].name] and set(saved) == {c.name for c in cells}
    assert not R.progress_within(progress, part) and R.progress_within(progress, {"paper": saved})
