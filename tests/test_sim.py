"""Physics layer: MuJoCo Warp vs plain CPU MuJoCo, floor parameters on every contact, overflow."""

import mujoco
import numpy as np
import pytest
import torch

from standup.sim import floor, scene
from standup.sim.warp_sim import ContactOverflowError, WarpSim


def lying_state(m, seed=0, noise=0.05):
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, m.key("fallen").id)
    rng = np.random.default_rng(seed)
    d.qpos[7:] += noise * rng.standard_normal(m.nu)
    d.ctrl[:] = np.clip(d.qpos[7:], m.actuator_ctrlrange[:, 0], m.actuator_ctrlrange[:, 1])
    mujoco.mj_forward(m, d)
    return d


@pytest.mark.parametrize("preset", ["hard", "soft"])
def test_warp_matches_cpu_mujoco_from_lying_state(preset):
    """Same model, same lying state, 0.2 s (100 steps): float32 MuJoCo Warp tracks float64 MuJoCo."""
    m = scene.build_model(floor.preset(preset))
    d = lying_state(m)
    n = 2
    sim = WarpSim(m, n, device="cpu", substeps=10)
    ids = torch.arange(n)
    sim.set_state(ids, torch.tensor(d.qpos).repeat(n, 1), torch.tensor(d.qvel).repeat(n, 1), torch.tensor(d.ctrl).repeat(n, 1))
    errs = []
    for _ in range(10):
        sim.step()
        for _ in range(10):
            mujoco.mj_step(m, d)
        errs.append(np.abs(sim.qpos[0].numpy() - d.qpos).max())
    sim.check_overflow()
    # both worlds identical, and both close to CPU MuJoCo; the body has moved (not a trivial comparison)
    assert torch.equal(sim.qpos[0], sim.qpos[1])
    moved = np.abs(d.qpos - m.key("fallen").qpos).max()
    assert moved > 1e-3
    assert max(errs) < 1e-4, f"max |qpos_warp - qpos_cpu| over 0.2 s = {max(errs):.2e}"  # measured ~1e-6
    assert int(sim.contacts_per_world()[0]) == d.ncon
    with pytest.raises(ValueError, match="one kinematic tree, got 2"):  # the world body is a tree of its own
        sim.body_lin_vel([0, 1])


@pytest.mark.parametrize("preset", ["hard", "soft"])
def test_floor_parameters_govern_every_floor_contact(preset):
    """Every robot-floor contact (feet included) carries the floor's solref/solimp, lying and standing."""
    f = floor.preset(preset)
    m = scene.build_model(f)
    idx = scene.RobotIndex.from_model(m)
    d = mujoco.MjData(m)
    feet_seen = 0
    for key in ("fallen", "stand"):
        mujoco.mj_resetDataKeyframe(m, d, m.key(key).id)
        d.qpos[2] -= 0.005  # press into the floor so every supporting geom is in contact
        mujoco.mj_forward(m, d)
        fc = scene.floor_contacts(m, d, idx.floor_geom)
        assert len(fc) > 0
        for i in fc:
            c = d.contact[i]
            np.testing.assert_allclose(c.solref, f.solref)
            np.testing.assert_allclose(c.solimp, f.solimp)
            np.testing.assert_allclose(c.friction[0], f.friction[0])
            feet_seen += int(c.geom[0] in idx.foot_geoms or c.geom[1] in idx.foot_geoms)
    assert feet_seen >= 4


def test_floor_priority_must_exceed_robot_geoms():
    f = floor.hard()
    f.priority = 0
    with pytest.raises(ValueError, match="priority"):
        scene.build_model(f)


HANDS = ["left_hand_collision", "right_hand_collision"]


def test_visual_only_geoms_touch_nothing_and_nothing_else_changes():
    """env.robot.visual_only (the authors' scene: no hand collision). A pose with the hands pushed 5 cm into
    the floor: plain MuJoCo finds hand-floor contacts in the default scene, none with the hands visual only,
    and every other contact (and every other geom's contype/conaffinity) is the same."""
    from standup.sim.robot import RobotCfg

    f = floor.hard()
    m0 = scene.build_robot_model(f, RobotCfg())
    m1 = scene.build_robot_model(f, RobotCfg(visual_only=HANDS))
    hands = [m0.geom(n).id for n in HANDS]
    assert all(m0.geom_contype[h] == 1 and m1.geom_contype[h] == 0 and m1.geom_conaffinity[h] == 0 for h in hands)
    others = [g for g in range(m0.ngeom) if g not in hands]
    assert np.array_equal(m0.geom_contype[others], m1.geom_contype[others])
    assert np.array_equal(m0.geom_conaffinity[others], m1.geom_conaffinity[others])

    def contacts(m):
        d = lying_state(m, noise=0.0)
        hz = min(d.geom_xpos[h][2] for h in hands)
        d.qpos[2] -= hz + 0.05 - m.geom_size[hands[0]][0]  # the lower hand's axis 5 cm below its radius
        mujoco.mj_forward(m, d)
        pairs = {tuple(sorted((int(c.geom[0]), int(c.geom[1])))) for c in d.contact[: d.ncon]}
        sim = WarpSim(m, 1, device="cpu")  # MuJoCo Warp filters the same pairs
        sim.set_state(torch.arange(1), torch.tensor(d.qpos)[None], torch.tensor(d.qvel)[None], torch.tensor(d.ctrl)[None])
        sim.forward()
        act = sim.active_contacts()
        warp = {tuple(sorted(map(int, g))) for g in sim.contact_geom[act]}
        assert warp == pairs, (warp ^ pairs)
        return pairs

    c0, c1 = contacts(m0), contacts(m1)
    floor_id = m0.geom("floor").id
    assert any(tuple(sorted((floor_id, h))) in c0 for h in hands)  # the hands reach the floor ...
    assert not any(h in pair for pair in c1 for h in hands)  # ... and touch nothing when visual only
    assert c1 == {p for p in c0 if not set(p) & set(hands)}  # every other contact stays
    with pytest.raises(KeyError, match="no geom named 'left_hand_colision' in the model. Did you mean 'left_hand_collision'"):
        scene.build_robot_model(f, RobotCfg(visual_only=["left_hand_colision"]))


def test_bad_floor_parameters_are_rejected():
    with pytest.raises(ValueError, match="solimp"):
        floor.FloorCfg(solimp=[0.9, 1.2, 0.001])
    with pytest.raises(ValueError, match="solref"):
        floor.FloorCfg(solref=[0.02])
    with pytest.raises(KeyError, match="unknown floor preset"):
        floor.preset("mud")


def test_constraint_rows_allocated_beyond_the_used_ones_change_nothing():
    """sim.njmax is capacity: the soft floor's lying worlds step bit for bit alike with 400 rows a world and with
    half of them, and report the rows they use (4 a contact, plus joint limits), well under either."""
    m = scene.build_model(floor.soft())
    states = [lying_state(m, seed=s) for s in (0, 1)]
    q = torch.tensor(np.stack([d.qpos for d in states]))
    ctrl = torch.tensor(np.stack([d.ctrl for d in states]))
    out = {}
    for njmax in (400, 200):
        sim = WarpSim(m, 2, device="cpu", substeps=8, njmax=njmax)
        sim.set_state(torch.arange(2), q, torch.zeros(2, m.nv), ctrl)
        for _ in range(20):
            sim.step()
        sim.check_overflow()
        out[njmax] = (sim.qpos.clone(), sim.nefc.clone(), sim.contacts_per_world())
    assert torch.equal(out[400][0], out[200][0])
    assert (out[400][0] - q.float()).abs().max() > 1e-3  # the worlds moved: not a trivial comparison
    rows, contacts = out[400][1], out[400][2]
    assert torch.equal(rows, out[200][1]) and bool((rows >= 4 * contacts).all()) and int(rows.max()) < 200, rows


STEP_MODULES_CHILD = """
import json, sys
from standup.sim import floor, scene
from standup.sim.warp_modules import STEP_MODULES, loaded_static_modules
from standup.sim.warp_sim import WarpSim
m = scene.build_model(floor.soft())
workers = int(sys.argv[1])
sim = WarpSim(m, 2, device="cpu", substeps=2, preload_workers=workers)
before = loaded_static_modules("cpu")
sim.step()
print(json.dumps([sorted(before), sorted(loaded_static_modules("cpu")), sorted(STEP_MODULES)]))
"""


@pytest.mark.parametrize("workers", [0, 2])
def test_step_modules_are_the_static_modules_a_step_loads(workers):
    """sim.preload_workers: without it a fresh process's first step loads exactly STEP_MODULES of mujoco_warp's
    static modules (so the list is neither short nor loads one a step never needs); with it they are all loaded
    before the first step, and the step loads no other."""
    import json
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-c", STEP_MODULES_CHILD, str(workers)], capture_output=True, text=True,
                       check=False)
    assert p.returncode == 0, p.stderr[-3000:]
    before, after, listed = json.loads(p.stdout.strip().splitlines()[-1])
    assert after == listed, (after, listed)
    assert before == (listed if workers else [m for m in before if m in listed]), before


def test_contact_overflow_is_detected():
    """Buffers too small for a lying G1: the run must refuse to continue, not drop contacts silently."""
    m = scene.build_model(floor.hard())
    d = lying_state(m)
    sim = WarpSim(m, 2, device="cpu", substeps=2, nconmax=1, njmax=400)
    sim.set_state(torch.arange(2), torch.tensor(d.qpos).repeat(2, 1), torch.tensor(d.qvel).repeat(2, 1))
    d.qpos[2] -= 0.01
    sim.qpos[:] = torch.tensor(d.qpos, dtype=sim.qpos.dtype)
    sim.step()
    with pytest.raises(ContactOverflowError, match="nconmax"):
        sim.check_overflow()


def test_per_world_floor_solref():
    """Expanded model fields give each world its own floor: the soft world sinks deeper."""
    m = scene.build_model(floor.hard())
    idx = scene.RobotIndex.from_model(m)
    sim = WarpSim(m, 2, device="cpu", substeps=25, per_world_fields=("geom_solref", "geom_solimp"))
    solref = sim.model_field("geom_solref")
    solimp = sim.model_field("geom_solimp")
    assert solref.shape[0] == 2
    solref[1, idx.floor_geom] = torch.tensor(floor.soft().solref)
    solimp[1, idx.floor_geom] = torch.tensor(floor.soft().solimp)
    d = lying_state(m, noise=0.0)
    sim.set_state(torch.arange(2), torch.tensor(d.qpos).repeat(2, 1), torch.tensor(d.qvel).repeat(2, 1), torch.tensor(d.ctrl).repeat(2, 1))
    for _ in range(20):  # 1 s
        sim.step()
    sim.check_overflow()
    z = sim.qpos[:, 2]
    assert z[1] < z[0] - 0.003, f"soft world pelvis {z[1]:.4f} should sit lower than hard {z[0]:.4f}"
