# @package env.floor
# The paper's compliant floor: 0.1 s critically damped, impedance 0 -> 0.95 over 0.02 m
name: soft
solref: [0.1, 1.0]
solimp: [0.0, 0.95, 0.02, 0.5, 2.0]
