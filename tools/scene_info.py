"""Scene summary, floor-contact counts lying and standing, and the floor drop-test tables.

  python tools/scene_info.py                # floor=hard
  python tools/scene_info.py floor=soft
Prints ``standup.sim.scene.summary`` of the robot scene, the number of active contacts (total and
with the floor) in the ``fallen`` and ``stand`` keyframes after settling 1 s on CPU MuJoCo with PD
holding the keyframe's joint angles (stand: root pinned to a vertical slide, see
standup.sim.droptest, since a fixed PD pose tips over after ~1.2 s), and the drop-test tables
for hard and soft. Takes a few seconds.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))


def settled_contacts(floor, key: str, duration: float = 1.0) -> dict:
    """Contacts after ``duration`` s in keyframe ``key`` with PD holding the pose."""
    import mujoco

    from standup.sim import droptest as D
    from standup.sim import scene

    if key == "stand":
        m, joints = D.pinned_robot_model(floor, key)
        d = mujoco.MjData(m)
        d.qpos[1:] = joints
    else:
        m = scene.build_model(floor)
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, m.key(key).id)
        joints = d.qpos[7:].copy()
    d.ctrl[:] = joints
    while d.time < duration - 1e-9:
        mujoco.mj_step(m, d)
    fg = m.geom("floor").id
    fc = [i for i in range(d.ncon) if fg in d.contact[i].geom]
    pen = max((max(0.0, -d.contact[i].dist) for i in fc), default=0.0)
    return dict(total=d.ncon, floor=len(fc), max_penetration_mm=pen * 1e3, pelvis_z=float(d.xpos[1, 2]))


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if any(a in ("-h", "--help") for a in argv):
        print(__doc__)
        return
    opts = dict(a.split("=", 1) for a in argv if "=" in a)
    from standup.sim import droptest as D
    from standup.sim import floor as F
    from standup.sim import scene

    floor = F.preset(opts.get("floor", "hard"))
    print(f"# Scene ({floor.name} floor)\n")
    print(scene.summary(scene.build_model(floor)))
    print(f"\n# Contacts after settling 1 s with PD holding the pose ({floor.name} floor)\n")
    print("| pose | contacts (total) | floor contacts | max floor penetration [mm] | pelvis z [m] |")
    print("|---|---:|---:|---:|---:|")
    for key in ("fallen", "stand"):
        c = settled_contacts(floor, key)
        print(f"| {key}{' (root pinned)' if key == 'stand' else ''} | {c['total']} | {c['floor']} "
              f"| {c['max_penetration_mm']:.2f} | {c['pelvis_z']:.3f} |")
    spheres, robots = D.run_droptest([F.hard(), F.soft()])
    print("\n# Drop test: sphere r = 0.1 m, 10 kg, from 0.3 m, condim 1\n")
    print(D.sphere_table(spheres))
    print("\n# Drop test: standing robot (stand keyframe + 3 cm, root pinned to a vertical slide)\n")
    print(D.robot_table(robots))


if __name__ == "__main__":
    main()
