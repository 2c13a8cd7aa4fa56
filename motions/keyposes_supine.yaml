# Key poses of the project's default G1 stand-up from lying on the back (motions/default_standup.csv).
# Regenerate: python tools/make_default_motion.py   (see motions/README.md)
# Angles in degrees, lengths in metres, times in seconds (duration = time from the previous key pose).
#   heading frame H: x = direction the robot faces once standing (head -> feet while lying), y = left, z = up
#   root_rpy_deg: pelvis roll/pitch/yaw in H (extrinsic XYZ); pitch > 0 leans forward, -90 = lying on the back
#   sym_deg: both sides (right = -left for *_roll and *_yaw joints); joints_deg: single joints by MJCF name;
#            unspecified joints keep the previous key pose's value
#   solve: what the solver computes (root_z, root_pitch, root_x, or a joint as in sym_deg) so that every
#          group in `contacts` touches the floor (lowest point = 0) and, with `balance`, the centre of mass
#          sits over the feet (at the stand keyframe's offset ahead of the ankles)
#   groups: pelvis (pelvis + hips), back (torso + head), hands, arms, legs, feet
# The arms reach forward, outside the knees, the whole way (they never sweep through the floor and they
# carry the centre of mass toward the feet); the hands do not touch the floor.
name: default_standup
fps: 120
heading_deg: -90.0          # the fallen keyframe lies with its feet toward world -y
key_poses:
  - name: lying
    keyframe: fallen         # t = 0: exactly the model's `fallen` keyframe

  - name: sit_up             # torso up to 35 deg behind vertical, legs long on the floor, arms reaching forward
    duration: 1.5
    root_rpy_deg: [0, -35, 0]
    solve: [root_z, hip_pitch]
    contacts: [pelvis, feet]
    sym_deg: {hip_pitch: -55, hip_roll: 5, hip_yaw: 0, knee: 15, ankle_pitch: 0, ankle_roll: 0,
              shoulder_pitch: -50, shoulder_roll: 35, shoulder_yaw: 0, elbow: 80,
              wrist_roll: 0, wrist_pitch: 0, wrist_yaw: 0}
    joints_deg: {waist_yaw_joint: 0, waist_roll_joint: 0, waist_pitch_joint: 10}

  - name: tuck               # knees up between the arms, feet pulled in and planted flat (legs by IK from here on)
    duration: 1.5
    root_rpy_deg: [0, -20, 0]
    solve: [root_z]
    contacts: [pelvis]
    sym_deg: {shoulder_pitch: -75}
    joints_deg: {waist_pitch_joint: 20}
    plant_feet: {feet_ahead: 0.16, toe_out_deg: 0}

  - name: lean               # still seated: torso forward (waist), arms forward; centre of mass near the heels
    duration: 1.0
    root_rpy_deg: [0, -12, 0]
    keep_pelvis: true
    solve: [root_z]
    contacts: [pelvis]
    sym_deg: {shoulder_pitch: -90, elbow: 80}
    joints_deg: {waist_pitch_joint: 15}

  - name: squat              # hips off the floor, weight over the feet (needs momentum: rock forward)
    duration: 0.8
    root_rpy_deg: [0, 30, 0]
    root_z: 0.30
    solve: [root_x]
    balance: true
    sym_deg: {shoulder_pitch: -90}
    joints_deg: {waist_pitch_joint: 20}

  - name: rise               # half squat, still balanced over the feet
    duration: 1.0
    root_rpy_deg: [0, 10, 0]
    root_z: 0.60
    solve: [root_x]
    balance: true
    sym_deg: {shoulder_pitch: -30, elbow: 75}

  - name: stand              # exactly the `stand` keyframe's joints and root orientation
    keyframe: stand
    duration: 1.0
    hold: 1.0
