"""Floor drop test: the floor presets sink bodies as MuJoCo's soft-contact arithmetic predicts,
soft measurably deeper than hard, and the floor's solref/solimp govern the feet."""

import subprocess
import sys

import pytest

from standup.sim import droptest as D
from standup.paths import ROOT
from standup.sim import floor


@pytest.fixture(scope="module")
def spheres():
    return {name: D.drop_sphere(floor.preset(name)) for name in ("hard", "soft")}


@pytest.fixture(scope="module")
def standing():
    return {name: D.drop_robot(floor.preset(name), key="stand") for name in ("hard", "soft")}


@pytest.mark.parametrize("name", ["hard", "soft"])
def test_sphere_rests_at_the_analytic_penetration(spheres, name):
    r = spheres[name]
    assert r.analytic > 0
    assert r.resting_penetration == pytest.approx(r.analytic, rel=0.05)
    assert r.max_penetration > r.resting_penetration  # impact overshoot
    assert r.support_force == pytest.approx(r.weight, rel=0.01)  # at rest: floor carries m g
    assert r.contact_count[-1] == 1


def test_soft_sphere_sinks_more_than_five_times_deeper(spheres):
    assert spheres["soft"].resting_penetration > 5 * spheres["hard"].resting_penetration
    assert spheres["soft"].max_penetration > 3 * spheres["hard"].max_penetration  # impact peak too


def test_standing_robot_sinks_deeper_at_the_feet_on_soft(standing):
    hard, soft = standing["hard"], standing["soft"]
    assert soft.resting_foot_penetration > 5 * hard.resting_foot_penetration
    assert soft.resting_foot_penetration - hard.resting_foot_penetration > 0.005  # > 5 mm: measurable
    for r in (hard, soft):  # pinned root leaves the weight on the feet
        assert r.support_force == pytest.approx(r.weight, rel=0.02)
        assert r.extra["final_contacts"] > 0


@pytest.mark.parametrize("name", ["hard", "soft"])
def test_foot_contacts_carry_the_floor_parameters(standing, name):
    r = standing[name]
    assert r.params_checked > 100
    assert r.params_mismatch == 0 and r.params_match


def test_custom_floor_and_tables():
    custom = D.floor_from("hard", solref=[0.05, 1.0], solimp=[0.5, 0.95, 0.01])
    assert custom.name == "custom" and custom.friction == floor.hard().friction and custom.solimp == [0.5, 0.95, 0.01, 0.5, 2.0]
    r = D.drop_sphere(custom, duration=1.5)
    assert r.resting_penetration == pytest.approx(r.analytic, rel=0.05)
    table = D.sphere_table([r])
    assert table.count("\n") == 2 and "analytic" in table.splitlines()[0]


def test_droptest_tool_writes_png_and_tables(tmp_path):
    out = tmp_path / "dt"
    p = subprocess.run([sys.executable, str(ROOT / "tools" / "droptest.py"), "floor=soft", "--solref", "0.1", "1",
                        "--solimp", "0", "0.95", "0.02", f"out={out}", "--no-robot"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "| custom" in p.stdout and "| soft" in p.stdout and "| hard" in p.stdout
    assert (out / "droptest.png").stat().st_size > 10_000
    assert "analytic" in (out / "droptest.md").read_text()


def test_scene_info_tool(tmp_path):
    p = subprocess.run([sys.executable, str(ROOT / "tools" / "scene_info.py"), "floor=soft"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    assert "nq=36 nv=35 nu=29" in p.stdout and "| fallen |" in p.stdout and "| stand (root pinned) |" in p.stdout
    assert p.stdout.count("✓") == 2
