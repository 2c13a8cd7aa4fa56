# Key poses of the project's second G1 stand-up from lying on the back: roll over onto the front, push up
# onto hands and knees, push back onto both flat feet (hips high, hands down), fold up, rise (roll_standup.csv).
# Regenerate: python tools/make_default_motion.py --config motions/keyposes_roll.yaml --out motions/roll_standup.csv
# Conventions as in keyposes_supine.yaml, plus:
#   root_rot_deg: [[axis, deg], ...] rotations about heading-frame axes applied after root_rpy_deg, in order
#                 (roll about the long body axis = x while lying; pivot on the floor = z)
#   groups: knees (shins) as well
#   lift_body: a floor frame whose limbs still dip after the limb fixes is raised (a limb, not the trunk,
#              is then what touches the floor); limb_fixes: [] bends no joint to lift a limb (nor, once the
#              feet are planted, the arms): the whole body is raised instead
#   heading_deg (on a key pose): the heading frame's world yaw from that key pose on (before the feet plant)
#   hands (on a key pose, standup/motion/authoring/hands.py): the hands stay on the floor through the segment that
#              ends there, the arms solved for it: slide (from the last pose's spots to this pose's on a straight
#              line), hold (this pose's arms solved to keep the last pose's spots) or release (held on the last
#              pose's spots up to the fraction hands_by of the segment, then the arms blend into this pose's)
#   no_slip (on a key pose, standup/motion/authoring/no_slip.py): in the segment that ends there the root moves
#              over the floor so that the geoms touching it do not slide on average: the body travels as it rolls
# Rolling onto the front keeps the head where it was, so the robot rises facing the other way (heading +90 deg,
# the `stand` keyframe turned by 180 deg). An earlier version pivoted 180 deg on its front to keep the
# keyframe's heading: that dragged the hands 3.8-4.2 m over the floor (tools/make_default_motion.py's slide check).
name: roll_standup
fps: 120
heading_deg: -90.0
lift_body: true
limb_fixes: []
key_poses:
  - name: lying
    keyframe: fallen

  - name: side               # rolled onto the right side, top leg bent forward, arms swung overhead
    duration: 1.0
    no_slip: true            # the body travels as it rolls (the root moves so the geoms it lies on do not slide)
    root_rpy_deg: [0, -90, 0]
    root_rot_deg: [[x, 90]]
    solve: [root_z, right_hip_roll_joint, right_shoulder_roll_joint]
    contacts: [pelvis, legs, arms]
    sym_deg: {hip_pitch: -30, hip_roll: 5, hip_yaw: 0, knee: 40, ankle_pitch: 0, ankle_roll: 0,
              shoulder_pitch: -160, shoulder_roll: 40, shoulder_yaw: 0, elbow: 85,
              wrist_roll: 0, wrist_pitch: 0, wrist_yaw: 0}
    joints_deg: {waist_yaw_joint: 0, waist_roll_joint: 0, waist_pitch_joint: 0}

  - name: prone              # on the front, arms overhead on the floor
    duration: 1.0
    no_slip: true
    root_rpy_deg: [0, -90, 0]
    root_rot_deg: [[x, 180]]
    solve: [root_z, root_pitch, shoulder_pitch, hip_pitch]
    contacts: [pelvis, back, arms, legs]
    sym_deg: {hip_pitch: 0, knee: 10, shoulder_pitch: -160, shoulder_roll: 40, elbow: 85}

  - name: hands_knees        # pushed up onto hands and knees, trunk near horizontal, head where it lay
    duration: 1.2
    heading_deg: 90.0        # rolled over, the robot faces the other way: it rises facing world +y
    root_rpy_deg: [0, 80, 0]
    solve: [root_z, root_pitch, knee]
    contacts: [knees, hands, feet]
    hands: slide             # the hands slide back on the floor from overhead while the trunk rises (not through
                             # the air: the knees and thighs alone would hold a body whose centre of mass is ahead)
    sym_deg: {hip_pitch: -80, knee: 100, ankle_pitch: -30, shoulder_pitch: -75, shoulder_roll: 20, elbow: 85}

  - name: bear               # pushed back onto the feet (planted flat), hips high, hands where they were
    duration: 1.2
    root_rpy_deg: [0, 122, 0]
    solve: [root_z]
    contacts: [feet]
    hands: hold              # without it the hands slid back to level with the pelvis; the arms below only seed
                             # its solve, which ends at shoulder pitch -83.6, roll 55.2, elbow 6.1 deg (bent, out)
    sym_deg: {hip_pitch: -130, knee: 60, ankle_pitch: -20, shoulder_pitch: -80, shoulder_roll: 25, elbow: 85}
    plant_feet: {feet_ahead: -0.05, toe_out_deg: 0}

  - name: fold               # hands off the floor, trunk folded forward over the feet
    duration: 1.0
    root_rpy_deg: [0, 70, 0]
    root_z: 0.55
    solve: [root_x]
    balance: true
    sym_deg: {knee: 40, shoulder_pitch: -60, elbow: 40}
    hands: release           # the hands stay down while the centre of mass moves back over the feet
    hands_by: 0.5

  - name: rise               # half squat, still balanced over the feet
    duration: 1.0
    root_rpy_deg: [0, 20, 0]
    root_z: 0.65
    solve: [root_x]
    balance: true
    sym_deg: {shoulder_pitch: -30, elbow: 75}

  - name: stand
    keyframe: stand
    duration: 1.0
    hold: 1.0
