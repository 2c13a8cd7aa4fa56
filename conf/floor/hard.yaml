# @package env.floor
# MuJoCo's default contact (paper, Method): solref (0.02, 1), solimp (0.9, 0.95, 0.001)
name: hard
solref: [0.02, 1.0]
solimp: [0.9, 0.95, 0.001, 0.5, 2.0]
