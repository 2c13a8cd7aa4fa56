"""The robot a task runs: its MJCF and the names the MDP terms look up in it.

Every array size (qpos, qvel, actions, joints) comes from the compiled model; nothing in ``standup``
assumes the G1's 29 joints. A new robot is a new ``RobotCfg`` (``env.robot.xml=...`` and the names).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class RobotCfg:
    xml: str | None = None  # MJCF path; None: the project's G1 (standup.paths.G1_XML)
    pelvis_body: str = "pelvis"  # root body: standing height and uprightness are measured on it
    foot_bodies: list[str] = field(default_factory=lambda: ["left_ankle_roll_link", "right_ankle_roll_link"])
    floor_geom: str = "floor"  # name given to the floor plane the scene adds
    stand_key: str = "stand"  # keyframe: the standing pose (q_stand, h_stand)
    fallen_key: str = "fallen"  # keyframe: a lying pose
    # geoms made visual only (contype = conaffinity = 0: they touch nothing). The authors' scene has no hand
    # collision (its rubber hand is a visual mesh): [left_hand_collision, right_hand_collision] is that.
    visual_only: list[str] = field(default_factory=list)

    def xml_path(self) -> Path:
        if self.xml is None:
            from standup.paths import G1_XML

            return Path(G1_XML)
        return Path(self.xml)
